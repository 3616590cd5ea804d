"""The jobs of the tuning study (config ``tuning``, workflow/rules/tuning.smk): the Optuna
study of one speed on the training flows (rule ``tune_swarm``) and the held-out check of its
best values against the paper's variant and the baseline (rule ``tune_holdout``).

Both read their flows from the rule's inputs in the order of ``params.flows`` (one store,
card and optimum table per flow) and write their tables atomically; the Optuna study itself
stays in an SQLite file beside the outputs, so a killed tuning resumes from its finished
trials.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["check_tuning", "tuning_flows", "tune_job", "holdout_job"]


def check_tuning(tu: dict, flows, variants, speeds, local_speeds) -> None:
    """Stop at start-up, naming the key, if the tuning block names a flow, variant or speed
    the config does not have, or a flow both for training and held out; ``speeds`` and
    ``local_speeds``: file-name tokens of tuning.v_s and local.v_s."""

    def allowed(xs):
        return ", ".join(str(x) for x in xs)

    for key in ("train_flows", "test_flows"):
        for n in tu[key]:
            if n not in flows:
                raise ValueError(
                    f"config key tuning.{key}: {n!r} is not a flow of the flows list "
                    f"(allowed: {allowed(flows)}; merge the study over config/ensemble.yaml)"
                )
    both = sorted(set(tu["train_flows"]) & set(tu["test_flows"]))
    if both:
        raise ValueError(f"config key tuning.test_flows: {both} are training flows too")
    if tu["variant"] not in variants:
        raise ValueError(
            f"config key tuning.variant: {tu['variant']!r} (allowed: {allowed(variants)})"
        )
    for text, v in zip(tu["v_s"], speeds):
        if v not in local_speeds:
            raise ValueError(
                f"config key tuning.v_s: {text!r} is not in local.v_s (the baseline comes from "
                f"there; allowed: {allowed(local_speeds)})"
            )


def tuning_flows(names, stores, cards, optima, vs_token: str):
    """``name -> TuningFlow`` from parallel lists of flow names, store paths, card paths
    and optimum-table paths (the optimum of the speed ``vs_token``)."""
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.io.tables import read_table
    from turbnav.pipeline.jobs import read_card
    from turbnav.study.tuning import TuningFlow

    return {
        n: TuningFlow(n, StoreFlow(s), read_card(c), read_table(o))
        for n, s, c, o in zip(names, stores, cards, optima, strict=True)
    }


def _runner(params, speed, threads):
    from turbnav.study.tuning import swarm_chi

    def run_one(tf, variant, run, replicate=0):
        return swarm_chi(
            tf,
            speed,
            variant,
            run,
            params.swimmers,
            params.n_swimmers,
            replicate=replicate,
            threads=threads,
        )

    return run_one


def tune_job(input, output, params, wildcards, threads, log):
    """One speed's Optuna study on the training flows; writes the trial table, the
    parameter importances and the best values (JSON: the trial's keys, its objective and the
    variant and run keys they give)."""
    from turbnav.io.atomic import atomic_path
    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.tuning import (
        apply_values,
        importance_table,
        open_study,
        run_trials,
        search_space,
        trials_table,
    )

    tu = params.tuning
    flows = tuning_flows(params.flows, input.stores, input.cards, input.optima, wildcards.vs)
    space = search_space(tu["space"])
    run_one = _runner(params, params.speed, threads)
    base_run = dict(tu["run"])

    def evaluate(values):
        variant, run = apply_values(params.variant, base_run, values)
        return {n: run_one(tf, variant, run)[0] for n, tf in flows.items()}

    db = Path(output.trials).with_name("study.db")
    study = open_study(db, f"{tu['name']}-vs{wildcards.vs}", tu["sampler"], tu["seed"])
    paper = {d.name: _paper_value(d, params.variant, base_run) for d in space}
    enqueue = [paper] if all(v is not None for v in paper.values()) else []
    run_trials(study, evaluate, space, int(tu["n_trials"]), enqueue=enqueue, log=print)
    write_csv_atomic(trials_table(study), output.trials)
    write_csv_atomic(importance_table(study, seed=int(tu["seed"])), output.importance)
    best = study.best_trial
    variant, run = apply_values(params.variant, base_run, best.params)
    doc = {
        "speed": params.speed,
        "trial": best.number,
        "objective": best.value,
        "values": best.params,
        "variant": variant,
        "run": run,
        "train_flows": list(params.flows),
    }
    with atomic_path(output.best) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"[tuning] best trial {best.number}: {best.value:.4f} {best.params}", flush=True)


def _paper_value(dim, variant: dict, run: dict):
    """The base (paper) value of a tuned key, if the base sets it in the same unit and it
    lies in the key's range; else None (then no reference trial is enqueued)."""
    v = run.get(dim.name) if dim.name in run else variant.get(dim.name)
    if v is None:
        return None
    if dim.choices is not None:
        return v if v in dim.choices else None
    return v if dim.low <= float(v) <= dim.high else None


def holdout_job(input, output, params, wildcards, threads, log):
    """The best values, the paper's variant and the baseline (p_target 1) on every training
    and held-out flow from ``tuning.holdout_replicates`` replicates: the rows and the
    summary (:func:`turbnav.study.tuning.holdout_summary`)."""
    from turbnav.io.tables import write_csv_atomic
    from turbnav.study.tuning import evaluate_sets, holdout_summary

    tu = params.tuning
    best = json.loads(Path(input.best).read_text())
    flows = tuning_flows(params.flows, input.stores, input.cards, input.optima, wildcards.vs)
    splits = {n: ("train" if n in tu["train_flows"] else "test") for n in flows}
    base_run = dict(tu["run"])
    sets = {
        "tuned": (best["variant"], best["run"]),
        "paper": (dict(params.variant), base_run),
        "baseline": (dict(params.variant), {**base_run, "p_target": 1.0}),
    }
    rows = evaluate_sets(
        sets, flows, splits, int(tu["holdout_replicates"]), _runner(params, params.speed, threads)
    )
    rows.insert(0, "v_s", params.speed)
    write_csv_atomic(rows, output.rows)
    summary = holdout_summary(rows)
    summary.insert(0, "v_s", params.speed)
    write_csv_atomic(summary, output.summary)
    print(summary.to_string(), flush=True)
