"""The jobs of the learning study (config ``learning_study``, workflow/rules/study_learning.smk):
train one policy kind at one speed on the training flows (rule ``learning_train``, from the
baseline rule ``learning_baseline`` chose on them), evaluate
it beside its baseline on one flow (rule ``learning_evaluate``). The tables (rule
``learning_table``) are :func:`turbnav.study.learning.learning_tables`, which reads the
files these jobs write.

A policy kind is an entry of ``learning_study.policies`` with a ``kind`` key; :data:`KINDS`
maps each kind to its train and evaluate functions, so a further kind is one more entry
here and in the config. Kind ``local_linear``:
:mod:`turbnav.rl.train` (CMA-ES over a linear policy family of :mod:`turbnav.rl.policies`)
against the better of surfing and CGA, both chosen on the training flows
(:func:`turbnav.study.learning.choose_baseline`). Kind ``guided_switch``:
:mod:`turbnav.rl.switching` (CMA-ES over when to intercept, abandon or switch targets,
from the predictive rule) against ``pred`` itself, the kernel's own rule, from the same
swimmers and each flow's own targets and baseline local strategy (its ``optimum.csv``).

This is the one part of the workflow that imports :mod:`turbnav.rl` (its Gym-free modules,
inside the job functions): no stage of the default workflow reaches it. Training keeps a
checkpoint beside its outputs (``checkpoint.pkl``), so a killed training resumes from its
last generation.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

__all__ = [
    "KINDS",
    "GUIDED_KINDS",
    "check_learning",
    "guided_inputs",
    "train_job",
    "evaluate_job",
    "eval_key",
]


def check_learning(ls: dict, flows, local_speeds, speed_tokens, variants=None) -> None:
    """Stop at start-up, naming the key, when ``learning_study`` names a flow that is not in
    ``flows:``, a flow both for training and held out, an unknown policy kind, or a speed
    without local runs (the baseline comes from them). ``speed_tokens``: a function from a
    list of speed texts and a key name to file-name tokens; ``variants``: the config's
    ``guided.variants`` (a guided kind's ``variant`` must name one)."""
    names = list(flows)
    for key in ("train_flows", "test_flows"):
        for n in ls[key]:
            if n not in names:
                raise ValueError(
                    f"config key learning_study.{key}: {n!r} is not a flow of the flows list "
                    f"(allowed: {', '.join(names)})"
                )
    both = sorted(set(ls["train_flows"]) & set(ls["test_flows"]))
    if both:
        raise ValueError(f"config key learning_study.test_flows: {both} are training flows too")
    for name, pol in ls["policies"].items():
        if pol["kind"] not in KINDS:
            raise ValueError(
                f"config key learning_study.policies.{name}.kind: {pol['kind']!r} "
                f"(allowed: {', '.join(KINDS)})"
            )
        if pol["kind"] in GUIDED_KINDS and variants is not None:
            v = pol.get("variant", "paper")
            if v not in variants:
                raise ValueError(
                    f"config key learning_study.policies.{name}.variant: {v!r} "
                    f"(allowed: the guided.variants {', '.join(variants)})"
                )
        for text, v in zip(
            pol["v_s"], speed_tokens(pol["v_s"], f"learning_study.policies.{name}.v_s")
        ):
            if v not in local_speeds:
                raise ValueError(
                    f"config key learning_study.policies.{name}.v_s: {text!r} is not in "
                    f"local.v_s (the baseline comes from the local runs)"
                )


def guided_inputs(policy: dict, flows, vs: str, policy_dir: str):
    """The inputs of a policy's train or evaluate job that depend on its kind, for the
    ``flows`` at speed token ``vs``: ``(baseline, targets, optima)``. A local kind reads its
    baseline ``<policy_dir>/baseline.json`` (rule ``learning_baseline``) and no targets; a
    guided kind (:data:`GUIDED_KINDS`, whose baseline is pred itself) reads each flow's
    targets and optimum table instead."""
    if policy["kind"] not in GUIDED_KINDS:
        return f"{policy_dir}/baseline.json", [], []
    return (
        [],
        [f"results/targets/{n}/vs{vs}.zarr" for n in flows],
        [f"results/local/{n}/vs{vs}/optimum.csv" for n in flows],
    )


def eval_key(policy: str, vs: str, flow: str) -> str:
    """The seed-stream key of an evaluation (distinct from every training stream)."""
    return f"eval/{policy}/vs{vs}/{flow}"


def _flows(names, stores, cards):
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.pipeline.jobs import read_card
    from turbnav.rl.train import TrainingFlow

    return [
        TrainingFlow(n, StoreFlow(s), read_card(c))
        for n, s, c in zip(names, stores, cards, strict=True)
    ]


def _batch_args(swimmers: dict, features: dict) -> dict:
    return {
        "dt_ctrl_tau_eta": float(swimmers["dt_ctrl_tau_eta"]),
        "substeps": int(swimmers["substeps"]),
        "sampling": swimmers["sampling"],
        **features,
    }


def _write_json(doc, path):
    from turbnav.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=2) + "\n")


def _train_local_linear(input, output, params, wildcards, threads):
    import pandas as pd

    from turbnav.io.tables import write_csv_atomic
    from turbnav.rl.policies import family
    from turbnav.rl.train import CURVE_COLUMNS, Budget, train_local_policy

    pol = params.policy
    ls = params.study
    choice = json.loads(Path(input.baseline).read_text())
    features = {
        "tau_surf_tau_eta": choice["params"]["surf"],
        "theta_c_deg": choice["params"]["cga"],
    }
    print(
        f"[learn] baseline on the training flows {list(params.flows)}: {choice['strategy']} "
        f"{choice['param']:g} (mean <chi_z> {choice['mean']:.4f}); features tau_surf "
        f"{features['tau_surf_tau_eta']:g} tau_eta, theta_c {features['theta_c_deg']:g} deg",
        flush=True,
    )
    b = pol["budget"]
    budget = Budget(
        generations=int(b["generations"]),
        popsize=b.get("popsize"),
        sigma0=float(b["sigma0"]),
        n_swimmers=int(b["n_swimmers"]),
        duration_tau_eta=b.get("duration_tau_eta"),
    )
    flows = _flows(params.flows, input.stores, input.cards)
    seed = int(ls["seed"])
    result = train_local_policy(
        flows,
        v_s=params.speed,
        budget=budget,
        seed=seed,
        family=pol["family"],
        x0=choice["strategy"],
        checkpoint=Path(output.policy).with_name("checkpoint.pkl"),
        threads=threads,
        **_batch_args(params.swimmers, features),
    )
    fam = family(pol["family"])
    doc = {
        "kind": pol["kind"],
        "policy": wildcards.policy,
        "speed": wildcards.vs,
        "v_s": params.speed,
        "family": result.family,
        "names": list(fam.names),
        "theta": result.theta.tolist(),
        "W": result.W.tolist(),
        "b": result.b.tolist(),
        "features": features,
        "baseline": {"strategy": choice["strategy"], "param": choice["param"]},
        "baseline_train_mean": choice["mean"],
        "train_flows": list(params.flows),
        "seed": seed,
        "budget": {k: getattr(budget, k) for k in budget.__dataclass_fields__},
        "popsize": result.popsize,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "swimmer_steps": result.swimmer_steps,
        "wall_s": result.wall_s,
        "swimmers": {k: params.swimmers[k] for k in ("dt_ctrl_tau_eta", "substeps", "sampling")},
    }
    write_csv_atomic(pd.DataFrame(result.curve, columns=list(CURVE_COLUMNS)), output.curve)
    _write_json(doc, output.policy)
    print(
        f"[learn] trained {result.family} policy: {dict(zip(fam.names, result.theta.round(4)))}; "
        f"{result.evaluations} evaluations, {result.swimmer_steps:.3g} swimmer-steps, "
        f"{result.wall_s:.0f} s",
        flush=True,
    )


def _evaluate_local_linear(input, output, params, wildcards, threads):
    import numpy as np
    import pandas as pd

    from turbnav.io.tables import write_csv_atomic
    from turbnav.rl.policies import linear_of_strategy
    from turbnav.rl.train import evaluate_policies, stream, whole_flow_tau_eta

    doc = json.loads(Path(input.policy).read_text())
    (tf,) = _flows([wildcards.flow], [input.store], [input.card])
    policies = {"learned": (np.array(doc["W"]), np.array(doc["b"]))}
    for s in ("surf", "cga"):
        policies[s] = linear_of_strategy(s)
    t = time.perf_counter()
    seed = stream(int(params.study["seed"]), eval_key(wildcards.policy, wildcards.vs, tf.name))
    chi, info = evaluate_policies(
        policies,
        tf,
        v_s=doc["v_s"],
        n_swimmers=int(params.policy["eval_swimmers"]),
        seed=seed,
        duration_tau_eta=whole_flow_tau_eta(tf.flow, tf.card),
        threads=threads,
        **_batch_args(params.swimmers, doc["features"]),
    )
    info["wall_s"] = time.perf_counter() - t
    info.update(
        flow=tf.name,
        split="train" if tf.name in doc["train_flows"] else "test",
        baseline=doc["baseline"],
        features=doc["features"],
    )
    write_csv_atomic(pd.DataFrame(chi), output.chi)
    _write_json(info, output.info)
    means = {k: round(float(v.mean()), 4) for k, v in chi.items()}
    print(
        f"[learn] {tf.name} vs{wildcards.vs}: <chi_z> {means}; {info['wall_s']:.0f} s", flush=True
    )


def _guided_flows(names, stores, cards, targets, optima, speed):
    """:class:`turbnav.rl.switching.GuidedFlow` per flow: its targets at ``speed`` (a config
    speed text or u_rms) and the baseline of its own local runs (as the workflow's guided
    runs take it)."""
    from turbnav.core.units import Speed, Units
    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table
    from turbnav.rl.switching import GuidedFlow
    from turbnav.swim.guided_common import baseline_of

    out = []
    for tf, t, o in zip(_flows(names, stores, cards), targets, optima, strict=True):
        v = Speed.parse(speed, "v_s").in_u_rms(tf.card) if isinstance(speed, str) else speed
        _, _, name, param = baseline_of(read_table(o), v, Units.from_card(tf.card))
        out.append(GuidedFlow(tf.name, tf.flow, tf.card, open_dataset(t), name, param))
    return out


def _single(v):
    """The one path of an input that an input function gives as a list of one."""
    return v if isinstance(v, (str, Path)) else v[0]


def _variant(params) -> tuple[str, dict]:
    name = params.policy.get("variant", "paper")
    return name, dict(params.variants[name])


def _train_guided_switch(input, output, params, wildcards, threads):
    import pandas as pd

    from turbnav.io.tables import write_csv_atomic
    from turbnav.rl.switching import NAMES, START, train_switching_policy
    from turbnav.rl.train import CURVE_COLUMNS, Budget

    pol = params.policy
    b = pol["budget"]
    if b.get("duration_tau_eta") is not None:
        raise ValueError(
            f"config key learning_study.policies.{wildcards.policy}.budget.duration_tau_eta: "
            "null for kind guided_switch (an episode is the targets' whole span)"
        )
    budget = Budget(
        generations=int(b["generations"]),
        popsize=b.get("popsize"),
        sigma0=float(b["sigma0"]),
        n_swimmers=int(b["n_swimmers"]),
    )
    vname, variant = _variant(params)
    flows = _guided_flows(
        params.flows, input.stores, input.cards, input.targets, input.optima, params.speed
    )
    for gf in flows:
        print(f"[learn] {gf.name}: baseline {gf.baseline} {gf.baseline_param:g}", flush=True)
    seed = int(params.study["seed"])
    result = train_switching_policy(
        flows,
        v_s=params.speed,
        variant=variant,
        budget=budget,
        seed=seed,
        checkpoint=Path(output.policy).with_name("checkpoint.pkl"),
        threads=threads,
        **_batch_args(params.swimmers, {}),
    )
    doc = {
        "kind": pol["kind"],
        "policy": wildcards.policy,
        "speed": wildcards.vs,
        "v_s": params.speed,
        "family": result.family,
        "names": list(NAMES),
        "theta": result.theta.tolist(),
        "start": START.tolist(),
        "variant": vname,
        "baseline": {"strategy": "pred", "param": None},
        "baseline_local": {gf.name: [gf.baseline, gf.baseline_param] for gf in flows},
        "train_flows": list(params.flows),
        "seed": seed,
        "budget": {k: getattr(budget, k) for k in budget.__dataclass_fields__},
        "popsize": result.popsize,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "swimmer_steps": result.swimmer_steps,
        "wall_s": result.wall_s,
        "swimmers": _batch_args(params.swimmers, {}),
    }
    write_csv_atomic(pd.DataFrame(result.curve, columns=list(CURVE_COLUMNS)), output.curve)
    _write_json(doc, output.policy)
    print(
        f"[learn] trained switching policy: "
        f"{ {k: round(float(v), 4) for k, v in zip(NAMES, result.theta)} }; "
        f"{result.evaluations} evaluations, {result.swimmer_steps:.3g} swimmer-steps, "
        f"{result.wall_s:.0f} s",
        flush=True,
    )


def _evaluate_guided_switch(input, output, params, wildcards, threads):
    import numpy as np
    import pandas as pd

    from turbnav.io.tables import write_csv_atomic
    from turbnav.rl.switching import evaluate_switching
    from turbnav.rl.train import stream

    doc = json.loads(Path(input.policy).read_text())
    (gf,) = _guided_flows(
        [wildcards.flow],
        [input.store],
        [input.card],
        [_single(input.targets)],
        [_single(input.optimum)],
        doc["v_s"],
    )
    _, variant = _variant(params)
    policies = {"learned": np.array(doc["theta"]), "start": np.array(doc["start"]), "pred": "pred"}
    seed = stream(int(params.study["seed"]), eval_key(wildcards.policy, wildcards.vs, gf.name))
    chi, info = evaluate_switching(
        policies,
        gf,
        v_s=doc["v_s"],
        variant=variant,
        n_swimmers=int(params.policy["eval_swimmers"]),
        seed=seed,
        threads=threads,
        **_batch_args(params.swimmers, {}),
    )
    # the start policy is the rule read off the observation: its largest difference to the
    # kernel's own rule, per swimmer (0 unless two J tie to the last place)
    info["start_minus_pred_max_abs"] = float(np.max(np.abs(chi["start"] - chi["pred"])))
    info.update(
        flow=gf.name,
        split="train" if gf.name in doc["train_flows"] else "test",
        baseline=doc["baseline"],
    )
    write_csv_atomic(pd.DataFrame(chi), output.chi)
    _write_json(info, output.info)
    means = {k: round(float(v.mean()), 4) for k, v in chi.items()}
    print(
        f"[learn] {gf.name} vs{wildcards.vs}: <chi_z> {means}; start - pred max |diff| "
        f"{info['start_minus_pred_max_abs']:.3g}; {info['wall_s']:.0f} s",
        flush=True,
    )


#: policy kind -> (train, evaluate) job bodies
KINDS = {
    "local_linear": (_train_local_linear, _evaluate_local_linear),
    "guided_switch": (_train_guided_switch, _evaluate_guided_switch),
}
#: the kinds that swim guided swimmers: their jobs read the flows' targets and optima
GUIDED_KINDS = ("guided_switch",)


def _kind(params):
    return KINDS[params.policy["kind"]]


def train_job(input, output, params, wildcards, threads, log):
    """Train the policy ``wildcards.policy`` at speed ``wildcards.vs`` on the training flows
    (inputs in the order of ``params.flows``) from the baseline ``input.baseline`` (JSON of
    :func:`turbnav.study.learning.choose_baseline`, rule ``learning_baseline``); writes the
    policy (JSON) and the learning curve."""
    _kind(params)[0](input, output, params, wildcards, threads)


def evaluate_job(input, output, params, wildcards, threads, log):
    """The trained policy and the compared headings on flow ``wildcards.flow`` from the same
    swimmers (the flow's whole stored duration, as the local runs): chi_z per swimmer and the
    evaluation's facts (JSON)."""
    _kind(params)[1](input, output, params, wildcards, threads)
