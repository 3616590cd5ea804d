# Study: the swarm's guided parameters tuned with Optuna (issue 24, item 3). Does "the
# parameters were not systematically optimized" leave room, and does a tuned set keep its
# gain on flows the tuning never saw? Merge over the flow ensemble and run the target rule:
#   pip install -e ".[tune]"
#   snakemake --cores 2 tuning --configfile config/ensemble.yaml config/studies/swarm_tuning.yaml
# Per speed: an Optuna study (TPE, SQLite at results/tuning/<name>/vs<v_s>/study.db,
# resumable) whose objective is the mean swarm <chi_z> over the training flows from the same
# initial positions in every trial; then the best values, the paper's variant and the
# baseline (p_target 1) from holdout_replicates replicates on every flow; the table
# results/tuning/<name>/summary.csv and the figure results/figures/tuning-<name>.pdf.
# Results and their uncertainties: docs/results.md, "Tuned swarm guidance".

tuning:
  name: swarm
  v_s: [2 u_rms, 4 u_rms]
  variant: paper            # trial 0 is the paper's values (all lie in the space below)
  run: {p_target: 0.5, T_p_T_E: 1.0, j_stay: horizon}
  train_flows: [dns64-s2, dns64-s3, dns64-s4, dns64-s5]
  test_flows: [dns64, dns64-s6, dns64-s7, dns64-s8]
  n_trials: 30
  sampler: tpe
  seed: 1
  holdout_replicates: 3
  space:
    r_track_eta: {low: 1, high: 40, log: true}
    aim_margin_eta: {low: 0, high: 40}
    smoothing_tau_eta: {low: 0.5, high: 20, log: true}
    n_candidates: {low: 5, high: 100, int: true, log: true}
    T_p_T_E: {low: 0.25, high: 2.0}
    j_stay: {choices: [horizon, remaining]}
