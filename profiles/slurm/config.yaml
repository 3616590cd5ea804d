# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm):
#   pip install -e ".[slurm]"
#   snakemake --profile profiles/slurm --configfile config/paper.yaml
# JHTDB jobs (check, card, one lockstep job per speed, cutout) are local rules: they run on
# the submit host, single-threaded, because compute nodes often have no outbound network and
# the jobs mostly wait on the service; the jhtdb resource keeps them serial. Everything else
# (DNS, swimmer runs of a stored flow, summaries, figures) goes to SLURM. Swimmer jobs run as
# scripts (an in-process job needs the numba warm-up of this Snakemake process) and are
# submitted as job arrays: one sbatch per batch of ready jobs of a rule, one task per job,
# one core each. (Snakemake groups, as in profiles/slurm-local, suit a small cluster: the
# plugin runs a group's jobs one after another yet asks for min(jobs, cores) CPUs, and
# `cores` also caps every rule's threads, flow_dns's 16 included.) README, "Running on a
# cluster", has the overheads measured on a single-node cluster. Adjust slurm_partition /
# slurm_account to your site; set-threads changes a job's thread count, which results do
# not depend on for the swimmer kernels (tested with 1 and 2 threads) and did not for a
# small DNS (1 and 2 threads, bit-identical); 16 DNS threads are not checked.
executor: slurm
jobs: 100
cores: 16                     # local rules on the submit host; caps every rule's threads
resources:
  - jhtdb=1
config:
  - "execution={swimmer_jobs: script}"
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
keep-going: true
slurm-array-jobs: "local_run,guided_run,swarm_run"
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
