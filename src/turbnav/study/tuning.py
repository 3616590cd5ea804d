"""Tuning the swarm's guided parameters with Optuna: does "could be improved by tuning" hold,
and by how much, on flows the tuning never saw?

A trial sets some keys of one guided variant (``r_track_eta``, ``aim_margin_eta``,
``smoothing_tau_eta``, ``n_candidates``, and any remedy key the variant accepts) and some
keys of the swarm run (:data:`RUN_KEYS`: ``T_p_T_E``, ``j_stay``, ``p_target``); the
objective is the mean over the training flows of each flow's swarm ``<chi_z>`` from the
same initial positions in every trial (paired trials: the noise of the positions does not
enter the comparison of two trials, only the flows' own response). The study lives in an
SQLite file, so an interrupted tuning resumes with the trials it has (a trial cut off while
running is marked failed and not counted).

The held-out check (:func:`evaluate_sets`) runs the best trial's values and the paper's
variant from several initial-position replicates on every training and held-out flow;
:func:`holdout_summary` reports, per set and split, the mean over flows with its
flow-to-flow SD and SE and the paired difference tuned - paper with its flow-to-flow SE.

Optuna is an optional dependency (extra ``[tune]``); it is imported only where a study is
opened. Units: the config's (lengths in eta or L, times in tau_eta or T_E, speeds u_rms).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from turbnav.swim.modes import GUIDED_UNIT_KEYS, OPTIONAL_UNIT_KEYS

__all__ = [
    "RUN_KEYS",
    "Dimension",
    "search_space",
    "apply_values",
    "TuningFlow",
    "swarm_chi",
    "open_study",
    "run_trials",
    "trials_table",
    "importance_table",
    "evaluate_sets",
    "holdout_summary",
]

#: keys of a trial that set the swarm run rather than the guided variant
RUN_KEYS = ("T_p_T_E", "j_stay", "p_target")
_SAMPLERS = ("tpe", "cmaes", "random")


@dataclass(frozen=True)
class Dimension:
    """One tuned key: a float or integer range (``log`` for a log-uniform prior) or a list
    of ``choices``."""

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple | None = None

    @classmethod
    def from_config(cls, name: str, spec: dict, where: str = "tuning.space") -> "Dimension":
        """From ``{low, high, log?, int?}`` or ``{choices: [...]}``; messages name the key."""
        key = f"{where}.{name}"
        if not isinstance(spec, dict):
            raise ValueError(f"config key {key}: a mapping {{low, high}} or {{choices}}")
        if "choices" in spec:
            choices = tuple(spec["choices"])
            if not choices:
                raise ValueError(f"config key {key}.choices: at least one value")
            return cls(name, choices=choices)
        try:
            low, high = float(spec["low"]), float(spec["high"])
        except KeyError as e:
            raise ValueError(f"config key {key}: missing {e.args[0]}") from None
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ValueError(f"config key {key}: need finite low < high, got {low}, {high}")
        log = bool(spec.get("log", False))
        if log and low <= 0:
            raise ValueError(f"config key {key}: a log range needs low > 0, got {low}")
        return cls(name, low, high, log=log, integer=bool(spec.get("int", False)))

    def suggest(self, trial):
        """The trial's value of this key (Optuna's ``suggest_*``)."""
        if self.choices is not None:
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)


def search_space(space: dict, where: str = "tuning.space") -> list[Dimension]:
    """The dimensions of a config's ``tuning.space`` mapping (key -> range), in key order."""
    if not space:
        raise ValueError(f"config key {where}: name at least one key to tune")
    return [Dimension.from_config(k, v, where) for k, v in space.items()]


def apply_values(base_variant: dict, base_run: dict, values: dict) -> tuple[dict, dict]:
    """The variant and run keys of a trial: ``values`` over the base variant (a tuned
    length or time replaces the base's key of the same quantity in any unit, a tuned
    ``r_track_eta`` the base's ``r_track_L``) and over the
    base run keys (:data:`RUN_KEYS`)."""
    variant, run = dict(base_variant), dict(base_run)
    for k, v in values.items():
        if k in RUN_KEYS:
            run[k] = v
            continue
        for stem, units in {**GUIDED_UNIT_KEYS, **OPTIONAL_UNIT_KEYS}.items():
            if k in (f"{stem}_{u}" for u in units):
                for u in units:
                    variant.pop(f"{stem}_{u}", None)
        variant[k] = v
    return variant, run


@dataclass
class TuningFlow:
    """One flow a tuning runs on: its name, the flow (e.g. a ``StoreFlow``), its card and its
    local optimum table (the swarm's baseline comes from there)."""

    name: str
    flow: object
    card: dict
    optimum: pd.DataFrame


def swarm_chi(
    tf: TuningFlow,
    speed: str,
    variant: dict,
    run: dict,
    swimmers: dict,
    n_swimmers: int,
    replicate: int = 0,
    variant_name: str = "tuned",
    threads=None,
) -> tuple[float, float]:
    """``(<chi_z>, per-swimmer SE)`` of one swarm on one flow at the config speed ``speed``
    (e.g. ``"4 u_rms"``), guided keys ``variant``, run keys ``run`` (:data:`RUN_KEYS`) and
    the swimmers block of the config; ``replicate`` picks the initial positions (0: those of
    the workflow's swarm runs)."""
    from turbnav.core.units import Speed
    from turbnav.swim.swarm_runs import SwarmRunSpec, run_swarm

    sp = Speed.parse(speed, "tuning.v_s")
    spec = SwarmRunSpec(
        v_s=sp.in_u_rms(tf.card),
        speed=sp.token,
        p_target=float(run["p_target"]),
        T_p_T_E=float(run["T_p_T_E"]),
        variant=variant_name,
        variant_params=dict(variant),
        j_stay=str(run["j_stay"]),
        n_swimmers=int(n_swimmers),
        seed=int(swimmers["seed"]),
        dt_ctrl_tau_eta=float(swimmers["dt_ctrl_tau_eta"]),
        substeps=int(swimmers["substeps"]),
        sampling=str(swimmers["sampling"]),
        duration_tau_eta=swimmers.get("duration_tau_eta"),
        replicate=int(replicate),
    )
    ds = run_swarm(tf.flow, tf.card, spec, tf.optimum, threads=threads, progress=False)
    chi = ds["chi_z"].values.astype(np.float64)
    return float(chi.mean()), float(chi.std(ddof=1) / math.sqrt(chi.size))


def open_study(storage_path, study_name: str, sampler: str = "tpe", seed: int = 0):
    """Create or reopen the Optuna study ``study_name`` in the SQLite file ``storage_path``
    (direction: maximise). A trial left RUNNING by an interrupted process is marked FAIL.

    The sampler is seeded with ``seed`` plus the number of finished trials, so a resumed
    study draws reproducibly, though not the values an uninterrupted one would have drawn
    (the sampler's random state is not stored)."""
    import optuna
    from optuna.trial import TrialState

    if sampler not in _SAMPLERS:
        raise ValueError(f"tuning.sampler = {sampler!r} (allowed: {', '.join(_SAMPLERS)})")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{storage_path}"
    study = optuna.create_study(
        storage=storage, study_name=study_name, direction="maximize", load_if_exists=True
    )
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)
    n_done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    s = int(seed) + n_done
    if sampler == "tpe":
        smp = optuna.samplers.TPESampler(seed=s, multivariate=True)
    elif sampler == "cmaes":
        smp = optuna.samplers.CmaEsSampler(seed=s, warn_independent_sampling=False)
    else:
        smp = optuna.samplers.RandomSampler(seed=s)
    study.sampler = smp
    return study


def run_trials(study, evaluate, space: list[Dimension], n_trials: int, enqueue=(), log=print):
    """Run trials until ``n_trials`` have finished (COMPLETE) in ``study``.

    ``evaluate(values) -> dict flow name -> <chi_z>`` runs one trial's swarms; the objective
    is the mean over flows, and each flow's value is kept as a user attribute ``chi:<flow>``.
    ``enqueue``: value dicts tried first (e.g. the paper's values, so that trial 0 is the
    reference) if the study has no trial yet. Logs one line per trial with rate and ETA."""
    from optuna.trial import TrialState

    def done():
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

    if not study.get_trials(deepcopy=False):
        for v in enqueue:
            study.enqueue_trial(dict(v), skip_if_exists=True)
    n0, t0 = done(), time.monotonic()
    while (n := done()) < n_trials:
        trial = study.ask()
        values = {d.name: d.suggest(trial) for d in space}
        try:
            per_flow = evaluate(values)
        except Exception:
            study.tell(trial, state=TrialState.FAIL)
            raise
        for name, chi in per_flow.items():
            trial.set_user_attr(f"chi:{name}", float(chi))
        value = float(np.mean(list(per_flow.values())))
        study.tell(trial, value)
        rate = (n + 1 - n0) / max(time.monotonic() - t0, 1e-9)
        eta = (n_trials - n - 1) / rate if rate > 0 else float("nan")
        log(
            f"[tuning] trial {trial.number} ({n + 1}/{n_trials}): {value:.4f} "
            f"(best {study.best_value:.4f}); {60 * rate:.2f} trials/min, ETA {eta / 60:.1f} min"
        )
    return study


def trials_table(study) -> pd.DataFrame:
    """One row per finished trial: ``number, value, best_so_far``, the tuned values
    (``param:<key>``) and each training flow's ``<chi_z>`` (``chi:<flow>``)."""
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        row = {"number": t.number, "value": t.value}
        row.update({f"param:{k}": v for k, v in t.params.items()})
        row.update({k: v for k, v in t.user_attrs.items() if k.startswith("chi:")})
        rows.append(row)
    df = pd.DataFrame(rows).sort_values("number").reset_index(drop=True)
    df.insert(2, "best_so_far", df["value"].cummax())
    return df


def importance_table(study, seed: int = 0) -> pd.DataFrame:
    """fANOVA importance of each tuned key for the objective (Optuna's default evaluator,
    seeded; shares that sum to 1). Empty with fewer than two finished trials."""
    import optuna

    try:
        imp = optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.FanovaImportanceEvaluator(seed=seed)
        )
    except (RuntimeError, ValueError):
        imp = {}
    return pd.DataFrame({"param": list(imp), "importance": [float(v) for v in imp.values()]})


def evaluate_sets(sets: dict, flows: dict, splits: dict, replicates: int, run_one, log=print):
    """Run every parameter set on every flow from ``replicates`` initial-position
    replicates: ``sets`` name -> ``(variant, run)``; ``flows`` name -> :class:`TuningFlow`;
    ``splits`` flow name -> ``"train"`` or ``"test"``; ``run_one(tf, variant, run,
    replicate) -> (chi, se)``. One row per (set, flow, replicate)."""
    rows = []
    for set_name, (variant, run) in sets.items():
        for name, tf in flows.items():
            for r in range(replicates):
                chi, se = run_one(tf, variant, run, r)
                rows.append(
                    {
                        "set": set_name,
                        "flow": name,
                        "split": splits[name],
                        "replicate": r,
                        "chi_mean": chi,
                        "se_within_run": se,
                    }
                )
                log(f"[tuning] {set_name} on {name} replicate {r}: <chi_z> = {chi:.4f}")
    return pd.DataFrame(rows)


def _flow_stats(x) -> dict:
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    sd = float(x.std(ddof=1)) if n > 1 else float("nan")
    return {"mean": float(x.mean()), "sd_flows": sd, "se_flows": sd / math.sqrt(n), "n_flows": n}


def holdout_summary(rows: pd.DataFrame, references=("paper", "baseline")) -> pd.DataFrame:
    """Per (set, split): the mean over flows of each flow's replicate-mean ``<chi_z>``, its
    flow-to-flow SD and SE (``se_flows`` = SD / sqrt(n_flows): the uncertainty of the mean
    over flows), the mean replicate SE within a flow (``se_replicates``, SD over replicates
    / sqrt(R)) and the mean per-swimmer SE (``se_within_run``); and for each reference set
    present (``paper``: the paper's variant; ``baseline``: p_target 1, every swimmer a
    target, i.e. the baseline strategy from the same positions) the paired difference on the
    same flows and replicates, ``diff_<ref>`` with its flow-to-flow SE
    ``diff_<ref>_se_flows``."""
    per_flow = (
        rows.groupby(["set", "split", "flow"], sort=False)
        .agg(
            chi=("chi_mean", "mean"),
            sd_rep=("chi_mean", lambda x: x.std(ddof=1) if len(x) > 1 else np.nan),
            n_rep=("chi_mean", "size"),
            se_within=("se_within_run", "mean"),
        )
        .reset_index()
    )
    per_flow["se_rep"] = per_flow["sd_rep"] / np.sqrt(per_flow["n_rep"])
    out = []
    for (s, split), g in per_flow.groupby(["set", "split"], sort=False):
        row = {"set": s, "split": split, **_flow_stats(g["chi"])}
        row["se_replicates"] = float(g["se_rep"].mean())
        row["n_replicates"] = int(g["n_rep"].min())
        row["se_within_run"] = float(g["se_within"].mean())
        for ref in references:
            r = per_flow[(per_flow["set"] == ref) & (per_flow["split"] == split)]
            if s == ref or not len(r):
                continue
            d = (g.set_index("flow")["chi"] - r.set_index("flow")["chi"]).dropna()
            st = _flow_stats(d)
            row[f"diff_{ref}"], row[f"diff_{ref}_se_flows"] = st["mean"], st["se_flows"]
        out.append(row)
    return pd.DataFrame(out)
