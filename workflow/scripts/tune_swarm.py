"""Snakemake script: one speed's Optuna study of the swarm's guided parameters."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.pipeline.tuning_job import tune_job

    tune_job(
        **{
            k: getattr(snakemake, k)
            for k in ("input", "output", "params", "wildcards", "threads", "log")
        }
    )
