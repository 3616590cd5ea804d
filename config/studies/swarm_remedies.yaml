# Study: remedies for the swarm's losses (issue 24, item 2), each a swarm-only variant of the
# paper's rule with one key changed (docs/readings.md, "Swarm remedies"), run at every
# swarm speed, p_target and T_p of config/config.yaml from the same initial-position
# replicates as the paper's rule. Merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/swarm_remedies.yaml
# Table results/swarm/dns64/paper-horizon/variants.csv (paired differences to the paper's
# rule and to the baseline, SE over replicates), figure results/figures/swarm_variants.pdf;
# results in docs/results.md, "Swarm remedies".

swarm:
  variants:
    hysteresis: {hysteresis_keep_ratio: 1.5}      # a target keeps its role in the top 1.5 n_target
    aim_above: {tracking_aim: above}              # tracking aims aim_margin above the target
    no_down: {tracking_aim: baseline}             # baseline instead of tracking a target below
    predicted: {election: gradient, election_horizon_tau_eta: 3.5}
    declump: {declump_eta: 1.0}                   # pursuers of a clump take different targets
    combined: {hysteresis_keep_ratio: 1.5, tracking_aim: above, declump_eta: 1.0}
  compare_variants: [hysteresis, aim_above, no_down, predicted, declump, combined]
