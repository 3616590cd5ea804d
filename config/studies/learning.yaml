# Study: learned navigation policies against the paper's strategies (issue 26, items 2
# and 3). Policy "local" (kind local_linear): per speed, CMA-ES (package cma, extra [rl]) trains a linear heading of the
# local observation (u, A, the surfing and CGA headings; family "symmetric": the 10
# coefficients that respect the task's symmetry about z, turbnav.rl.policies) on the
# training flows, starting from the better of surfing and CGA there; the trained policy, the
# surfing and the CGA heading (each at its parameter chosen on the training flows) then swim
# from the same 1000 swimmers over the whole stored flow on every flow, and the table pairs
# learned - baseline per swimmer. Policy "switch" (kind guided_switch): per speed, CMA-ES
# trains when guided swimmers intercept, abandon or switch targets, starting from the
# predictive rule, against each training flow's own targets; the learned policy, the start
# and pred (the kernel's rule) then swim from the same 1000 swimmers on every flow. The
# flows' local runs must exist (their summaries give the baseline; their targets and optima
# the switching policy's). Merged over config/config.yaml:
#   pip install -e ".[rl]"
#   snakemake --cores 2 learning_study --configfile config/studies/learning.yaml
# Outputs results/studies/learning/{table,flows}.csv, table.md, per speed
# results/studies/learning/<policy>/vs<v_s>/{policy.json,curve.csv,baseline.csv} (and
# checkpoint.pkl: a killed training resumes from its last generation), figure
# results/figures/studies/learning.{pdf,png}; results in docs/studies/learning.md.

flows:
  - {name: dns64, group: n64, dns: {seed: 1}}
  - {name: dns64-s2, group: n64, dns: {seed: 2}}
  - {name: dns64-s3, group: n64, dns: {seed: 3}}
  - {name: dns64-s4, group: n64, dns: {seed: 4}}
local: {half_split: true}

learning_study:
  seed: 1
  train_flows: [dns64, dns64-s2]
  test_flows: [dns64-s3, dns64-s4]
  policies:
    local:
      kind: local_linear
      v_s: [0.22 u_rms, 0.89 u_rms, 4 u_rms]
      family: symmetric      # symmetric (10 coefficients) | full (W, b: 57)
      # CPU (2 shared cores): 30 generations x (10 candidates + centre + start) x 2 flows x
      # 400 swimmers x 12 tau_eta (2400 steps) = 6.9e8 swimmer-steps per speed; one 1-thread
      # job ran 0.4-3.5e6 swimmer-steps/s as the machine's load changed (8-10 min per speed
      # at the median 1.2e6; docs/studies/learning.md)
      budget:
        generations: 30
        popsize: null        # null: CMA-ES's default 4 + 3 ln(dim) (10 for symmetric)
        sigma0: 0.3          # initial step; the start (surf or CGA) has unit coefficients
        n_swimmers: 400      # per candidate and training flow; new positions each generation
        duration_tau_eta: 12  # training episode (evaluation: the whole stored flow)
      eval_swimmers: 1000
    switch:
      kind: guided_switch
      v_s: [0.89 u_rms, 4 u_rms]
      variant: paper         # guided.variants entry; pred is compared in the same variant
      # 11 coefficients (turbnav.rl.switching) from the predictive rule itself: which
      # candidate (J plus terms in tau/T, |R|, vbar_z, R_z), when to intercept, when to
      # abandon the tracked target, when to switch away from it. Episodes: the targets'
      # whole span (the flow's, as the guided runs). CPU: 16 generations x (11 + 2) x 2
      # flows x 200 swimmers x 6480 steps = 5.4e8 guided swimmer-steps per speed (a guided
      # batch step observes every candidate, 2-3x a pred step: docs/studies/learning.md)
      budget:
        generations: 16
        popsize: null        # null: 4 + 3 ln(11) = 11
        sigma0: 0.2          # in L (J and the score) and L per u_rms; gates' offsets -1
        n_swimmers: 200
      eval_swimmers: 1000
