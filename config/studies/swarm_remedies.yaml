# Study: remedies for the swarm's losses (issue 24, item 2), each a swarm-only variant of the
# paper's rule with one or two keys changed (docs/readings.md, "Swarm remedies"), run at every
# swarm speed, p_target and T_p of config/config.yaml from the same initial-position
# replicates as the paper's rule. Merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/swarm_remedies.yaml
# Table results/swarm/dns64/paper-horizon/variants.csv (paired differences to the paper's
# rule and to the baseline, SE over replicates), figure results/figures/swarm_variants.pdf;
# results in docs/results.md, "Swarm remedies". Knob values: the best of a first scan at
# v_s = 4, p_target 0.5 (docs/results.md), which also measured the election by a predicted
# u_z and de-clumping (election: gradient | trend, declump_eta; both lose more than the
# paper's rule there) and left them out of this sweep.

swarm:
  variants:
    hysteresis: {hysteresis_margin_u_rms: 0.3}     # a target keeps its role until 0.3 u_rms below the cut
    aim_above: {tracking_aim: above}               # tracking aims aim_margin above the target
    no_down: {tracking_aim: baseline}              # baseline instead of tracking a target below
    track_better: {track_if_better: true}          # track only a target that beats J_stay
    hyst_no_down: {hysteresis_margin_u_rms: 0.1, tracking_aim: baseline}
  compare_variants: [hysteresis, aim_above, no_down, track_better, hyst_no_down]
