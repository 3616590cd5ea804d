"""Figure of the random-pool study: how random-direction runs in the pool change the target
population and the guided gain (tables of :mod:`turbnav.study.random_pool`)."""

from __future__ import annotations

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import GUIDED_STYLE, LOCAL_MARKS

__all__ = ["figure_random_pool"]

_POP_STYLE = {"paper": dict(ls="-", marker="o"), "random": dict(ls="--", marker="s", mfc="none")}
_RANDOM_COLOR = "tab:orange"


def _over_flows(df, value):
    """Per speed: the mean over flows and the flow-to-flow SD (ddof 1) of ``value``."""
    g = df.groupby("v_s")[value]
    return g.mean().index.to_numpy(), g.mean().to_numpy(), g.std(ddof=1).to_numpy()


def _paired(populations, value):
    """Per flow and speed: ``value`` of the random pool minus that of the paper's pool."""
    p = populations.pivot_table(index=["flow", "v_s"], columns="population", values=value)
    return (p["random"] - p["paper"]).rename("d").reset_index()


def figure_random_pool(populations, guided, stem):
    """Six panels against v_s, the mean over flows with the flow-to-flow SD as error bars
    and one dot per flow: (a) the share of random-direction targets; (b) the share of each
    built-in source strategy, the paper's pool solid, the pool with random-direction runs
    dashed; the paired change (pool with random runs - paper's pool, per flow) of (c) the
    selection threshold chi_z, (d) the mean pairwise separation of the targets (eta), (e)
    the mean pairwise correlation of their v_z(t); (f) the paired guided gain (random pool
    - paper pool, same initial positions) per guided strategy, error bars the flow-to-flow
    SD (thick) and the mean within-flow SE (thin, capped). ``populations``, ``guided``: the
    per-flow tables of :func:`turbnav.study.random_pool.population_row` and
    :func:`turbnav.study.random_pool.guided_rows`."""
    plt = mpl()
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    ax = axes.ravel()
    rand = populations[populations["population"] == "random"]
    _dots_and_mean(ax[0], rand, "share_random_dir", _RANDOM_COLOR)
    ax[0].set_ylabel("share of random-direction targets")
    for pop, st in _POP_STYLE.items():
        p = populations[populations["population"] == pop]
        for name, marks in LOCAL_MARKS.items():
            v, m, sd = _over_flows(p, f"share_{name}")
            ax[1].errorbar(
                v,
                m,
                yerr=sd,
                color=marks["color"],
                capsize=2,
                lw=1,
                ms=4,
                **st,
                label=f"{name}, {pop} pool",
            )
    ax[1].set_ylabel("share of the targets")
    ax[1].legend(fontsize=6, ncol=2)
    for k, col, label in (
        (2, "threshold_chi_z", r"threshold $\chi_z$"),
        (3, "sep_eta", r"mean pairwise separation ($\eta$)"),
        (4, "corr_vz", r"mean pairwise correlation of $v_z(t)$"),
    ):
        _dots_and_mean(ax[k], _paired(populations, col), "d", "k")
        ax[k].axhline(0.0, color="0.5", ls=":", lw=1)
        ax[k].set_ylabel(f"change of the {label}\n(random pool - paper pool)")
    for strategy, g in guided.groupby("strategy", sort=False):
        st = GUIDED_STYLE.get(strategy, {"color": "0.3", "marker": "o", "label": strategy})
        v, m, sd = _over_flows(g, "diff")
        se = g.groupby("v_s")["se_within"].mean().to_numpy()
        ax[5].errorbar(
            v,
            m,
            yerr=sd,
            color=st["color"],
            marker=st["marker"],
            lw=2,
            capsize=0,
            ms=4,
            label=f"{st['label']} (bars: flow SD; capped: within-flow SE)",
        )
        ax[5].errorbar(v, m, yerr=se, color=st["color"], lw=0, elinewidth=0.8, capsize=4)
    ax[5].axhline(0.0, color="0.5", ls=":", lw=1)
    ax[5].set_ylabel(r"guided $\langle\chi_z\rangle$: random pool - paper pool")
    ax[5].legend(fontsize=7)
    speeds = sorted(set(populations["v_s"]))
    for a, letter in zip(ax, "abcdef"):
        a.set_xscale("log")
        a.set_xticks(speeds, [f"{v:g}" for v in speeds])
        a.minorticks_off()
        a.set_xlabel(r"$v_s$ ($u_{\rm rms}$)")
        a.set_title(f"({letter})", loc="left", fontsize=10)
    n_flows = populations["flow"].nunique()
    fig.suptitle(
        f"Random-direction runs in the target pool ({n_flows} flows; mean over flows, "
        "error bars the flow-to-flow SD, dots single flows)",
        fontsize=10,
    )
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out


def _dots_and_mean(a, df, value, color):
    for _, g in df.groupby("flow"):
        a.plot(g["v_s"], g[value], ".", color=color, alpha=0.4, ms=4)
    v, m, sd = _over_flows(df, value)
    a.errorbar(v, m, yerr=sd, color=color, marker="s", capsize=3, lw=1, ms=4)
