"""Snakemake script: guided runs against the population ranked over [T_int, T], paired with
the ordinary guided runs (config/studies/tint_selection.yaml)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import json

    from turbnav.io.results import open_dataset
    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.figures.selection_studies import figure_tint_selection
    from turbnav.study.population_studies import pair_summary, paired_rows
    from turbnav.study.selection_studies import target_overlap

    cards = {f: json.load(open(c)) for f, c in zip(snakemake.params.flows, snakemake.input.cards)}
    pairs = [
        {k: p[k] for k in ("flow", "v_s", "strategy", "alt", "ref")} for p in snakemake.params.pairs
    ]
    rows = paired_rows(pairs, {f: c["integral_length"] for f, c in cards.items()})
    rows["v_s"] = rows["v_s"].astype(float)
    extra = []
    for p in snakemake.params.pairs:
        alt, ref = open_dataset(p["alt_targets"]), open_dataset(p["ref_targets"])
        extra.append(
            {
                "T_int_tau_eta": alt.attrs["T_int_tau_eta"],
                "T_int_T_E": alt.attrs["T_int_T_E"],
                "overlap": target_overlap(alt, ref),
                "threshold_window": alt.attrs["threshold_chi_z"],
                "mean_chi_targets_alt": float(alt["chi_z"].mean()),
                "mean_chi_targets_ref": float(ref["chi_z"].mean()),
            }
        )
    for k in extra[0]:
        rows[k] = [e[k] for e in extra]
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
