# Study: targets chosen by their exploitable performance (issue 25, item 1; the paper's
# Discussion: "target selection could instead be based on the typical interception time
# T_int, favoring trajectories that remain high-performing when they are likely to be
# closely tracked"). Per flow, speed and guided strategy, T_int is the median time to first
# tracking of the ordinary guided run; the population is ranked by chi_z over [T_int, T]
# instead of [0, T], and the guided run against it starts from the same positions as the
# ordinary one (paired). Four flows of config/ensemble.yaml give the flow-to-flow spread.
# Merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/tint_selection.yaml
# Table results/studies/tint_selection/table.csv (per flow: runs.csv), figure
# results/figures/studies/tint_selection.*; results in docs/results.md, "Targets chosen by
# their exploitable performance".

flows:
  - {name: dns64, group: n64, dns: {seed: 1}}
  - {name: dns64-s2, group: n64, dns: {seed: 2}}
  - {name: dns64-s3, group: n64, dns: {seed: 3}}
  - {name: dns64-s4, group: n64, dns: {seed: 4}}

local:
  half_split: true

# the swarm stage is not part of this study: it runs on the default flow only
swarm:
  flows: [dns64]

tint_selection_study:
  v_s: [0.22 u_rms, 0.89 u_rms, 2 u_rms, 4 u_rms]   # 4 of the 7 speeds (null: every one)
  # rescaled: the guided lengths in large-scale units, so that the mean distance to the
  # nearest of 1000 targets is ~12 r_track, as in the paper's flow. With the paper's
  # values in eta (variant paper: r_track = 10 eta ~ 0.45 L here) most swimmers start
  # within r_track of a target, the median time to first tracking is 0 at most speeds and
  # the selection over [T_int, T] is the paper's (docs/results.md).
  variant: rescaled
  strategies: [greedy, pred]
  statistic: median
