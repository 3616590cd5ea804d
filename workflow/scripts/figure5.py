"""Snakemake script: Figure 5 (swarm navigation)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.tables import read_table

    from turbnav.study.swarm_series import (
        baseline_split_series,
        mean_over_replicates,
        role_vz_series,
    )
    from turbnav.core.units import fmt_value
    from turbnav.study.figures.fig5 import figure5
    from turbnav.io.results import open_dataset

    swarm = read_table(snakemake.input.summary)
    # swarm.variant at the main size (the summary also has swarm.compare_variants and sizes)
    swarm = swarm[swarm.variant == snakemake.params.variant]
    n_main = getattr(snakemake.params, "n_swimmers", None)
    if n_main is not None and "n_swimmers" in swarm:
        swarm = swarm[swarm.n_swimmers == int(n_main)]
    guided = read_table(snakemake.input.guided)
    guided = guided[guided.variant == snakemake.params.variant]
    optimum = read_table(snakemake.input.optimum)
    roles = split = None
    label = ""
    f5 = snakemake.params.fig5b
    if snakemake.input.fig5b:
        roles = mean_over_replicates(
            [role_vz_series(open_dataset(p)) for p in snakemake.input.fig5b]
        )
        b = optimum[(optimum.baseline) & (optimum.speed == snakemake.params.fig5b_speed)].iloc[0]
        key = f"{b.strategy}-{fmt_value(b.param_opt)}"
        base = [p for p in snakemake.input.local if Path(p).stem == key][0]
        split = baseline_split_series(open_dataset(base))
        label = (
            f"$v_{{\\rm s}}$ = {f5['v_s']}, $p_{{\\rm target}}={f5['p_target']:g}$, "
            f"$T_{{\\rm p}}={f5['T_p_T_E']:g}T_{{\\rm E}}$"
            + (f", mean of {roles['n_replicates']} replicates" if roles["n_replicates"] > 1 else "")
        )
    figure5(
        swarm,
        optimum,
        guided,
        roles,
        split,
        Path(snakemake.output.pdf).with_suffix(""),
        fig5b_label=label,
        variant=snakemake.params.variant,
    )
