# Study: denser target populations (issue 25, item 4; the paper's Discussion: "a denser
# target population would reduce typical interception distances"). Per flow and speed,
# populations of N_target targets in two designs: top<N>, the N best of the ordinary pool
# (13 built-in runs x 1000 swimmers: denser, but lower quality at large N), and frac<N>, the
# N best of a pool grown at the paper's selected fraction 1000/13000 (N x 13 trajectories,
# from initial-position replicates of every pool run: denser at fixed quality). N = 1000 is
# the ordinary population (its guided run is the paired reference). Greedy and predictive
# guidance run against each population from the ordinary guided runs' initial positions.
# The fixed-fraction pool costs 13 local runs per speed and replicate beyond the first (39
# for frac4000): on the shared 2-core machine the fixed pool runs at three speeds, the
# fixed fraction at 2 u_rms only (add speeds to frac_v_s: only their jobs run). 4 flows,
# for the flow-to-flow spread. Merged over
# config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/density.yaml
# Tables results/studies/density/{table,spread,reference_check}.csv, figure
# results/figures/studies/density.{pdf,png}; results in docs/studies/density.md.

flows:
  - {name: dns64, group: n64, dns: {seed: 1}}
  - {name: dns64-s2, group: n64, dns: {seed: 2}}
  - {name: dns64-s3, group: n64, dns: {seed: 3}}
  - {name: dns64-s4, group: n64, dns: {seed: 4}}
local: {half_split: true}

density_study:
  v_s: [0.89 u_rms, 2 u_rms, 4 u_rms]
  frac_v_s: [2 u_rms]                # design frac (each in v_s); null: the speeds of v_s
  n_target: [250, 500, 1000, 2000, 4000]
  designs: [top, frac]
  variant: paper
  strategies: [greedy, pred]
