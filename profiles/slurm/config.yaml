# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm):
#   pip install snakemake-executor-plugin-slurm
#   snakemake --profile profiles/slurm --configfile config/paper.yaml
# JHTDB jobs (check, card, one lockstep job per speed, cutout) are local rules: they run on
# the submit host, single-threaded, because compute nodes often have no outbound network and
# the jobs mostly wait on the service; the jhtdb resource keeps them serial. Everything else
# (DNS, swimmer runs of a stored flow, summaries, figures) goes to SLURM, swimmer jobs one per
# core. Adjust slurm_partition / slurm_account to your site.
executor: slurm
jobs: 100
cores: 4                      # for the local rules on the submit host
resources:
  - jhtdb=1
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
keep-going: true
default-resources:
  slurm_partition: "standard"
  slurm_account: ""
  runtime: 60                 # minutes
  mem_mb: 4000
  cpus_per_task: 1
set-threads:
  flow_dns: 16
  local_run: 1
set-resources:
  flow_dns:
    runtime: 720
    mem_mb: 64000
    cpus_per_task: 16
  local_run:
    runtime: 240
    mem_mb: 8000
    cpus_per_task: 1
  targets:
    mem_mb: 16000
  figure1:
    mem_mb: 16000
