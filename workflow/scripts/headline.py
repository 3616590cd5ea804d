"""Snakemake script: the paper's headline numbers beside this run's (CSV and Markdown)."""

import json
from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.tables import read_table

    from turbnav.study.headline import headline_table
    from turbnav.study.markdown import table_markdown
    from turbnav.io.tables import write_csv_atomic

    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    swarm = read_table(snakemake.input.swarm[0]) if snakemake.input.swarm else None
    table = headline_table(
        read_table(snakemake.input.optimum),
        read_table(snakemake.input.guided),
        swarm,
        card,
        snakemake.params.variant,
        snakemake.params.swarm_label,
        getattr(snakemake.params, "swarm_n_swimmers", None),
    )
    write_csv_atomic(table, snakemake.output.csv)
    md = Path(snakemake.output.md)
    tmp = md.with_name(md.name + ".tmp")
    tmp.write_text(
        "# Headline numbers: paper vs this run\n\nStandard errors of this one flow (the "
        "flow-to-flow scatter is larger; docs/results.md). se_replicates: from the spread "
        "over independent initial-position seeds (n_replicates of them; NaN with one); "
        "se_within_run: over the swimmers of one run, averaged over replicates (for a "
        "swarm, whose swimmers are coupled, it understates the uncertainty); se: the first "
        "where there are replicates, else the second.\n\n" + table_markdown(table)
    )
    tmp.replace(md)
    print(table.to_string(), flush=True)
