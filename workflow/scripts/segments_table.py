"""Snakemake script: guided runs against populations of trajectory segments, paired with the
ordinary guided runs (config/studies/segments.yaml)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import json

    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.figures.selection_studies import figure_segments
    from turbnav.study.population_studies import pair_summary
    from turbnav.study.selection_studies import segments_rows

    cards = {f: json.load(open(c)) for f, c in zip(snakemake.params.flows, snakemake.input.cards)}
    rows = segments_rows(snakemake.params.pairs, cards)
    summary = pair_summary(
        rows,
        ["v_s", "strategy", "n_segments"],
        extra=[
            "T_seg_T_E",
            "T_seg_tau_eta",
            "frac_intercept_alt",
            "frac_track_alt",
            "frac_baseline_alt",
            "T_int_median_tau_eta_alt",
        ],
    )
    write_csv_atomic(rows, snakemake.output.runs)
    write_csv_atomic(summary, snakemake.output.table)
    figure_segments(summary, rows, Path(snakemake.output.pdf).with_suffix(""))
    print(summary.to_string(), flush=True)
