"""Figure of the single-scale study: guided / best local against v_s for the DNS and the
single-scale flows, with flow-to-flow bars and the Reynolds ladder's prediction (tables of
:mod:`turbnav.study.single_scale`)."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import speed_axis

_KIND_STYLE = (
    {"color": "k", "marker": "o"},
    {"color": "tab:red", "marker": "s"},
    {"color": "tab:blue", "marker": "^"},
)


def figure_single_scale(spread, ladder, stem, variant: str = "paper", kinds=None):
    """Three panels against v_s (u_rms, log axis): (a) greedy / best local, (b) predictive /
    best local, (c) the best swarm with p_target < 1 over predictive guidance. Each kind of
    flow: the mean over its flows, bars the flow-to-flow SD (thin caps: the mean within-flow
    SE); the ratio 1 dotted. In (b) the Reynolds ladder's prediction at each kind's flows
    (open markers, ``ladder``: :func:`turbnav.study.single_scale.ladder_table`).
    ``spread``: :func:`turbnav.study.single_scale.spread_table`. Dashed: the other guided
    variants where present."""
    plt = mpl()
    kinds = list(kinds or dict.fromkeys(spread["kind"]))
    quantities = ("greedy/best_local", "pred/best_local", "swarm_best/pred")
    titles = ("(a) greedy / best local", "(b) predictive / best local", "(c) best swarm / pred")
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    variants = [variant] + [v for v in dict.fromkeys(spread["variant"]) if v not in ("", variant)]
    for ax, q, title in zip(axes, quantities, titles):
        speeds = []
        for i, kind in enumerate(kinds):
            st = _KIND_STYLE[i % len(_KIND_STYLE)]
            for j, var in enumerate(variants):
                g = spread[
                    (spread["kind"] == kind)
                    & (spread["quantity"] == q)
                    & (spread["variant"] == var)
                ].sort_values("v_s")
                if g.empty:
                    continue
                # a small offset per kind so the bars do not overlap
                x = g["v_s"].to_numpy(float) * (1 + 0.025 * (i - (len(kinds) - 1) / 2))
                speeds += list(g["v_s"])
                sd = np.nan_to_num(g["sd_flows"].to_numpy(float))
                ax.errorbar(
                    x,
                    g["mean"],
                    yerr=sd,
                    ls="-" if j == 0 else "--",
                    lw=1.2 if j == 0 else 0.8,
                    ms=4,
                    capsize=3,
                    mfc=st["color"] if j == 0 else "white",
                    label=f"{kind}, {var} (n = {int(g['n_flows'].max())})",
                    **st,
                )
                if j == 0:
                    ax.errorbar(
                        x, g["mean"], yerr=g["mean_se_within"], ls="none", capsize=1.5,
                        color=st["color"], lw=0.6,
                    )  # fmt: skip
            if q == "pred/best_local" and ladder is not None and len(ladder):
                lt = ladder[(ladder["kind"] == kind) & (ladder["variant"] == variant)]
                if len(lt):
                    vs = np.array([float(s) for s in lt["speed"]])
                    ax.plot(
                        vs,
                        lt["predicted"],
                        ls=":",
                        marker=st["marker"],
                        mfc="none",
                        ms=8,
                        color=st["color"],
                        label=f"ladder at {kind} ($u_{{\\rm rms}}/u_\\eta$ = "
                        f"{lt['u_rms_over_u_eta'].iloc[0]:.2f})",
                    )
        ax.axhline(1.0, color="0.5", ls=":", lw=1)
        if speeds:
            speed_axis(ax, speeds)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("ratio (mean over flows; bars: flow-to-flow SD)")
        ax.legend(fontsize=6.5)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
