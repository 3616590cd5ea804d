"""Fig. 5 of the paper: swarm navigation."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure


def figure5(swarm, optimum, guided, roles, split, stem, fig5b_label="", variant=""):
    """Fig. 5: swarm navigation.

    swarm: :func:`turbnav.study.summaries.swarm_summary` rows of one variant and J_stay reading;
    optimum: for the baseline references; guided: the guided summary of the same variant
    (precalculated-guidance references: the better of greedy and predictive per speed);
    roles: :func:`turbnav.study.swarm_series.role_vz_series` of the Fig. 5b swarm (or None); split:
    :func:`turbnav.study.swarm_series.baseline_split_series` of the baseline at that speed (or None).
    (a) <chi_z> (mean over replicates) vs p_target per v_s and T_p, with two bars where the
    table has replicates (``se_replicates`` finite): the SE over replicates (with caps) and
    the within-run SE over swimmers (``se_within_run``, thick, no caps); with one replicate
    the within-run SE (``se``) only; the title says which. (b) the interval-mean
    <v_z(t)> (displacement over each control interval, attributed to the role at its start)
    of targets and pursuers against the baseline's instantaneous top and bottom halves.
    """
    plt = mpl()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ax = axes[0]
    speeds = sorted(set(swarm["v_s"]))
    cmap = {v: c for v, c in zip(speeds, ("lightskyblue", "tab:blue", "navy", "k"))}
    markers = {1.0: ("o", "s"), 0.5: ("v", "v")}
    for v_s in speeds:
        c = cmap[v_s]
        for tp, g in swarm[swarm.v_s == v_s].groupby("T_p_T_E"):
            g = g.sort_values("p_target")
            mk = markers.get(tp, ("x", "x"))[0 if v_s < 3 else 1]
            rep = _has_replicates(g)
            if rep:  # the within-run SE beside the replicate SE: thick bars without caps
                ax.errorbar(
                    g.p_target,
                    g["mean"],
                    yerr=g["se_within_run"],
                    color=c,
                    ls="none",
                    elinewidth=3,
                    alpha=0.45,
                    capsize=0,
                )
            ax.errorbar(
                g.p_target,
                g["mean"],
                yerr=g["se_replicates"] if rep else g["se"],
                color=c,
                marker=mk,
                capsize=2,
                lw=1,
                ls="-" if tp == 1.0 else "--",
                mfc="none" if tp != 1.0 else c,
                label=f"$v_{{\\rm s}}={v_s:g}$, $T_{{\\rm p}}={tp:g}T_{{\\rm E}}$",
            )
        b = optimum[(optimum.baseline) & np.isclose(optimum.v_s, v_s)]
        if len(b):
            ax.axhline(float(b["mean"].iloc[0]), color=c, ls=":", lw=1)
        gv = guided[np.isclose(guided.v_s, v_s)] if guided is not None and len(guided) else None
        if gv is not None and len(gv):
            ax.axhline(float(gv["mean"].max()), color=c, ls="-.", lw=1)
    ax.plot([], [], color="gray", ls=":", label="baseline")
    ax.plot([], [], color="gray", ls="-.", label="precalculated guidance")
    ax.set_xlabel(r"$p_{\rm target}$")
    ax.set_ylabel(r"$\langle\chi_z\rangle$ (units of $u_{\rm rms}$)")
    ax.set_title("(a)", loc="left")
    ax.legend(frameon=False, fontsize=7)
    ax = axes[1]
    if roles is not None:
        ax.plot(roles["t_tau_eta"], roles["targets"], color="tab:blue", ls="--", label="targets")
        ax.plot(roles["t_tau_eta"], roles["pursuers"], color="tab:blue", label="pursuers")
    if split is not None:
        ax.plot(
            split["t_tau_eta"],
            split["top"],
            color="tab:red",
            ls="--",
            label="baseline, top 50 % by $u_z$",
        )
        ax.plot(
            split["t_tau_eta"],
            split["bottom"],
            color="tab:red",
            label="baseline, bottom 50 % by $u_z$",
        )
    ax.set_xlabel(r"$t/\tau_\eta$")
    ax.set_ylabel(
        r"interval-mean $\langle v_z\rangle/u_{\rm rms}$ ($\Delta z/\Delta t_{\rm ctrl}$)"
    )
    ax.set_title(f"(b) {fig5b_label}", loc="left", fontsize=9)
    ax.legend(frameon=False, fontsize=7)
    fig.suptitle(
        "Swarm navigation"
        + (f" (variant {variant})" if variant else "")
        + "; "
        + _bars_text(swarm),
        fontsize=9,
    )
    fig.tight_layout()
    paths = save_figure(fig, stem)
    plt.close(fig)
    return paths


def _has_replicates(g) -> bool:
    return "se_replicates" in g and bool(np.isfinite(g["se_replicates"]).any())


def _bars_text(swarm) -> str:
    """What the bars of panel (a) are, for the title."""
    if _has_replicates(swarm):
        r = sorted({int(v) for v in swarm["n_replicates"]})
        rs = "/".join(str(v) for v in r)
        return (
            f"bars: SE over {rs} replicates (caps), within-run SE over swimmers "
            "(thick, mean over replicates)"
        )
    return "bars: SE over the swimmers of one run (one replicate; coupled swimmers: understated)"
