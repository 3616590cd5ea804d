"""The learning study's figure (issue 26): learned policies against their baseline per speed
on held-out flows, the paired differences per flow, and the learning curves."""

from __future__ import annotations

import numpy as np

from turbnav.study.figures.output import mpl, save_figure
from turbnav.study.figures.style import speed_label

_POLICY_STYLE = {
    "learned": {"color": "tab:red", "marker": "o", "label": "learned"},
    "baseline": {
        "color": "0.35",
        "marker": "s",
        "label": "baseline (local: best of surf, CGA; switching: pred)",
    },
}
_SPLIT_STYLE = {"test": {"marker": "o", "fill": True}, "train": {"marker": "^", "fill": False}}


def figure_learning(flows, table, curves: dict, stem):
    """Three panels.

    (a) held-out ``<chi_z>`` per speed: learned and baseline, each flow a small dot, the
    mean over held-out flows a large marker with the flow-to-flow SD as bar;
    (b) the paired difference learned - baseline per flow (bars: within-flow SE over the
    same swimmers), held-out flows filled circles, training flows open triangles; the
    held-out mean with its flow-to-flow SD;
    (c) learning curves on the training flows: per generation the distribution mean
    (centre) and the generation's best and mean candidate, each minus the starting policy
    (the baseline) on the same swimmers; band: the centre's paired SE.

    ``flows``, ``table``: :func:`turbnav.study.learning.summary_table`'s input and output
    (columns ``policy``, ``speed``, ``split`` ...); ``curves``: ``(policy, speed) -> curve``
    (:data:`turbnav.rl.train.CURVE_COLUMNS`).
    """
    plt = mpl()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    keys = list(dict.fromkeys(zip(flows["policy"], flows["speed"])))
    multi = len({p for p, _ in keys}) > 1

    def label(key, sep=" "):
        p, s = key
        return f"{p}{sep}{speed_label(s)}" if multi else speed_label(s)

    x = np.arange(len(keys))
    ax = axes[0]
    for j, (name, st) in enumerate(_POLICY_STYLE.items()):
        off = (j - 0.5) * 0.22
        for i, key in enumerate(keys):
            f = flows[(flows["policy"] == key[0]) & (flows["speed"] == key[1])]
            f = f[f["split"] == "test"]
            v = f[f"{name}_mean"].to_numpy(dtype=float)
            if v.size == 0:
                continue
            ax.plot(np.full(v.size, i + off), v, ".", color=st["color"], alpha=0.6)
            sd = v.std(ddof=1) if v.size > 1 else 0.0
            ax.errorbar(
                i + off,
                v.mean(),
                yerr=sd,
                fmt=st["marker"],
                color=st["color"],
                capsize=3,
                label=st["label"] if i == 0 else None,
            )
    ax.set_xticks(x, [label(k, "\n") for k in keys])
    ax.set_ylabel(r"held-out $\langle\chi_z\rangle$")
    ax.set_title("(a) held-out flows: mean, flow-to-flow SD", fontsize=10)
    ax.legend(fontsize=8)

    ax = axes[1]
    ax.axhline(0.0, color="0.6", lw=0.8)
    for i, key in enumerate(keys):
        f = flows[(flows["policy"] == key[0]) & (flows["speed"] == key[1])]
        for split, st in _SPLIT_STYLE.items():
            g = f[f["split"] == split]
            off = np.linspace(-0.15, 0.15, max(len(g), 1)) + (0.05 if split == "train" else -0.05)
            ax.errorbar(
                i + off[: len(g)],
                g["diff"],
                yerr=g["se_paired"],
                fmt=st["marker"],
                ms=4,
                color="tab:red" if split == "test" else "tab:blue",
                mfc=None if st["fill"] else "none",
                capsize=2,
                lw=0.8,
                label=f"{split} flows (within-flow SE)" if i == 0 else None,
            )
        t = table[(table["policy"] == key[0]) & (table["speed"] == key[1])]
        t = t[t["split"] == "test"]
        if len(t):
            sd = float(t["diff_sd_flows"].iloc[0])
            ax.errorbar(
                i + 0.3,
                t["diff_mean"].iloc[0],
                yerr=0.0 if not np.isfinite(sd) else sd,
                fmt="D",
                color="k",
                capsize=3,
                label="held-out mean (flow-to-flow SD)" if i == 0 else None,
            )
    ax.set_xticks(x, [label(k, "\n") for k in keys])
    ax.set_ylabel(r"$\langle\chi_z\rangle_{\rm learned} - \langle\chi_z\rangle_{\rm baseline}$")
    ax.set_title("(b) paired difference, same swimmers", fontsize=10)
    ax.legend(fontsize=8)

    ax = axes[2]
    ax.axhline(0.0, color="0.6", lw=0.8)
    colors = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "k", "tab:brown")
    span = []
    for (key, c), col in zip(curves.items(), colors):
        g = c["generation"].to_numpy()
        d = c["centre_minus_reference"].to_numpy(dtype=float)
        se = c["se_paired"].to_numpy(dtype=float)
        ax.plot(g, d, "-", color=col, label=f"{label(key)}: centre")
        ax.fill_between(g, d - se, d + se, color=col, alpha=0.2, lw=0)
        ax.plot(g, c["best"] - c["reference"], ":", color=col, lw=0.9)
        ax.plot(g, c["pop_mean"] - c["reference"], "--", color=col, lw=0.7)
        span += [np.nanmin(d - se), np.nanmax(d + se), np.nanmax(c["best"] - c["reference"])]
    if span:  # the centre and the best in view; a poor mean candidate may leave it
        lo, hi = min(span), max(span)
        pad = 0.15 * (hi - lo) + 1e-3
        ax.set_ylim(lo - 2 * pad, hi + pad)
    ax.set_xlabel("generation")
    ax.set_ylabel(r"$\Delta\langle\chi_z\rangle$ to the start, training flows")
    ax.set_title("(c) learning curves (dotted: best, dashed: mean candidate)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = save_figure(fig, stem)
    plt.close(fig)
    return out
