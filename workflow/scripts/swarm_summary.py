"""Snakemake script: the swarm summary table (one row per configuration, statistics over its
replicates) and the run table (one row per run)."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table, write_csv_atomic
    from turbnav.study.summaries import swarm_run_table, swarm_summary

    optimum = read_table(snakemake.input.optimum)
    runs = swarm_run_table((open_dataset(p) for p in snakemake.input.runs), optimum)
    table = swarm_summary((), optimum, runs=runs)
    write_csv_atomic(table, snakemake.output[0])
    if getattr(snakemake.output, "runs", None):
        write_csv_atomic(runs, snakemake.output.runs)
    print(table.to_string(), flush=True)
