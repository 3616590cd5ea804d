# Flow ensemble: 8 independent realisations of the default 64^3 flow (Re_lambda ~ 40),
# merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/ensemble.yaml
# Every stage runs per flow (results/<stage>/<flow>/...); results/ensemble/n64/ holds the
# ensemble tables (mean over flows, flow-to-flow SD, SE of the ensemble mean, mean
# within-flow SE, paired differences) and results/figures/n64/ Figs. 1, 3 and 5 drawn from
# them. The first flow is the default flow (same name and seed): its results are reused.
# Cost on 2 cores: ~8x the default workflow (hours); every stage is cached, so an
# interrupted run resumes.

flows:
  - {name: dns64, group: n64, dns: {seed: 1}}
  - {name: dns64-s2, group: n64, dns: {seed: 2}}
  - {name: dns64-s3, group: n64, dns: {seed: 3}}
  - {name: dns64-s4, group: n64, dns: {seed: 4}}
  - {name: dns64-s5, group: n64, dns: {seed: 5}}
  - {name: dns64-s6, group: n64, dns: {seed: 6}}
  - {name: dns64-s7, group: n64, dns: {seed: 7}}
  - {name: dns64-s8, group: n64, dns: {seed: 8}}

local:
  half_split: true        # the optimum chosen on one half of the swimmers, measured on the other
