"""Snakemake script (rule random_pool_run): one run of swimmers with fixed isotropic random
headings (strategy random_dir, turbnav.swim.random_direction) at one speed, through the job
of rule local_run (turbnav.pipeline.local_job): the same integrator, store checks and
dataset as every local run. Importing turbnav.swim.random_direction registers the strategy
(unlisted: in no local sweep, figure or table of the workflow); a fresh process, so the
Snakemake process's registry never holds it."""

from types import SimpleNamespace

import turbnav.swim.random_direction as random_direction
from turbnav.pipeline.local_job import local_job

local_job(
    snakemake.input,
    snakemake.output,
    snakemake.params,
    SimpleNamespace(
        strategy=random_direction.RANDOM_DIR.name, vs=snakemake.wildcards.vs, param="0"
    ),
    snakemake.threads,
    snakemake.log,
    in_process=False,
)
