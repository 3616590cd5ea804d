"""The single-scale study (issue 25 item 5): does the advantage of trajectory guidance need
multiscale turbulence? The tables of single-scale synthetic flows
(:mod:`turbnav.flows.single_scale`) beside DNS flows, from the per-flow workflow tables,
and the Reynolds ladder's fitted guidance ratio at each kind's ``u_rms/u_eta``.

Quantities, per flow, guided variant and speed (``<chi_z>`` in units of each flow's u_rms):

- ``best_local``: the best local strategy (the baseline row of the optimum table: the max
  over the parameter grid of the baseline strategies, the guided runs' baseline);
- ``greedy``, ``pred``: guided ``<chi_z>``;
- ``greedy/best_local``, ``pred/best_local``: their ratio to ``best_local`` (the Reynolds
  ladder's "guided / best local");
- ``swarm_best/pred``: the best swarm with ``p_target < 1`` (max over the given p_target
  and T_p) over predictive guidance of the swarm's guided variant (the ladder's
  "swarm / guidance"); ``swarm_p<p>/pred``: the swarm at one (p_target, T_p).

The within-flow SE of a mean is the table's ``se`` (over swimmers, or over replicates where
the summary has them); of a ratio ``r = a/b`` the delta method with both sides treated as
independent, ``r sqrt((se_a/a)^2 + (se_b/b)^2)`` (the runs share initial positions, so for
positively correlated sides this overstates it). Over flows of one kind
:func:`turbnav.study.population_studies.flow_spread` gives the mean, the flow-to-flow SD
(``sd_flows``), the SE of the ensemble mean and the mean within-flow SE.

The ladder's fit (docs/results.md, "Scaling fits"): ``ratio = A (u_eta/u_rms)^beta
(column strength)^gamma``, given by its value ``ratio_ref`` at a reference flow
``(x_ref, c_ref)``, ``x = u_rms/u_eta``; at another flow
``ratio_ref (x_ref/x)^beta (c/c_ref)^gamma``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from turbnav.core.units import fmt_value
from turbnav.study.population_studies import flow_spread

__all__ = [
    "GUIDED",
    "flow_values",
    "spread_table",
    "ladder_prediction",
    "ladder_table",
    "study_markdown",
]

#: the guided strategies of the table
GUIDED = ("greedy", "pred")


def _ratio(a, se_a, b, se_b) -> tuple[float, float]:
    if not (b and np.isfinite(b) and np.isfinite(a)):
        return math.nan, math.nan
    r = a / b
    rel = math.hypot(se_a / a if a else math.nan, se_b / b)
    return r, abs(r) * rel


def _row(kind, flow, variant, speed, v_s, quantity, value, se, **extra) -> dict:
    return {
        "kind": kind,
        "flow": flow,
        "variant": variant,
        "speed": str(speed),
        "v_s": float(v_s),
        "quantity": quantity,
        "value": float(value),
        "se_within": float(se),
        **extra,
    }


def flow_values(
    flows: dict,
    swarm_variant: str | None = None,
    swarm_p_targets=(),
    swarm_p: float | None = None,
    swarm_T_p: float | None = None,
    swarm_T_ps=(),
) -> pd.DataFrame:
    """One row per (kind, flow, variant, speed, quantity) with ``value`` and ``se_within``.

    ``flows``: ``{name: {"kind", "optimum", "guided", "swarm"}}``: the flow's optimum table
    (``results/local/<flow>/optimum.csv``), its guided summary
    (:func:`turbnav.study.summaries.guided_summary`, any set of variants) and its swarm
    summary (``results/swarm/<flow>/<variant>-<j_stay>/summary.csv``) or None.
    ``swarm_variant``: the guided variant of the swarm's pursuers (its ``pred`` is the
    denominator); ``swarm_p_targets``: the p_target values (< 1) over which the best swarm is
    taken (empty: every p_target < 1 of the summary) and ``swarm_T_ps`` the horizons (empty:
    every one), so that flows with more configurations run compare on the same set; ``swarm_p``, ``swarm_T_p``: the single swarm configuration
    reported beside it. ``best_local`` has the variant ``""``, the swarm quantities that of
    the pursuers.
    """
    rows = []
    for name, f in flows.items():
        kind = f["kind"]
        opt = f["optimum"]
        base = opt[opt["baseline"].astype(bool)]
        for _, r in base.iterrows():
            rows.append(
                _row(
                    kind,
                    name,
                    "",
                    r["speed"],
                    r["v_s"],
                    "best_local",
                    r["mean"],
                    r["se"],
                    strategy=f"{r['strategy']}-{fmt_value(r['param_opt'])}",
                )
            )
        g = f.get("guided")
        pred = {}
        if g is not None and len(g):
            for _, r in g[g["strategy"].isin(GUIDED)].iterrows():
                v, s = r["variant"], r["strategy"]
                rows.append(_row(kind, name, v, r["speed"], r["v_s"], s, r["mean"], r["se"]))
                ratio, se = _ratio(r["mean"], r["se"], r["baseline_mean"], r["baseline_se"])
                rows.append(_row(kind, name, v, r["speed"], r["v_s"], f"{s}/best_local", ratio, se))
                if s == "pred":
                    pred[(v, str(r["speed"]))] = (float(r["mean"]), float(r["se"]))
        w = f.get("swarm")
        if w is None or not len(w):
            continue
        w = w[w["p_target"] < 1]
        if swarm_p_targets:
            w = w[np.isclose(w["p_target"].to_numpy(float)[:, None], list(swarm_p_targets)).any(1)]
        if swarm_T_ps:
            w = w[np.isclose(w["T_p_T_E"].to_numpy(float)[:, None], list(swarm_T_ps)).any(1)]
        if swarm_variant is not None:
            w = w[w["variant"] == swarm_variant]
        for (variant, speed), ws in w.groupby(["variant", "speed"]):
            if (variant, str(speed)) not in pred:
                continue
            pm, pse = pred[(variant, str(speed))]
            best = ws.loc[ws["mean"].idxmax()]
            ratio, se = _ratio(best["mean"], best["se"], pm, pse)
            rows.append(
                _row(
                    kind,
                    name,
                    variant,
                    speed,
                    best["v_s"],
                    "swarm_best/pred",
                    ratio,
                    se,
                    strategy=f"p{fmt_value(best['p_target'])}-Tp{fmt_value(best['T_p_T_E'])}",
                )
            )
            if swarm_p is not None:
                one = ws[np.isclose(ws["p_target"], swarm_p) & np.isclose(ws["T_p_T_E"], swarm_T_p)]
                if len(one):
                    o = one.iloc[0]
                    ratio, se = _ratio(o["mean"], o["se"], pm, pse)
                    q = f"swarm_p{fmt_value(swarm_p)}/pred"
                    rows.append(_row(kind, name, variant, speed, o["v_s"], q, ratio, se))
    out = pd.DataFrame(rows)
    if "strategy" not in out:
        out["strategy"] = ""
    out["strategy"] = out["strategy"].fillna("")
    return out


def spread_table(values: pd.DataFrame) -> pd.DataFrame:
    """Per (kind, variant, speed, quantity): the mean over flows, ``sd_flows``,
    ``se_flows``, ``mean_se_within``, ``n_flows`` (:func:`flow_spread`) and the mean v_s."""
    keys = ["kind", "variant", "speed", "quantity"]
    out = flow_spread(values, keys, "value", se="se_within")
    v = values.groupby(keys, dropna=False)["v_s"].mean().rename("v_s").reset_index()
    return out.merge(v, on=keys, how="left")


def ladder_prediction(fit: dict, x: float, c: float, x_ref: float, c_ref: float) -> float:
    """The ladder's ratio at ``u_rms/u_eta = x`` and column strength ``c`` from its value
    ``fit["ratio_ref"]`` at ``(x_ref, c_ref)``: ``ratio_ref (x_ref/x)^beta (c/c_ref)^gamma``."""
    return float(fit["ratio_ref"] * (x_ref / x) ** fit["beta"] * (c / c_ref) ** fit["gamma"])


def ladder_table(
    values: pd.DataFrame, cards: dict, kinds: dict, ladder: dict, speed_tokens: dict
) -> pd.DataFrame:
    """The observed ``pred/best_local`` of each kind beside the ladder's prediction at the
    kind's flows.

    ``cards``: ``{flow: card}``; ``kinds``: ``{flow: kind}``; ``ladder``: the study's
    ``ladder`` block (``variant``, ``u_rms_over_u_eta_ref``, ``column_strength_ref``,
    ``fits``: ``{v_s, ratio_ref, beta, gamma}``); ``speed_tokens``: ``{fit v_s: speed
    token}``. One row per (kind, fit speed): the kind's mean ``u_rms/u_eta`` and column
    strength (with their flow-to-flow SD), the observed ratio (mean over flows, sd_flows,
    se_flows, mean_se_within, n_flows), ``predicted`` (the mean over the kind's flows of the
    prediction at each flow's own x and c), ``predicted_x_only`` (column strength at
    ``c_ref``) and ``observed/predicted``.
    """
    xr, cr = float(ladder["u_rms_over_u_eta_ref"]), float(ladder["column_strength_ref"])
    variant = ladder.get("variant", "paper")
    obs = values[(values["quantity"] == "pred/best_local") & (values["variant"] == variant)]
    rows = []
    for kind in dict.fromkeys(kinds.values()):
        names = [f for f, k in kinds.items() if k == kind]
        x = np.array([cards[f]["u_rms_over_u_eta"] for f in names], dtype=float)
        c = np.array([cards[f]["column_uz_rms_over_u_prime"] for f in names], dtype=float)
        for fit in ladder["fits"]:
            tok = speed_tokens[fit["v_s"]]
            o = obs[(obs["kind"] == kind) & (obs["speed"] == tok)]
            sp = flow_spread(o.assign(k=kind), "k", "value", se="se_within").iloc[0]
            pred = np.mean([ladder_prediction(fit, xi, ci, xr, cr) for xi, ci in zip(x, c)])
            pred_x = np.mean([ladder_prediction(fit, xi, cr, xr, cr) for xi in x])
            rows.append(
                {
                    "kind": kind,
                    "speed": tok,
                    "variant": variant,
                    "u_rms_over_u_eta": float(x.mean()),
                    "u_rms_over_u_eta_sd_flows": float(x.std(ddof=1)) if x.size > 1 else math.nan,
                    "column_strength": float(c.mean()),
                    "column_strength_sd_flows": float(c.std(ddof=1)) if c.size > 1 else math.nan,
                    "observed": sp["mean"],
                    "observed_sd_flows": sp["sd_flows"],
                    "observed_se_flows": sp["se_flows"],
                    "observed_mean_se_within": sp["mean_se_within"],
                    "n_flows": int(sp["n_flows"]),
                    "predicted": float(pred),
                    "predicted_x_only": float(pred_x),
                    "observed/predicted": float(sp["mean"] / pred) if pred else math.nan,
                    "beta": float(fit["beta"]),
                    "gamma": float(fit["gamma"]),
                }
            )
    return pd.DataFrame(rows)


def _cell(r, digits=3) -> str:
    if not np.isfinite(r["mean"]):
        return "-"
    s = f"{r['mean']:.{digits}f}"
    if r["n_flows"] > 1:
        s += f" [{r['sd_flows']:.{digits}f}]"
    if np.isfinite(r["mean_se_within"]):
        s += f" ({r['mean_se_within']:.{digits}f})"
    return s


def study_markdown(spread: pd.DataFrame, quantities, variant: str, kinds) -> str:
    """Markdown table: one row per speed, one column per (kind, quantity), each cell
    ``mean over flows [flow-to-flow SD] (mean within-flow SE)``."""
    sel = spread[(spread["variant"].isin([variant, ""])) & spread["quantity"].isin(quantities)]
    speeds = sorted(sel["speed"].unique(), key=lambda t: float(str(t).rstrip("ueta") or 0))
    cols = [(k, q) for q in quantities for k in kinds]
    head = "| v_s (u_rms) | " + " | ".join(f"{q} {k}" for k, q in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for sp in speeds:
        cells = []
        for k, q in cols:
            m = sel[(sel["speed"] == sp) & (sel["kind"] == k) & (sel["quantity"] == q)]
            cells.append(_cell(m.iloc[0]) if len(m) else "-")
        lines.append(f"| {sp} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
