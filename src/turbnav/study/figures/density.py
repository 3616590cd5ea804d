"""Figure of the denser-populations study (tables of :mod:`turbnav.study.density`)."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "k")
_DESIGN_STYLE = {
    "top": {"ls": "-", "marker": "o", "label": "fixed pool (top N)"},
    "frac": {"ls": "--", "marker": "s", "label": "fixed fraction (pool grows)"},
}
_PANELS = (
    ("diff", "gain", r"$\langle\chi_z\rangle - \langle\chi_z\rangle_{{N={ref}}}$ (paired)"),
    ("R_first_L", "interception distance", r"$|R|$ to the chosen target at $t_0$ ($L$)"),
    ("T_int_median_T_E", "interception time", r"median $T_{{\rm int}}$ ($T_E$)"),
)


def figure_density(spread, stem, n_reference: int = 1000):
    """Guided runs against denser populations: per guided strategy (rows), (a) the paired
    difference of <chi_z> to the population of ``n_reference`` targets, (b) the mean
    distance |R| to the chosen target at the first decision (L) with the mean
    nearest-target distance of uniform targets (grey, ~N^(-1/3)) and the measured
    nearest-target distance at t0 (dotted), (c) the median time to first tracking (T_E),
    each against N_target (targets per box) on a log axis; colour: speed, line: design.
    Points are the means over flows, bars the flow-to-flow SD.
    ``spread``: :func:`turbnav.study.density.density_spread`."""
    plt = mpl()
    strategies = list(dict.fromkeys(spread["strategy"]))
    speeds = sorted(set(spread["v_s"]))
    fig, axes = plt.subplots(len(strategies), 3, figsize=(14, 3.8 * len(strategies)), squeeze=False)
    for i, strat in enumerate(strategies):
        for j, (q, title, ylabel) in enumerate(_PANELS):
            ax = axes[i, j]
            for k, v_s in enumerate(speeds):
                for design, style in _DESIGN_STYLE.items():
                    g = spread[
                        (spread["strategy"] == strat)
                        & np.isclose(spread["v_s"], v_s)
                        & (spread["design"] == design)
                        & (spread["quantity"] == q)
                    ].sort_values("n_target")
                    if g.empty:
                        continue
                    lab = (
                        f"{v_s:g} $u_{{\\rm rms}}$, {style['label']}" if (i, j) == (0, 0) else None
                    )
                    ax.errorbar(
                        g["n_target"] * (1.03 if design == "frac" else 1.0),
                        g["mean"],
                        yerr=g["sd_flows"],
                        color=_COLORS[k % len(_COLORS)],
                        ls=style["ls"],
                        marker=style["marker"],
                        ms=3,
                        lw=1,
                        capsize=2,
                        label=lab,
                    )
                    if q == "R_first_L":
                        d = spread[
                            (spread["strategy"] == strat)
                            & np.isclose(spread["v_s"], v_s)
                            & (spread["design"] == design)
                            & (spread["quantity"] == "d_near_L")
                        ].sort_values("n_target")
                        first = k == 0 and design == "top"
                        ax.plot(
                            d["n_target"], d["mean"], color=_COLORS[k % len(_COLORS)], ls=":",
                            lw=0.8, label="nearest target at $t_0$" if first else None,
                        )  # fmt: skip
            if q == "diff":
                ax.axhline(0.0, color="0.5", ls=":", lw=1)
                ax.axvline(n_reference, color="0.8", lw=0.8)
            if q == "R_first_L" and "d_near_uniform_L" in set(spread["quantity"]):
                u = (
                    spread[spread["quantity"] == "d_near_uniform_L"]
                    .groupby("n_target")["mean"]
                    .mean()
                )
                ax.plot(u.index, u.values, color="0.6", lw=2, alpha=0.6, label="uniform targets")
                ax.legend(fontsize=7)
            ax.set_xscale("log")
            ticks = sorted(set(spread["n_target"]))
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
            ax.set_xlabel(r"$N_{\rm target}$ (targets per box $L_{\rm box}^3$)")
            ax.set_ylabel(ylabel.format(ref=n_reference))
            ax.set_title(f"({'abc'[j]}) {strat}: {title}", fontsize=10)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
