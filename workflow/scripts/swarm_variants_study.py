"""Snakemake script: the swarm variants (remedies) against the paper's rule, paired."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.tables import read_table, write_csv_atomic
    from turbnav.study.figures.swarm_studies import figure_swarm_variants
    from turbnav.study.swarm_studies import paired_swarm_table

    table = paired_swarm_table(read_table(snakemake.input.runs), snakemake.params.reference)
    write_csv_atomic(table, snakemake.output.table)
    figure_swarm_variants(
        table, snakemake.params.reference, Path(snakemake.output.pdf).with_suffix("")
    )
    print(table.to_string(), flush=True)
