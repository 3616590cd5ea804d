"""Snakemake script: the tuning figure and table."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import pandas as pd

    from turbnav.io.tables import read_table, write_csv_atomic
    from turbnav.study.figures.tuning import figure_tuning

    inp = snakemake.input
    speeds = snakemake.params.speeds
    trials = {s: read_table(p) for s, p in zip(speeds, inp.trials)}
    importance = {s: read_table(p) for s, p in zip(speeds, inp.importance)}
    holdout = {s: read_table(p) for s, p in zip(speeds, inp.rows)}
    table = pd.concat([read_table(p) for p in inp.holdout], ignore_index=True)
    write_csv_atomic(table, snakemake.output.table)
    figure_tuning(trials, importance, holdout, Path(snakemake.output.pdf).with_suffix(""))
    print(table.to_string(), flush=True)
