"""Snakemake script (rule density_table): the denser-populations study's tables and figure
(turbnav.study.density, turbnav.study.figures.density)."""

import json
from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import pandas as pd

    from turbnav.io.results import open_dataset
    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.density import density_row, density_spread, selection_matches
    from turbnav.study.figures.density import figure_density

    p, inp = snakemake.params, snakemake.input
    cards = {f: json.loads(Path(c).read_text()) for f, c in zip(p.flows, inp.cards)}

    # the ordinary population is the N = n_reference point of both designs: the best
    # n_reference of the ordinary pool, run for run
    checks, pool = [], list(inp.pool)
    for (flow, vs), ordinary, k in zip(p.speeds, inp.ordinary, p.n_pool_runs):
        runs, pool = [open_dataset(r) for r in pool[:k]], pool[k:]
        ok = selection_matches(runs, open_dataset(ordinary))
        checks.append({"flow": flow, "vs": vs, "n_reference": p.n_reference, "same": ok})
    checks = pd.DataFrame(checks)
    write_csv_atomic(checks, snakemake.output.check)
    if not checks["same"].all():
        raise RuntimeError(f"ordinary population is not the best n_reference:\n{checks}")

    rows = []
    for (flow, vs, design, _n, strategy), t, alt, ref in zip(
        p.rows, inp.targets, inp.guided, inp.reference
    ):
        row = density_row(open_dataset(alt), open_dataset(ref), open_dataset(t), cards[flow])
        rows.append(
            {
                "flow": flow,
                "vs": vs,
                "v_s": float(open_dataset(alt).attrs["v_s_u_rms"]),
                "design": design,
                "strategy": strategy,
            }
            | row  # fmt: skip
        )
    table = pd.DataFrame(rows)
    spread = density_spread(table)
    write_csv_atomic(table, snakemake.output.table)
    write_csv_atomic(spread, snakemake.output.spread)
    figure_density(spread, Path(snakemake.output.pdf).with_suffix(""), p.n_reference)
    cols = ["v_s", "design", "n_target", "strategy", "quantity", "mean", "sd_flows"]
    with pd.option_context("display.width", 200, "display.max_rows", 2000):
        print(checks.to_string(), spread[cols + ["mean_se_within"]].to_string(), sep="\n\n")
