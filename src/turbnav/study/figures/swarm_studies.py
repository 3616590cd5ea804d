"""Figures of the swarm studies: variants (remedies) against the paper's rule, and swarm
sizes (tables of :mod:`turbnav.study.swarm_studies`)."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure

_COLORS = ("k", "tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def figure_swarm_variants(paired, reference: str, stem):
    """Swarm variants at every speed (columns): (top) <chi_z> against p_target, mean over
    replicates +- its SE over replicates, the baseline from the same positions (p_target
    1) dotted; (bottom) the paired difference to the baseline (mean +- SE over
    replicates): above zero, the swarm beats the baseline. T_p: the first horizon solid,
    the others dashed. ``paired``: :func:`turbnav.study.swarm_studies.paired_swarm_table`."""
    plt = mpl()
    speeds = sorted(set(paired["v_s"]))
    fig, axes = plt.subplots(2, len(speeds), figsize=(5 * len(speeds), 7), squeeze=False)
    variants = [reference] + [v for v in dict.fromkeys(paired["variant"]) if v != reference]
    tps = sorted(set(paired["T_p_T_E"]), reverse=True)
    for j, v_s in enumerate(speeds):
        top, bot = axes[0, j], axes[1, j]
        for i, var in enumerate(variants):
            for k, tp in enumerate(tps):
                g = paired[
                    (paired["variant"] == var)
                    & np.isclose(paired["v_s"], v_s)
                    & np.isclose(paired["T_p_T_E"], tp)
                ].sort_values("p_target")
                if g.empty:
                    continue
                kw = {
                    "color": _COLORS[i % len(_COLORS)],
                    "ls": "-" if k == 0 else "--",
                    "marker": "o" if k == 0 else "s",
                    "ms": 3,
                    "capsize": 2,
                    "lw": 1,
                    "label": f"{var}, $T_p$ = {tp:g} $T_E$" if j == 0 else None,
                }
                top.errorbar(g["p_target"], g["chi"], yerr=g["se_replicates"], **kw)
                g = g[g["p_target"] < 1.0]
                bot.errorbar(g["p_target"], g["diff_baseline"], yerr=g["diff_baseline_se"], **kw)
        b = paired[
            (paired["variant"] == reference)
            & np.isclose(paired["v_s"], v_s)
            & np.isclose(paired["p_target"], 1.0)
        ]
        if len(b):
            top.axhline(
                b["chi"].iloc[0], color="0.5", ls=":", lw=1, label="baseline" if j == 0 else None
            )
        bot.axhline(0.0, color="0.5", ls=":", lw=1)
        top.set_title(f"$v_s$ = {v_s:g} $u_{{\\rm rms}}$", fontsize=10)
        top.set_ylabel(r"$\langle\chi_z\rangle$ (mean over replicates $\pm$ SE)")
        bot.set_ylabel(r"$\langle\chi_z\rangle$ - baseline (paired, $\pm$ SE)")
        bot.set_xlabel(r"$p_{\rm target}$")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out


def figure_swarm_sizes(table, stem):
    """Swarm sizes: (a) the paired difference to the baseline against N (mean +- SE over
    replicates), one line per speed and p_target < 1; (b) the pursuers' mean time to their
    first tracking (tau_eta) against N; (c) the initial pursuers' mean distance to the
    target they intercept at the first control time (eta). ``table``: :func:`turbnav.study.swarm_studies.size_table`."""
    plt = mpl()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    t = table[table["p_target"] < 1.0]
    for i, ((v_s, p), g) in enumerate(t.groupby(["v_s", "p_target"])):
        g = g.sort_values("n_swimmers")
        kw = {"color": _COLORS[i % len(_COLORS)], "marker": "o", "ms": 3, "lw": 1}
        lab = f"$v_s$ = {v_s:g}, $p_{{\\rm target}}$ = {p:g}"
        axes[0].errorbar(
            g["n_swimmers"],
            g["diff_baseline"],
            yerr=g["diff_baseline_se"],
            capsize=2,
            label=lab,
            **kw,
        )
        axes[1].plot(g["n_swimmers"], g["T_int_tau_eta"], **kw)
        axes[2].plot(g["n_swimmers"], g["R0_eta"], **kw)
    axes[0].axhline(0.0, color="0.5", ls=":", lw=1)
    axes[0].set_ylabel(r"$\langle\chi_z\rangle$ - baseline (paired, $\pm$ SE)")
    axes[1].set_ylabel(r"time to first tracking ($\tau_\eta$)")
    axes[2].set_ylabel(r"initial interception distance ($\eta$)")
    for ax, title in zip(
        axes, ("(a) gain over the baseline", "(b) interception time", "(c) interception distance")
    ):
        ax.set_xscale("log")
        ax.set_xlabel("swarm size N (same box)")
        ax.set_title(title, fontsize=10)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
