# Snakemake profile for the single-node SLURM cluster of this machine (cluster/slurm-local.sh,
# partition "local", this machine's CPUs; profiles/slurm is the one for a real site):
#   pip install -e ".[slurm]" && cluster/slurm-local.sh start
#   snakemake --profile profiles/slurm-local --configfile config/smoke.yaml
# Every job but the JHTDB local rules is a SLURM job. Swimmer jobs run as scripts (config
# execution.swimmer_jobs: script; an in-process job would need this Snakemake process's
# numba warm-up) and are grouped: --group-components packs that many independent jobs of a
# rule into one SLURM job, so they share one sbatch, one wait in the queue and one status
# poll; inside it the plugin still starts each job as a job step (srun and a Snakemake
# process of its own), one after another. Sizes: at least one group per CPU in the smoke
# config, 7 jobs a group in the default one (README, "Running on a cluster").
# cores: 1 caps every rule's threads at 1 (flow_dns included; the swimmer kernels and a
# small DNS give bit-identical results with 1 and 2 threads), results are those of a local
# run.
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
  - local=7
  - tables=14
  - guided=4
  - swarm=6
