"""Snakemake script (rule random_pool_table): the random-pool study's tables and figure
(turbnav.study.random_pool, turbnav.study.figures.random_pool)."""

import json
from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import pandas as pd

    from turbnav.io.results import open_dataset
    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.figures.random_pool import figure_random_pool
    from turbnav.study.random_pool import guided_rows, population_row, summary_table

    p = snakemake.params
    cards = {f: json.loads(Path(c).read_text()) for f, c in zip(p.flows, snakemake.input.cards)}
    pops = []
    for (flow, vs), ref, alt in zip(
        p.speeds, snakemake.input.paper_targets, snakemake.input.random_targets
    ):
        pops.append(population_row(flow, vs, "paper", open_dataset(ref), cards[flow]))
        pops.append(population_row(flow, vs, "random", open_dataset(alt), cards[flow]))
    populations = pd.DataFrame(pops)
    guided = pd.DataFrame(
        [
            guided_rows(flow, vs, strategy, open_dataset(alt), open_dataset(ref))
            for (flow, vs, strategy), alt, ref in zip(
                p.guided, snakemake.input.guided_random, snakemake.input.guided_paper
            )
        ]
    )
    table = summary_table(populations, guided)
    write_csv_atomic(populations, snakemake.output.populations)
    write_csv_atomic(guided, snakemake.output.guided)
    write_csv_atomic(table, snakemake.output.table)
    figure_random_pool(populations, guided, Path(snakemake.output.pdf).with_suffix(""))
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(populations.to_string(), guided.to_string(), table.to_string(), sep="\n\n")
