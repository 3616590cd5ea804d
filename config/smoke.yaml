# Tiny end-to-end run of the whole chain (CI): merged over config/config.yaml with
#   snakemake --cores 2 --configfile config/smoke.yaml
flow:
  name: smoke24
  source: dns
  dns:
    n: 24
    nu: 0.04
    power: 0.1
    k_force: 2.0
    cfl: 0.5
    seed: 3
    dt_store_tau_eta: 0.3
    duration_T_L: 1.0
  checks:
    # the measured duration of this tiny flow is ~0.98 T_L (its T_L is measured on the
    # recording, the DNS aims at the spin-up's T_L)
    min_duration_T_L: 0.5

swimmers:
  n_swimmers: 64
  seed: 5
  dt_ctrl_tau_eta: 0.1
  substeps: 5
  sampling: every_step
  duration_tau_eta: null

local:
  v_s: [0.5 u_rms, 2.0 u_rms]
  theta_c_deg: [30, 60]
  tau_surf_tau_eta: [0.5, 2.0]
  distributions_at: [0.5 u_rms, 2.0 u_rms]

targets:
  n_target: 20

threads:
  flow: 1
  swimmers: 1

guided:
  v_s: null
  strategies: [greedy, pred]
  replicates: 1
  variants:
    paper: {r_track_eta: 10, image_dz_eta: 100, aim_margin_eta: 10, smoothing_tau_eta: 3.5, n_candidates: 50, heading: reaim}
    rescaled: {r_track_L: 0.0205, image_dz_L_box: 0.0446, aim_margin_L: 0.0205, smoothing_T_L: 0.075, n_candidates: 10, heading: held}
  figures: {variant: paper, vz_at: [0.5 u_rms, 2.0 u_rms], p_chi_at: 2.0 u_rms, stats_at: 0.5 u_rms}

swarm:
  v_s: [2.0 u_rms]
  p_target: [0.5, 1.0]
  T_p_T_E: [1.0]
  variant: paper
  j_stay: horizon
  n_swimmers: null
  replicates: 2            # two initial-position seeds: the summary's SE over replicates
  compare_variants: []
  fig5b: {v_s: 2.0 u_rms, p_target: 0.5, T_p_T_E: 1.0}
