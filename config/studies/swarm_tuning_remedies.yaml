# Study: the swarm's guided parameters and the remedies' knobs tuned together with Optuna
# (issue 24, item 3; the guided parameters alone: config/studies/swarm_tuning.yaml). Same
# training and held-out flows, trials and replicates. Merge over the flow ensemble:
#   pip install -e ".[tune]"
#   snakemake --cores 2 tuning --configfile config/ensemble.yaml config/studies/swarm_tuning_remedies.yaml
# Results: results/tuning/swarm-remedies/, results/figures/tuning-swarm-remedies.*, and
# docs/results.md, "Tuned swarm guidance".

swarm:
  variants:
    # the paper's rule with the remedies' knobs written out at their off values, so that
    # trial 0 is the paper's rule
    paper-knobs: {hysteresis_margin_u_rms: 0.0, tracking_aim: target}

tuning:
  name: swarm-remedies
  v_s: [2 u_rms, 4 u_rms]
  variant: paper-knobs
  run: {p_target: 0.5, T_p_T_E: 1.0, j_stay: horizon}
  train_flows: [dns64-s2, dns64-s3, dns64-s4, dns64-s5]
  test_flows: [dns64, dns64-s6, dns64-s7, dns64-s8]
  n_trials: 30
  sampler: tpe
  seed: 2
  holdout_replicates: 3
  space:
    r_track_eta: {low: 1, high: 40, log: true}
    aim_margin_eta: {low: 0, high: 40}
    smoothing_tau_eta: {low: 0.5, high: 20, log: true}
    n_candidates: {low: 5, high: 100, int: true, log: true}
    T_p_T_E: {low: 0.25, high: 2.0}
    j_stay: {choices: [horizon, remaining]}
    hysteresis_margin_u_rms: {low: 0.0, high: 1.0}
    tracking_aim: {choices: [target, above, baseline]}
