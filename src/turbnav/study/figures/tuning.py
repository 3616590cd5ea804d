"""The tuning study's figure: the best objective against trials, the parameters' importance,
and the tuned values against the paper's and the baseline on training and held-out flows."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import speed_label

_SET_STYLE = {
    "tuned": {"color": "tab:red", "marker": "o"},
    "paper": {"color": "tab:blue", "marker": "s"},
    "baseline": {"color": "0.4", "marker": "^"},
}


def figure_tuning(trials: dict, importance: dict, holdout: dict, stem):
    """Three panels, one colour per speed (dicts keyed by the config speed token):

    (a) each trial's objective (mean ``<chi_z>`` over the training flows, dots) and the best
    so far (line) against the trial number (:func:`turbnav.study.tuning.trials_table`);
    (b) the fANOVA importance of each tuned key (:func:`turbnav.study.tuning.importance_table`);
    Keys: speed tokens (``"2"``, ``"1ueta"``). (c) per speed, the replicate-mean ``<chi_z>`` on each flow of the tuned values, the
    paper's variant and the baseline (p_target 1), training flows left of the gap and held-out
    flows right of it (:func:`turbnav.study.tuning.evaluate_sets` rows); bars: SE over the
    replicates of that flow.
    """
    plt = mpl()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colors = dict(zip(trials, ("tab:blue", "navy", "tab:green", "k")))
    ax = axes[0]
    for s, t in trials.items():
        ax.plot(t["number"], t["value"], ".", color=colors[s], alpha=0.5)
        ax.step(t["number"], t["best_so_far"], where="post", color=colors[s], label=speed_label(s))
    ax.set_xlabel("trial")
    ax.set_ylabel(r"objective: $\langle\chi_z\rangle$ over training flows")
    ax.set_title("(a) best value against trials", fontsize=10)
    ax.legend(fontsize=8)
    ax = axes[1]
    keys = sorted({k for imp in importance.values() for k in imp["param"]})
    width = 0.8 / max(len(importance), 1)
    for j, (s, imp) in enumerate(importance.items()):
        d = dict(zip(imp["param"], imp["importance"]))
        ax.barh(
            np.arange(len(keys)) + j * width,
            [d.get(k, 0.0) for k in keys],
            height=width,
            color=colors[s],
            label=speed_label(s),
        )
    ax.set_yticks(np.arange(len(keys)) + width * (len(importance) - 1) / 2, keys, fontsize=8)
    ax.set_xlabel("fANOVA importance (share of the objective's variance)")
    ax.set_title("(b) parameter importance", fontsize=10)
    ax.legend(fontsize=8)
    ax = axes[2]
    x0 = 0
    ticks, labels = [], []
    for s, rows in holdout.items():
        flows = list(dict.fromkeys(rows.sort_values("split", ascending=False)["flow"]))
        for i, f in enumerate(flows):
            for k, (name, st) in enumerate(_SET_STYLE.items()):
                r = rows[(rows["flow"] == f) & (rows["set"] == name)]["chi_mean"]
                if not len(r):
                    continue
                se = r.std(ddof=1) / np.sqrt(len(r)) if len(r) > 1 else 0.0
                ax.errorbar(
                    x0 + i + 0.2 * (k - 1),
                    r.mean(),
                    yerr=se,
                    ls="none",
                    capsize=2,
                    label=name if (s == next(iter(holdout)) and i == 0) else None,
                    **st,
                )
            ticks.append(x0 + i)
            split = rows[rows["flow"] == f]["split"].iloc[0]
            labels.append(f"{f}\n({split})")
        ax.axvline(x0 + len(flows) - 0.5, color="0.8", lw=0.8)
        ax.text(x0, ax.get_ylim()[1], speed_label(s), fontsize=8, va="top")
        x0 += len(flows) + 1
    ax.set_xticks(ticks, labels, rotation=90, fontsize=6)
    ax.set_ylabel(r"$\langle\chi_z\rangle$ (mean over replicates $\pm$ SE)")
    ax.set_title("(c) tuned, paper and baseline per flow", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
