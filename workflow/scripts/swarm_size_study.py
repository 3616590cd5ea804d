"""Snakemake script: swarms of several sizes, paired with the baseline of their size."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import pandas as pd

    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table, write_csv_atomic
    from turbnav.study.figures.swarm_studies import figure_swarm_sizes
    from turbnav.study.summaries import swarm_run_table
    from turbnav.study.swarm_studies import size_table, tracking_onset

    datasets = [open_dataset(p) for p in snakemake.input.runs]
    runs = swarm_run_table(datasets, read_table(snakemake.input.optimum))
    onsets = pd.DataFrame(
        [
            {
                "run_key": ds.attrs["run_key"],
                "n_swimmers": int(ds.sizes["trajectory"]),
                **tracking_onset(ds),
            }
            for ds in datasets
        ]
    )
    table = size_table(runs, onsets, snakemake.params.reference)
    write_csv_atomic(runs.merge(onsets, on=["run_key", "n_swimmers"]), snakemake.output.runs)
    write_csv_atomic(table, snakemake.output.table)
    figure_swarm_sizes(table, Path(snakemake.output.pdf).with_suffix(""))
    print(table.to_string(), flush=True)
