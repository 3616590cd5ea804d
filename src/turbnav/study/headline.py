"""The paper's headline numbers beside this run's."""

from __future__ import annotations

import numpy as np
import pandas as pd


#: the paper's headline numbers (Qiu & Gustavsson): what each row of the headline table
#: compares, and the paper's value
PAPER_HEADLINES = [
    ("best local <chi_z> (baseline, max over v_s)", "~0.1"),
    ("best guided <chi_z> (max over v_s and strategy)", "~0.4"),
    ("predictive / best baseline (max over v_s)", "up to ~5"),
    ("greedy break-even speed v_s/u_rms (greedy >= baseline above it)", "~0.3"),
    ("swarm at v_s = 4 (T_p = T_E): best over p_target < 1 / precalculated guidance", "~75 %"),
    ("swarm at v_s = 2 (T_p = T_E): best over p_target < 1 minus baseline", "slightly below 0"),
]


def _ses(row) -> tuple[float, float, int]:
    """``(SE over replicates, within-run SE, replicates)`` of a summary row; a table without
    replicate columns (a local optimum row, an old summary): its ``se`` is within-run."""
    if "se_within_run" in row:
        return float(row["se_replicates"]), float(row["se_within_run"]), int(row["n_replicates"])
    return float("nan"), float(row["se"]), 1


def _rel(value, terms) -> float:
    """SE of a product or quotient ``value`` from ``(mean, SE)`` of its factors."""
    return abs(value) * float(np.hypot.reduce([se / m for m, se in terms]))


def _best(rep: float, within: float) -> float:
    """The SE over replicates where there is one, else the within-run SE."""
    return rep if np.isfinite(rep) else within


def headline_table(
    optimum: pd.DataFrame,
    guided: pd.DataFrame,
    swarm: pd.DataFrame,
    card: dict,
    variant: str,
    swarm_label: str | None = None,
    swarm_n_swimmers: int | None = None,
) -> pd.DataFrame:
    """The paper's headline numbers beside this run's, with standard errors of this one
    flow (not the flow-to-flow scatter; see docs/results.md). ``guided``: the guided
    summary; ``swarm``: the swarm summary (T_p = T_E rows of ``swarm_label`` =
    "variant-j_stay", and of swarm size ``swarm_n_swimmers`` where given, are used);
    ``variant``: the guided variant the figures show.

    Uncertainty columns: ``se_replicates``, the SE from the spread over replicates of each
    guided or swarm number that has two replicates or more (the baseline, a local run of
    independent swimmers, enters with its per-swimmer SE), NaN where none has; ``se_within_run``,
    every term from the per-swimmer SE of one run (averaged over replicates);
    ``se`` = ``se_replicates`` where finite, else ``se_within_run``; ``n_replicates``, the
    replicates of the guided or swarm numbers of the row (1 for local rows)."""
    rows = []

    def add(i, value, se, note="", se_within=None, n_rep=1):
        """``se``: the SE over replicates (NaN: none); ``se_within``: the within-run SE."""
        q, paper = PAPER_HEADLINES[i]
        se_within = se if se_within is None else se_within
        rows.append(
            {
                "quantity": q,
                "paper": paper,
                "this_run": value,
                "se": se if np.isfinite(se) else se_within,
                "se_replicates": se if n_rep > 1 else float("nan"),
                "se_within_run": se_within,
                "n_replicates": int(n_rep),
                "note": note,
            }
        )

    base = optimum[optimum["baseline"]].sort_values("v_s")
    b = base.loc[base["mean"].idxmax()]
    add(
        0,
        float(b["mean"]),
        float("nan"),
        se_within=float(b["se"]),
        note=f"at v_s = {b.v_s:g} ({b.strategy}); range over v_s {base['mean'].min():.3f}-"
        f"{base['mean'].max():.3f}",
    )
    g = guided[guided["variant"] == variant]
    if len(g):
        gb = g.loc[g["mean"].idxmax()]
        rep, within, r = _ses(gb)
        add(1, float(gb["mean"]), rep, f"{gb.strategy} at v_s = {gb.v_s:g}", within, r)
        p = g[g.strategy == "pred"]
        if len(p):
            pb = p.loc[p["ratio"].idxmax()]
            rep, within, r = _ses(pb)
            bl = (pb["baseline_mean"], pb["baseline_se"])
            ratio = float(pb["ratio"])
            add(
                2,
                ratio,
                _rel(ratio, [(pb["mean"], rep), bl]),
                f"at v_s = {pb.v_s:g}",
                _rel(ratio, [(pb["mean"], within), bl]),
                r,
            )
        gr = g[g.strategy == "greedy"].sort_values("v_s")
        if len(gr):
            wins = (gr["mean"] >= gr["baseline_mean"]).to_numpy()
            v = gr["v_s"].to_numpy()
            if wins.all():
                add(
                    3,
                    float(v[0]),
                    float("nan"),
                    f"greedy beats the baseline at every speed (break-even below v_s = {v[0]:g})",
                )
            elif not wins[-1]:
                add(
                    3,
                    float("nan"),
                    float("nan"),
                    "greedy is below the baseline at the largest speed",
                )
            else:
                j = len(wins) - 1
                while j > 0 and wins[j - 1]:
                    j -= 1
                d = (gr["mean"] - gr["baseline_mean"]).to_numpy()
                # crossing of the difference between the last losing and the first winning
                # speed, linear in log v_s
                x0, x1 = np.log(v[j - 1]), np.log(v[j])
                xc = x0 + (x1 - x0) * (-d[j - 1]) / (d[j] - d[j - 1])
                add(
                    3,
                    float(np.exp(xc)),
                    float("nan"),
                    f"interpolated between v_s = {v[j - 1]:g} and {v[j]:g}",
                )
    if swarm is not None and len(swarm):
        s = (
            swarm
            if swarm_label is None
            else swarm[(swarm["variant"] + "-" + swarm["j_stay"]) == swarm_label]
        )
        # T_p = T_E, and p_target < 1 (p_target = 1 is the baseline by construction)
        if swarm_n_swimmers is not None and "n_swimmers" in s:
            s = s[s["n_swimmers"] == int(swarm_n_swimmers)]
        s = s[np.isclose(s["T_p_T_E"], 1.0) & (s["p_target"] < 1.0)]
        for i, v_s in ((4, 4.0), (5, 2.0)):
            sv = s[np.isclose(s["v_s"], v_s)]
            if not len(sv):
                continue
            sb = sv.loc[sv["mean"].idxmax()]
            s_rep, s_within, s_r = _ses(sb)
            if i == 4:
                gv = g[np.isclose(g["v_s"], v_s)] if len(g) else g
                if len(gv):
                    gm = gv.loc[gv["mean"].idxmax()]
                    g_rep, g_within, g_r = _ses(gm)
                    frac = float(sb["mean"] / gm["mean"])
                    rep = (
                        _rel(
                            frac,
                            [
                                (sb["mean"], _best(s_rep, s_within)),
                                (gm["mean"], _best(g_rep, g_within)),
                            ],
                        )
                        if max(s_r, g_r) > 1
                        else float("nan")
                    )
                    add(
                        4,
                        frac,
                        rep,
                        f"swarm {sb['mean']:.3f} at p_target = {sb.p_target:g} vs "
                        f"{gm.strategy} {gm['mean']:.3f}",
                        _rel(frac, [(sb["mean"], s_within), (gm["mean"], g_within)]),
                        max(s_r, g_r),
                    )
                    # the same as a share of the guided gain over the baseline: in a flow
                    # whose baseline is already close to guidance the ratio above says little
                    bm = float(sb["baseline_mean"])
                    share = (float(sb["mean"]) - bm) / (float(gm["mean"]) - bm)
                    rows.append(
                        {
                            "quantity": "swarm at v_s = 4: (swarm - baseline) / (guided - baseline)",
                            "paper": "~0.67 (from the text: 0.75 x 0.4 with a baseline ~0.1)",
                            "this_run": share,
                            "se": float("nan"),
                            "se_replicates": float("nan"),
                            "se_within_run": float("nan"),
                            "n_replicates": max(s_r, g_r),
                            "note": f"baseline {bm:.3f}",
                        }
                    )
            else:
                bse = float(sb["baseline_se"])
                add(
                    5,
                    float(sb["diff"]),
                    float(np.hypot(s_rep, bse)),
                    f"swarm {sb['mean']:.3f} at p_target = {sb.p_target:g} vs baseline "
                    f"{sb['baseline_mean']:.3f}",
                    float(np.hypot(s_within, bse)),
                    s_r,
                )
    for k, paper, mine in (
        ("Re_lambda", "~433", card.get("Re_lambda")),
        ("L_box / eta", "2200", card.get("L_box_over_eta")),
        ("T / tau_eta", "~237", card.get("duration_tau_eta")),
        ("T / T_L", "~5", card.get("duration_T_L")),
        ("u_rms / u_eta", "~18", card["u_rms"] / card["u_eta"]),
    ):
        rows.append(
            {
                "quantity": f"flow: {k}",
                "paper": paper,
                "this_run": float(mine),
                "se": float("nan"),
                "se_replicates": float("nan"),
                "se_within_run": float("nan"),
                "n_replicates": 1,
                "note": "",
            }
        )
    return pd.DataFrame(rows)
