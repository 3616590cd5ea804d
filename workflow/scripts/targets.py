"""Snakemake script: the target population at one v_s from all its baseline runs.

The ``script`` form of rule targets; the ``in_process`` form calls the same function
(config execution.swimmer_jobs, turbnav.jobs)."""

from turbnav.jobs import script_args, targets_job

targets_job(**script_args(snakemake))
