# Snakemake profile for the single-node SLURM cluster of this machine (cluster/slurm-local.sh,
# partition "local", this machine's CPUs); the same settings as profiles/slurm, sized for it:
#   pip install -e ".[slurm]" && cluster/slurm-local.sh start
#   snakemake --profile profiles/slurm-local --configfile config/smoke.yaml
# Every job but the JHTDB local rules is a SLURM job. Swimmer jobs run as scripts (config
# execution.swimmer_jobs: script; an in-process job would need this Snakemake process's
# numba warm-up) and are grouped: --group-components packs that many independent jobs of a
# rule into one SLURM job, which runs them with the local executor on the CPUs it was given,
# so a 1-3 s job pays no sbatch, queue wait or Snakemake start-up of its own (README,
# "Running on a cluster", for the measured overheads). Threads are the config's
# (threads.flow, threads.swimmers), so results are bit-identical to a local run.
executor: slurm
jobs: 20                      # SLURM jobs queued or running at once
# local rules on the submit host (the JHTDB jobs, serial anyway: jhtdb=1) and the CPU limit
# of a group job: the plugin runs a group's jobs one after another (its jobstep executor
# takes --jobs 1), so a group job asks for 1 CPU and two groups share the 2 CPUs
cores: 1
resources:
  - jhtdb=1
config:
  - "execution={swimmer_jobs: script}"
latency-wait: 30
retries: 1
rerun-incomplete: true
keep-going: true
# no accounting daemon here: follow jobs with squeue (MinJobAge=3600 in the slurm.conf);
# the first status check after a submission comes after this many seconds, not 40
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 5
slurm-no-account: true
default-resources:
  slurm_partition: "local"
  runtime: 60                 # minutes
  mem_mb: 2000
set-resources:
  flow_dns:
    mem_mb: 8000
  figure1:
    mem_mb: 4000
groups:
  - local_run=local
  - speed_optimum=tables
  - targets=tables
  - guided_run=guided
  - swarm_run=swarm
group-components:
  - local=13
  - tables=14
  - guided=7
  - swarm=12
