# Two-flow ensemble of the tiny smoke flow (CI): merged over config/config.yaml and
# config/smoke.yaml,
#   snakemake --cores 2 --configfile config/smoke.yaml config/smoke_ensemble.yaml
# One speed is given in Kolmogorov units, so each flow runs it at its own u_rms speed.

flows:
  - {name: smoke24, group: smoke}
  - {name: smoke24-s4, group: smoke, dns: {seed: 4}}

local:
  v_s: [0.5 u_rms, 2.0 u_rms, 4 u_eta]
  half_split: true

guided:
  v_s: [0.5 u_rms, 2.0 u_rms]

reynolds:
  speed: 2.0 u_rms
  swarm_speed: 2.0 u_rms
  n_boot: 200
