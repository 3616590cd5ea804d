"""Snakemake script: the tuned values, the paper's and the baseline on held-out flows."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.pipeline.tuning_job import holdout_job

    holdout_job(
        **{
            k: getattr(snakemake, k)
            for k in ("input", "output", "params", "wildcards", "threads", "log")
        }
    )
