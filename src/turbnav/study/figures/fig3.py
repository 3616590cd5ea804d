"""Fig. 3 of the paper: the guided strategies (<chi_z> against speed, distributions,
mean vertical velocity in time)."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import STYLE, hist, speed_axis


def figure3(guided, optimum, distributions, vz_series, stem, card=None, missing=(), variant=""):
    """Fig. 3: guided strategies.

    guided: DataFrame of :func:`turbnav.study.summaries.guided_summary` for one variant;
    optimum: :func:`turbnav.study.stats.optimum_table` (baseline rows drawn for reference);
    distributions: ``{v_s: {"greedy": chi, "pred": chi, "baseline": chi}}`` (panel b);
    vz_series: ``{v_s: {"greedy": (t, vz), "pred": ..., "baseline": ..., "targets": ...}}``
    with t in tau_eta and v_z in u_rms (panels c, d): the interval mean over each control
    interval (:func:`turbnav.study.guided_series.mean_vz_series`), as the axis says; missing: speeds asked for in the
    config but not simulated (named in the panels instead of a silent substitute).
    """
    plt = mpl()
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    ax = axes[0, 0]
    base = optimum[optimum.baseline].sort_values("v_s")
    ax.errorbar(
        base.v_s,
        base["mean"],
        yerr=base["std"],
        color="tab:red",
        marker="o",
        mfc="none",
        capsize=2,
        lw=1,
        ms=5,
        label="baseline (Fig. 1)",
    )
    offsets = {"greedy": 0.97, "pred": 1.03}
    for s in ("greedy", "pred"):
        g = guided[guided.strategy == s].sort_values("v_s")
        if g.empty:
            continue
        st = STYLE[s]
        ax.errorbar(
            g.v_s * offsets[s],
            g["mean"],
            yerr=g["std"],
            color=st["color"],
            marker=st["marker"],
            label=st["label"],
            capsize=2,
            lw=1,
            ms=5,
        )
    ax.axhline(0, ls="--", color="k", lw=0.8)
    speed_axis(ax, base.v_s)
    ax.set_ylabel(r"$\langle\chi_z\rangle$ (units of $u_{\rm rms}$)")
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("(a)", loc="left")

    ax = axes[0, 1]
    colors = {"greedy": "magenta", "pred": "tab:blue", "baseline": "tab:red"}
    for v_s, dist in sorted(distributions.items())[:1]:
        allchi = np.concatenate([np.asarray(c) for c in dist.values()])
        bins = np.linspace(allchi.min(), allchi.max(), 41)
        for s, chi in dist.items():
            hist(
                ax,
                chi,
                bins,
                color=colors[s],
                lw=1.2,
                label=STYLE[s]["label"] if s in STYLE else "baseline",
            )
        ax.set_title(f"(b) $v_{{\\rm s}}/u_{{\\rm rms}}={v_s:g}$", loc="left")
    ax.set_xlabel(r"$\chi_z$ (units of $u_{\rm rms}$)")
    ax.set_ylabel(r"$P(\chi_z)$")
    ax.legend(frameon=False, fontsize=8)

    speeds = sorted(vz_series)
    for ax, tag, v_s in zip(axes[1], ("(c)", "(d)"), speeds + [None] * 2):
        if v_s is None:
            ax.text(
                0.5,
                0.5,
                "speed not simulated: "
                + ", ".join(m if isinstance(m, str) else f"{m:g}" for m in missing),
                ha="center",
                va="center",
                transform=ax.transAxes,
                fontsize=9,
            )
            ax.set_title(tag, loc="left")
            continue
        for s, (t, vz) in vz_series[v_s].items():
            if s == "targets":
                ax.plot(t, vz, color="k", lw=1.2, label="targets")
            else:
                ax.plot(
                    t,
                    vz,
                    color=colors[s],
                    lw=1.0,
                    label=STYLE[s]["label"] if s in STYLE else "baseline",
                )
        ax.axhline(v_s, ls="--", color="k", lw=0.8, label=r"$v_{\rm s}$")
        ax.set_xlabel(r"$t/\tau_\eta$")
        ax.set_ylabel(
            r"interval-mean $\langle v_z\rangle/u_{\rm rms}$ ($\Delta z/\Delta t_{\rm ctrl}$)"
        )
        ax.set_title(f"{tag} $v_{{\\rm s}}/u_{{\\rm rms}}={v_s:g}$", loc="left")
        ax.legend(frameon=False, fontsize=7, ncol=2)
    title = "Guided strategies" + (f" (variant {variant})" if variant else "")
    if card:
        from turbnav.flows.card_notes import override_note

        title += (
            f"; flow: $Re_\\lambda={card['Re_lambda']:.0f}$, "
            f"$L_{{\\rm box}}={card['L_box_over_eta']:.0f}\\eta$"
        ) + override_note(card)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    paths = save_figure(fig, stem)
    plt.close(fig)
    return paths
