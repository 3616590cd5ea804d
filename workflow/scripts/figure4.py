"""Snakemake script: Figure 4 (interception and tracking statistics)."""

import json
from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.atomic import clean_stale_outputs

    clean_stale_outputs(snakemake.output)
    from turbnav.study.guided_series import guided_time_series, mean_over_replicates
    from turbnav.study.figures.fig4 import figure4
    from turbnav.io.results import open_dataset

    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    replicates = {}  # strategy -> the series of each of its replicates
    for p in snakemake.input.guided:
        ds = open_dataset(p)
        replicates.setdefault(ds.attrs["strategy"], []).append(guided_time_series(ds))
        window = max(1, round(1.0 / ds.attrs["dt_ctrl_tau_eta"]))  # one tau_eta
    series = {s: mean_over_replicates(r) for s, r in replicates.items()}
    figure4(
        series,
        float(ds.attrs["v_s_u_rms"]),  # the stats_at speed in u_rms in this flow
        Path(snakemake.output.pdf).with_suffix(""),
        smooth_samples=window,
        variant=snakemake.params.variant,
    )
