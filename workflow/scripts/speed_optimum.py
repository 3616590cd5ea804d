"""Snakemake script: the optimal parameters and the baseline of one speed.

The ``script`` form of rule speed_optimum; the ``in_process`` form calls the same function
(config execution.swimmer_jobs, turbnav.jobs)."""

from turbnav.jobs import script_args, speed_optimum_job

speed_optimum_job(**script_args(snakemake))
