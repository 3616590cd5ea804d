"""Snakemake script: the single-scale study's tables and figure (turbnav.study.single_scale)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import json

    import pandas as pd

    from turbnav.core.units import speed_token
    from turbnav.io.atomic import clean_stale_outputs
    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table, write_csv_atomic
    from turbnav.study.figures.single_scale import figure_single_scale
    from turbnav.study.single_scale import flow_values, ladder_table, spread_table, study_markdown
    from turbnav.study.summaries import guided_summary

    clean_stale_outputs(snakemake.output)
    par = snakemake.params
    kinds = dict(par.kinds)
    names = list(kinds)
    cards, flows = {}, {}
    for name, card, optimum in zip(names, snakemake.input.cards, snakemake.input.optimum):
        with open(card) as fh:
            cards[name] = json.load(fh)
        opt = read_table(optimum)
        runs = par.guided.get(name, [])
        flows[name] = {
            "kind": kinds[name],
            "optimum": opt,
            # the guided summary of the runs listed (for the reference flows possibly a
            # subset of the variants their own summary would need)
            "guided": guided_summary((open_dataset(p) for p in runs), opt) if runs else None,
            "swarm": read_table(par.swarm[name]) if name in par.swarm else None,
        }
        print(f"[single_scale] {name} ({kinds[name]}): {len(runs)} guided runs", flush=True)
    values = flow_values(
        flows,
        swarm_variant=par.swarm_variant,
        swarm_p_targets=list(par.swarm_p_targets),
        swarm_p=par.swarm_p,
        swarm_T_p=par.swarm_T_p,
        swarm_T_ps=list(par.swarm_T_ps),
    )
    spread = spread_table(values)
    allrows = spread.rename(columns={"mean": "value", "mean_se_within": "se_within"})
    table = pd.concat([values, allrows.assign(flow="all")], ignore_index=True)
    write_csv_atomic(table, snakemake.output.table)
    ladder = None
    if par.ladder:
        tokens = {f["v_s"]: speed_token(f["v_s"], "ladder.fits.v_s") for f in par.ladder["fits"]}
        ladder = ladder_table(values, cards, kinds, dict(par.ladder), tokens)
    write_csv_atomic(ladder if ladder is not None else pd.DataFrame(), snakemake.output.ladder)
    kind_list = list(dict.fromkeys(kinds.values()))
    md = ["Cells: mean over flows [flow-to-flow SD] (mean within-flow SE).\n"]
    for variant in sorted(set(values["variant"]) - {""}):
        md.append(f"\n## variant {variant}\n\n")
        md.append(
            study_markdown(
                spread,
                ["best_local", "greedy", "pred", "greedy/best_local", "pred/best_local"],
                variant,
                kind_list,
            )
        )
        swarm_q = ["swarm_best/pred", f"swarm_p{par.swarm_p:g}/pred"]
        if ((spread["variant"] == variant) & spread["quantity"].isin(swarm_q)).any():
            md.append("\n" + study_markdown(spread, swarm_q, variant, kind_list))
    if ladder is not None:
        md.append("\n## Reynolds ladder\n\n" + ladder.to_markdown(index=False, floatfmt=".3f"))
    out = Path(snakemake.output.md)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text("".join(md) + "\n")
    tmp.replace(out)
    figure_single_scale(spread, ladder, Path(snakemake.output.pdf).with_suffix(""), kinds=kind_list)
    print("".join(md), flush=True)
