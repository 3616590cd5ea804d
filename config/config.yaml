# turbnav default configuration: regenerates every figure from the embedded DNS flow on a
# 2-core machine. Units are the paper's: speeds in u_rms (3-D norm), lengths in eta, times in
# tau_eta, horizons in T_E. The flow card of the flow in use converts them.
# Ensemble sizes are already the paper's (1000 swimmers per run, ~1000 targets per speed).
# A larger embedded flow is one edit away: flow.dns {n: 128, nu: 0.00476} (Re_lambda ~ 75,
# 30-70 min of DNS here). The paper's own flow, JHTDB isotropic1024coarse, is the flow source
# jhtdb: config/paper.yaml (needs a JHTDB token; README, "The paper's own flow").
# Defaults of keys left out are in workflow/schemas/config.schema.yaml.

flow:
  name: dns64             # results/flow/<name>/
  source: dns             # dns | store | jhtdb (config/paper.yaml)
  dns:
    n: 64                 # grid points per side (2*pi box)
    nu: 0.012             # viscosity (simulation units); k_max eta ~ 1.4 at n = 64
    power: 0.1            # constant energy injection rate into 0 < |k| <= k_force
    k_force: 2.0
    cfl: 0.5
    seed: 1
    dt_store_tau_eta: 0.15   # frame interval; linear-in-time error ~0.2 % of u_rms here
    duration_T_L: 5.0        # recorded duration in large-eddy times T_L = L/u'
  store:
    path: null            # for source: store, a turbnav flow store made elsewhere
  checks:                 # checked on the flow card before any swimmer runs
    min_duration_T_L: 1.0    # shortest accepted flow (large-eddy times, measured)
    min_k_max_eta: 1.0       # smallest accepted resolution k_max eta
    override: []             # waive: short_flow, under_resolved, spinup_not_converged
                             # (a waiver is recorded in the card and shown in figure titles)

swimmers:
  n_swimmers: 1000        # per (v_s, strategy, parameter) run; paper: 1000
  seed: 20261213
  dt_ctrl_tau_eta: 0.05   # control / sampling interval (paper: ~0.05 tau_eta)
  substeps: 10            # Adams-Bashforth steps per control interval (paper: 10)
  sampling: every_step    # every_step | paper
  duration_tau_eta: null  # null: the whole stored flow

local:
  # speeds carry their unit: u_rms (3-D rms velocity, the paper's) or u_eta (Kolmogorov)
  v_s: [0.22 u_rms, 0.44 u_rms, 0.89 u_rms, 1.33 u_rms, 2 u_rms, 3 u_rms, 4 u_rms]
  theta_c_deg: [10, 20, 30, 45, 60, 75]                  # clamped gradient ascent
  tau_surf_tau_eta: [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]     # surfing
  distributions_at: [0.22 u_rms, 2 u_rms]      # Fig. 1 c, d

targets:
  n_target: 1000          # targets per v_s (paper ~1000)

execution:
  # in_process: swimmer jobs run in threads of the Snakemake process (imports and numba
  # caches loaded once; needs --force-use-threads, set in profiles/default); script: one
  # Python process per job (use it with --sdm conda and on clusters)
  swimmer_jobs: in_process

# Modules of your own that register local strategies (turbnav.swim.registry, docs/plugins.md),
# e.g. [mystrategies]; each strategy's parameter grid goes under local: by its sweep key.
plugins: []

threads:
  flow: 2                 # FFT/numba threads of the DNS job
  swimmers: 1             # numba threads per swimmer job (two 1-thread jobs share 2 cores
                          # better than one 2-thread job: each job also has serial start-up)

guided:
  v_s: null               # null: every local speed (targets exist only there)
  strategies: [greedy, pred]
  replicates: 1           # initial-position seeds per run (guided swimmers are independent:
                          # the SE over swimmers is honest; see config/README.md)
  # Each variant is one set of guided parameters; every one runs at every speed. The
  # paper's values are in Kolmogorov units of a flow with L/eta ~ 490, L_box/eta ~ 2200;
  # in the embedded flow (L/eta ~ 22, L_box/eta ~ 98) 10 eta is ~0.45 L, so "rescaled"
  # keeps the paper's values in large-scale units instead (10 eta = 0.0205 L,
  # 100 eta = 0.0446 L_box, 3.5 tau_eta = 0.075 T_L in the paper's flow).
  variants:
    paper:
      r_track_eta: 10       # tracking radius
      image_dz_eta: 100     # R_z above this: use the image one box below
      aim_margin_eta: 10    # aim at most this far above the target
      smoothing_tau_eta: 3.5
      n_candidates: 50
      heading: reaim        # reaim: tracking heading re-aimed every integration step
    rescaled:
      r_track_L: 0.0205
      image_dz_L_box: 0.0446
      aim_margin_L: 0.0205
      smoothing_T_L: 0.075
      n_candidates: 50
      heading: reaim
  figures:
    variant: paper          # drawn in Figs. 3 and 4
    vz_at: [0.89 u_rms, 2 u_rms]  # Fig. 3c, d
    p_chi_at: 2 u_rms           # Fig. 3b
    stats_at: 0.89 u_rms          # Fig. 4

swarm:
  v_s: [2 u_rms, 4 u_rms]                  # paper: 2 and 4
  p_target: [0.1, 0.25, 0.5, 0.75, 0.9, 1.0]   # fraction of targets; 1.0 = all baseline
  T_p_T_E: [1.0, 0.5]                      # prediction horizon in T_E
  variant: paper                           # guided parameters of the pursuers
  j_stay: horizon                          # horizon | remaining (docs/readings.md)
  n_swimmers: null                         # null: swimmers.n_swimmers (paper: 1000)
  replicates: 3                            # initial-position seeds per configuration: the
                                           # swimmers are coupled, so the SE over swimmers
                                           # understates; the summary gives the SE over seeds.
                                           # Each replicate adds the 24 swarm runs (~1 min on
                                           # 2 cores, ~0.8 GB)
  compare_variants: []                     # further guided variants run beside swarm.variant
  fig5b: {v_s: 4 u_rms, p_target: 0.5, T_p_T_E: 1.0}
