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


def figure_random_pool(populations, guided, stem):
    """Six panels against v_s, means over flows with the flow-to-flow SD as error bars,
    the paper's pool solid, the pool with random-direction runs dashed: (a) the share of
    random-direction targets (one dot per flow); (b) the share of each built-in source
    strategy; (c) the selection threshold chi_z; (d) the mean pairwise separation of the
    targets (L); (e) the mean pairwise correlation of their v_z(t); (f) the paired guided
    gain (random - paper) per guided strategy, error bars the flow-to-flow SD (thick) and
    the mean within-flow SE (thin caps). ``populations``, ``guided``: the per-flow tables of
    :func:`turbnav.study.random_pool.population_row` and
    :func:`turbnav.study.random_pool.guided_rows`."""
    plt = mpl()
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    ax = axes.ravel()
    rand = populations[populations["population"] == "random"]
    for _, g in rand.groupby("flow"):
        ax[0].plot(g["v_s"], g["share_random_dir"], ".", color=_RANDOM_COLOR, alpha=0.5, ms=4)
    v, m, sd = _over_flows(rand, "share_random_dir")
    ax[0].errorbar(v, m, yerr=sd, color=_RANDOM_COLOR, marker="s", capsize=3, lw=1)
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
        for k, col in ((2, "threshold_chi_z"), (3, "sep_L"), (4, "corr_vz")):
            v, m, sd = _over_flows(p, col)
            ax[k].errorbar(
                v, m, yerr=sd, color="k", capsize=2, lw=1, ms=4, **st, label=f"{pop} pool"
            )
    ax[1].set_ylabel("share of the targets")
    ax[1].legend(fontsize=6, ncol=2)
    ax[2].set_ylabel(r"threshold $\chi_z$ of the selection")
    ax[3].set_ylabel(r"mean pairwise separation of the targets ($L$)")
    ax[4].set_ylabel(r"mean pairwise correlation of $v_z(t)$")
    ax[2].legend(fontsize=7)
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
            label=f"{st['label']} (bars: flow SD)",
        )
        ax[5].errorbar(v, m, yerr=se, color=st["color"], lw=0, elinewidth=0.8, capsize=4)
    ax[5].axhline(0.0, color="0.5", ls=":", lw=1)
    ax[5].set_ylabel(r"guided $\langle\chi_z\rangle$: random pool - paper pool")
    ax[5].legend(fontsize=7)
    for a, letter in zip(ax, "abcdef"):
        a.set_xscale("log")
        a.set_xlabel(r"$v_s$ ($u_{\rm rms}$)")
        a.set_title(f"({letter})", loc="left", fontsize=10)
    n_flows = populations["flow"].nunique()
    fig.suptitle(
        f"Random-direction runs in the target pool ({n_flows} flows; mean over flows, "
        "error bars the flow-to-flow SD)",
        fontsize=10,
    )
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
