"""Snakemake script: guided runs against the population ranked over [T_int, T], paired with
the ordinary guided runs (config/studies/tint_selection.yaml)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import json

    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.figures.selection_studies import figure_tint_selection
    from turbnav.study.population_studies import pair_summary
    from turbnav.study.selection_studies import tint_rows

    cards = {f: json.load(open(c)) for f, c in zip(snakemake.params.flows, snakemake.input.cards)}
    rows = tint_rows(snakemake.params.pairs, cards)
    summary = pair_summary(
        rows,
        ["v_s", "strategy"],
        extra=[
            "T_int_tau_eta",
            "T_int_T_E",
            "overlap",
            "mean_chi_targets_alt",
            "mean_chi_targets_ref",
            "frac_track_alt",
            "frac_track_ref",
        ],
    )
    write_csv_atomic(rows, snakemake.output.runs)
    write_csv_atomic(summary, snakemake.output.table)
    figure_tint_selection(summary, rows, Path(snakemake.output.pdf).with_suffix(""))
    print(summary.to_string(), flush=True)
