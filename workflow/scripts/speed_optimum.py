"""Snakemake script: the optimal parameters and the baseline of one speed."""

from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.analysis import optimum_table, summarize_runs
    from turbnav.store import clean_stale_outputs, open_dataset
    from turbnav.tables import write_csv_atomic

    clean_stale_outputs(snakemake.output)
    optimum = optimum_table(summarize_runs(open_dataset(p) for p in snakemake.input.runs))
    write_csv_atomic(optimum, snakemake.output[0])
    print(optimum.to_string(), flush=True)
