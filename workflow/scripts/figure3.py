"""Snakemake script: Figure 3 (guided strategies)."""

import json
from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.atomic import clean_stale_outputs

    clean_stale_outputs(snakemake.output)
    from turbnav.io.tables import read_table

    import numpy as np

    from turbnav.study.guided_series import mean_vz_series
    from turbnav.core.units import Speed, fmt_value
    from turbnav.study.figures.fig3 import figure3
    from turbnav.io.results import open_dataset

    summary = read_table(snakemake.input.summary)
    summary = summary[summary.variant == snakemake.params.variant]
    optimum = read_table(snakemake.input.optimum)
    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    # (speed token, strategy) -> every replicate's run (<strategy>.zarr, <strategy>-r<r>.zarr)
    guided = {}
    for p in snakemake.input.guided:
        key = (Path(p).parent.name[2:], Path(p).stem.split("-r")[0])
        guided.setdefault(key, []).append(p)
    local = {Path(p).parent.name[2:] + "/" + Path(p).stem: p for p in snakemake.input.local}
    targets = dict(zip(snakemake.params.vz_at, snakemake.input.targets))

    def v_of(vs):  # the speed token's value in u_rms in this flow
        return float(optimum[optimum.speed == vs].v_s.iloc[0])

    def baseline_run(vs):
        b = optimum[(optimum.baseline) & (optimum.speed == vs)].iloc[0]
        return open_dataset(local[f"{vs}/{b.strategy}-{fmt_value(b.param_opt)}"])

    def replicates_vz(paths):  # interval-mean <v_z>(t), averaged over replicates
        series = [mean_vz_series(open_dataset(p)) for p in paths]
        return series[0][0], np.mean([v for _, v in series], axis=0)

    strategies = sorted({s for _, s in guided})
    distributions = {}
    for vs in snakemake.params.p_chi_at:  # the swimmers of every replicate pooled
        d = {
            s: np.concatenate([open_dataset(p)["chi_z"].values for p in guided[(vs, s)]])
            for s in strategies
        }
        d["baseline"] = baseline_run(vs)["chi_z"].values
        distributions[v_of(vs)] = d
    vz = {}
    for vs in snakemake.params.vz_at:
        d = {s: replicates_vz(guided[(vs, s)]) for s in strategies}
        d["baseline"] = mean_vz_series(baseline_run(vs))
        d["targets"] = mean_vz_series(open_dataset(targets[vs]))
        vz[v_of(vs)] = d
    figure3(
        summary,
        optimum,
        distributions,
        vz,
        Path(snakemake.output.pdf).with_suffix(""),
        card=card,
        missing=[Speed.from_token(v).label for v in snakemake.params.missing],
        variant=snakemake.params.variant,
    )
