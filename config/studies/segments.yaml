# Study: segments and switching, the interception-exploitation trade-off (issue 25, item
# 2). The baseline trajectories are cut into segments of length T_seg = T/n (n = 8, 4, 2;
# n = 1 is the ordinary population); per segment window the n_target trajectories with the
# largest chi_z over the window form the population of that window, and the guided swimmers
# choose among the active window's targets (their interceptions and J_stay end with the
# window; turbnav.swim.guidance.TargetSegment). Paired with the ordinary guided run (same
# positions) on four flows of config/ensemble.yaml. Merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/segments.yaml
# Table results/studies/segments/table.csv (per flow: runs.csv), figure
# results/figures/studies/segments.*; results in docs/results.md, "Segments and switching".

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

segments_study:
  n_segments: [8, 4, 2]
  v_s: [0.22 u_rms, 0.89 u_rms, 2 u_rms, 4 u_rms]   # 4 of the 7 speeds
  variant: paper
  # greedy pursues the nearest target of the active window; predictive control weighs an
  # interception against what the target still gains before the window ends
  strategies: [greedy, pred]
