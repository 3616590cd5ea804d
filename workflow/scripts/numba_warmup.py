"""Snakemake script: compile every numba kernel into the cache before parallel jobs."""
from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.warmup import compile_all

    compile_all()
