# Study: random-direction trajectories in the target pool (issue 25, item 3; the paper's
# Discussion: "including trajectories with fixed random swimming directions could broaden
# the target population"). At every speed of local.v_s, n_random_runs runs of swimmers with
# fixed isotropic random headings (swimmers.n_swimmers each) join the ordinary pool of the
# built-in strategies; the paper's rule selects targets.n_target targets from it; greedy and
# predictive guidance run against that population from the initial positions of the
# ordinary guided runs (paired). 4 flows, for the flow-to-flow spread. Merged over
# config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/random_pool.yaml
# Tables results/studies/random_pool/{table,populations,guided}.csv, figure
# results/figures/studies/random_pool.{pdf,png}; results in docs/studies/random_pool.md.

flows:
  - {name: dns64, group: n64, dns: {seed: 1}}
  - {name: dns64-s2, group: n64, dns: {seed: 2}}
  - {name: dns64-s3, group: n64, dns: {seed: 3}}
  - {name: dns64-s4, group: n64, dns: {seed: 4}}
local: {half_split: true}

random_pool_study:
  v_s: null             # null: every speed of local.v_s
  n_random_runs: 1      # random-direction runs per speed, 1000 swimmers each
  variant: paper        # guided variant of the paired runs
  strategies: [greedy, pred]
