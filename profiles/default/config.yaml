# Workflow profile, used by every `snakemake` run from this repository (Snakemake reads
# profiles/default next to the Snakefile unless --workflow-profile none).
# In-process swimmer jobs (config execution.swimmer_jobs: in_process) are `run:` jobs;
# Snakemake's local executor runs them in threads of its own process only with
# --force-use-threads (else it spawns a new Snakemake process per job).
force-use-threads: true
