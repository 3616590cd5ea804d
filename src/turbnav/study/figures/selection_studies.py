"""Figures of the target-selection studies (tables of
:mod:`turbnav.study.population_studies` and :mod:`turbnav.study.selection_studies`):
selection over [T_int, T], and populations of trajectory segments."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import speed_axis

_STRATEGY_STYLE = {
    "greedy": {"color": "tab:blue", "marker": "o", "label": "greedy"},
    "pred": {"color": "tab:red", "marker": "s", "label": "predictive"},
}


def _style(strategy):
    return _STRATEGY_STYLE.get(strategy, {"color": "k", "marker": "^", "label": strategy})


def _flow_points(ax, rows, x, y, offset, color):
    """Each flow's value as a small open marker beside the ensemble mean."""
    ax.plot(rows[x] * offset, rows[y], ls="none", marker=".", ms=3, color=color, alpha=0.5)


def figure_tint_selection(summary, rows, stem):
    """(a) <chi_z> against v_s with the paper's selection (dashed) and the selection over
    [T_int, T] (solid), mean over flows; (b) the paired difference (selection over
    [T_int, T] minus the paper's) against v_s: mean over flows +- SE of the ensemble mean
    (flow-to-flow SD / sqrt(n_flows)), each flow's value as a dot; (c) T_int (tau_eta)
    against v_s. ``summary``: :func:`turbnav.study.population_studies.pair_summary` by
    (v_s, strategy) with the extra column ``T_int_tau_eta``; ``rows``: its per-flow rows."""
    plt = mpl()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for s, g in summary.groupby("strategy"):
        g = g.sort_values("v_s")
        st = _style(s)
        off = 0.97 if s == "greedy" else 1.03
        kw = {"color": st["color"], "marker": st["marker"], "ms": 4, "lw": 1}
        axes[0].plot(g["v_s"], g["mean_ref"], ls="--", **kw, label=f"{st['label']}, [0, T]")
        axes[0].plot(g["v_s"], g["mean_alt"], ls="-", **kw, label=f"{st['label']}, [T_int, T]")
        axes[1].errorbar(
            g["v_s"] * off, g["diff"], yerr=g["se_flows"], capsize=2, label=st["label"], **kw
        )
        _flow_points(axes[1], rows[rows["strategy"] == s], "v_s", "diff", off, st["color"])
        axes[2].plot(g["v_s"], g["T_int_tau_eta"], **kw, label=st["label"])
    axes[1].axhline(0.0, color="0.5", ls=":", lw=1)
    for ax in axes:
        speed_axis(ax, summary["v_s"])
    axes[0].set_ylabel(r"guided $\langle\chi_z\rangle$ (mean over flows)")
    axes[1].set_ylabel(r"$\Delta\langle\chi_z\rangle$, [T_int, T] - [0, T] (paired)")
    axes[1].set_title("mean over flows $\\pm$ SE over flows; dots: each flow", fontsize=9)
    axes[2].set_ylabel(r"$T_{\rm int}$ ($\tau_\eta$), median time to first tracking")
    axes[0].legend(fontsize=7)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out


def figure_segments(summary, rows, stem):
    """Populations of trajectory segments of length T_seg, one column per speed: (top) the
    paired difference of guided <chi_z> to the whole-run population (T_seg = T) against
    T_seg (T_E): mean over flows +- SE over flows, dots each flow; (bottom) the fractions
    of swimmer time spent intercepting (solid) and tracking (dashed), mean over flows.
    ``summary``: :func:`turbnav.study.population_studies.pair_summary` by (v_s, strategy,
    n_segments) with the extra columns ``T_seg_T_E``, ``frac_intercept_alt`` and
    ``frac_track_alt``; ``rows``: its per-flow rows."""
    plt = mpl()
    speeds = sorted(set(summary["v_s"]))
    fig, axes = plt.subplots(2, len(speeds), figsize=(4 * len(speeds), 7), squeeze=False)
    for j, v_s in enumerate(speeds):
        top, bot = axes[0, j], axes[1, j]
        for s, g in summary[np.isclose(summary["v_s"], v_s)].groupby("strategy"):
            g = g.sort_values("T_seg_T_E")
            st = _style(s)
            kw = {"color": st["color"], "marker": st["marker"], "ms": 4, "lw": 1}
            top.errorbar(
                g["T_seg_T_E"], g["diff"], yerr=g["se_flows"], capsize=2, label=st["label"], **kw
            )
            r = rows[(rows["strategy"] == s) & np.isclose(rows["v_s"], v_s)]
            _flow_points(top, r, "T_seg_T_E", "diff", 1.0, st["color"])
            bot.plot(g["T_seg_T_E"], g["frac_intercept_alt"], ls="-", **kw, label=st["label"])
            bot.plot(g["T_seg_T_E"], g["frac_track_alt"], ls="--", **kw)
        top.axhline(0.0, color="0.5", ls=":", lw=1)
        top.set_title(f"$v_s$ = {v_s:g} $u_{{\\rm rms}}$", fontsize=10)
        # log axis with ticks at the segment lengths (mean over flows), labelled plainly
        lengths = np.round(summary["T_seg_T_E"].unique(), 2)
        for ax in (top, bot):
            speed_axis(ax, lengths)
            ax.set_xlabel(r"segment length $T_{\rm seg}$ ($T_E$, mean over flows)")
    axes[0, 0].set_ylabel(r"$\Delta\langle\chi_z\rangle$ vs $T_{\rm seg} = T$ (paired)")
    axes[1, 0].set_ylabel("fraction of time: intercepting (solid), tracking (dashed)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
