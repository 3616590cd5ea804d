"""Paper figures: one function per figure, each writing PDF and PNG.

Colours and markers follow the paper's captions (up: green squares, CGA: teal stars,
surf: red circles, greedy: magenta triangles, predictive: blue diamonds).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

STYLE = {
    "up": dict(color="tab:green", marker="s", label=r"$\mathbf{n}^{\rm up}$"),
    "cga": dict(color="teal", marker="*", label=r"$\mathbf{n}^{\rm CGA}$"),
    "surf": dict(color="tab:red", marker="o", label=r"$\mathbf{n}^{\rm surf}$"),
    "greedy": dict(color="magenta", marker="^", label=r"$\mathbf{n}^{\rm greedy}$"),
    "pred": dict(color="tab:blue", marker="D", label=r"$\mathbf{n}^{\rm pred}$"),
}


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, stem) -> list[str]:
    """Save ``fig`` as ``stem.pdf`` and ``stem.png`` (written atomically); returns the paths."""
    import os

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("pdf", "png"):
        final = stem.with_suffix(f".{ext}")
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        fig.savefig(tmp, format=ext, dpi=200, bbox_inches="tight")
        os.replace(tmp, final)
        out.append(str(final))
    return out


def _speed_axis(ax, speeds):
    """Log v_s axis with ticks at the simulated speeds, labelled plainly."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(sorted(set(float(v) for v in speeds))))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel(r"$v_{\rm s}/u_{\rm rms}$")


def _hist(ax, chi, bins, **kw):
    dens, edges = np.histogram(chi, bins=bins, density=True)
    centers = 0.5 * (edges[1:] + edges[:-1])
    ax.plot(centers, dens, **kw)


def figure1(summary, optimum, distributions, thresholds, stem, card=None):
    """Fig. 1: local strategies.

    summary: DataFrame from :func:`turbnav.analysis.summarize_runs`; optimum: from
    :func:`turbnav.analysis.optimum_table`; distributions: ``{v_s: {"up": chi, "cga": chi,
    "surf": chi}}`` at the optimal parameters (two speeds, panels c and d); thresholds:
    ``{v_s: chi threshold of the target population}``.
    (a) <chi_z> +- std vs v_s; (b) optimal theta_c and tau_surf vs v_s; (c, d) P(chi_z).
    """
    plt = _mpl()
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    ax = axes[0, 0]
    up = summary[summary.strategy == "up"].sort_values("v_s")
    curves = {"up": (up.v_s.to_numpy(), up["mean"].to_numpy(), up["std"].to_numpy())}
    for s in ("cga", "surf"):
        o = optimum[optimum.strategy == s].sort_values("v_s")
        curves[s] = (o.v_s.to_numpy(), o["mean"].to_numpy(), o["std"].to_numpy())
    offsets = {"up": 0.97, "cga": 1.0, "surf": 1.03}  # multiplicative: v_s axis is log
    for s, (v, m, sd) in curves.items():
        st = STYLE[s]
        ax.errorbar(v * offsets[s], m, yerr=sd, color=st["color"], marker=st["marker"],
                    label=st["label"], capsize=2, lw=1, ms=5)
    ax.axhline(0, ls="--", color="k", lw=0.8)
    _speed_axis(ax, summary.v_s)
    ax.set_ylabel(r"$\langle\chi_z\rangle$ (units of $u_{\rm rms}$)")
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("(a)", loc="left")

    ax = axes[0, 1]
    # bars: the range of parameters within 2 standard errors of the best mean
    o = optimum[optimum.strategy == "cga"].sort_values("v_s")
    ax.errorbar(o.v_s * 0.985, o.param_opt, yerr=[o.param_opt - o.param_lo, o.param_hi - o.param_opt],
                color=STYLE["cga"]["color"], marker="*", ms=8, capsize=2, label=r"$\theta_{\rm c}$ (CGA)")
    _speed_axis(ax, summary.v_s)
    ax.set_ylabel(r"optimal $\theta_{\rm c}$ (degrees)", color=STYLE["cga"]["color"])
    ax2 = ax.twinx()
    o = optimum[optimum.strategy == "surf"].sort_values("v_s")
    ax2.errorbar(o.v_s * 1.015, o.param_opt, yerr=[o.param_opt - o.param_lo, o.param_hi - o.param_opt],
                 color=STYLE["surf"]["color"], marker="o", capsize=2, label=r"$\tau^{\rm surf}$")
    ax2.set_ylabel(r"optimal $\tau^{\rm surf}$ ($\tau_\eta$)", color=STYLE["surf"]["color"])
    ax.set_title("(b)", loc="left")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, frameon=False, fontsize=8)

    for ax, (v_s, dist), tag in zip(axes[1], sorted(distributions.items()), ("(c)", "(d)")):
        allchi = np.concatenate([np.asarray(c) for c in dist.values()])
        bins = np.linspace(allchi.min(), allchi.max(), 41)
        for s, chi in dist.items():
            st = STYLE[s]
            _hist(ax, chi, bins, color=st["color"], label=st["label"], lw=1.2)
        if v_s in thresholds:
            ax.axvline(thresholds[v_s], ls=":", color="k", lw=1, label="target threshold")
        ax.set_xlabel(r"$\chi_z$ (units of $u_{\rm rms}$)")
        ax.set_ylabel(r"$P(\chi_z)$")
        ax.set_title(f"{tag} $v_{{\\rm s}}/u_{{\\rm rms}}={v_s:g}$", loc="left")
        ax.legend(frameon=False, fontsize=8)
    if card:
        from .flowcard import override_note

        fig.suptitle(f"Local strategies; flow: $Re_\\lambda={card['Re_lambda']:.0f}$, "
                     f"$L_{{\\rm box}}={card['L_box_over_eta']:.0f}\\eta$, "
                     f"$T={card['duration_tau_eta']:.0f}\\tau_\\eta$" + override_note(card),
                     fontsize=10)
    fig.tight_layout()
    paths = save_figure(fig, stem)
    plt.close(fig)
    return paths
