"""The switching policy of guided navigation (turbnav.rl.switching): its start is the
paper's predictive rule (on observations, and as a swum run: the workflow's pred run bit for
bit), the family against a per-swimmer loop of its formulas, its gates, and a training that
is reproducible and resumes from its checkpoint."""

import math

import numpy as np
import pandas as pd
import pytest

cma = pytest.importorskip("cma")

from turbnav.flows.analytic import random_modes  # noqa: E402
from turbnav.flows.fields import ModeFlow  # noqa: E402
from turbnav.rl.default_flow import mode_flow_card  # noqa: E402
from turbnav.rl.guided_batch import GuidedBatch  # noqa: E402
from turbnav.rl.guided_features import (  # noqa: E402
    CAND_DIM,
    HEAD_DIM,
    J_STAY,
    ROLE,
    T_LEFT,
    TRACKING,
    obs_dim,
    paper_action,
)
from turbnav.rl.switching import (  # noqa: E402
    NAMES,
    START,
    GuidedFlow,
    swim_switching,
    switching_actions,
    train_switching_policy,
)
from turbnav.rl.train import Budget  # noqa: E402
from turbnav.study.targets import build_target_population  # noqa: E402
from turbnav.swim.guided_runs import GuidedRunSpec, run_guided  # noqa: E402
from turbnav.swim.runs import RunSpec, run_ensemble  # noqa: E402
from turbnav.swim.runsetup import initial_positions, run_seed  # noqa: E402

L = 2 * np.pi
MODES = random_modes(24, 3, seed=3, amplitude=1.0, omega=1.0)
CARD = mode_flow_card(MODES, L)
VARIANT = dict(
    r_track_L=0.15,
    image_dz_L_box=0.3,
    aim_margin_L=0.1,
    smoothing_tau_eta=1.0,
    n_candidates=8,
    heading="reaim",
)
RUN = dict(dt_ctrl_tau_eta=0.25, substeps=3, duration_tau_eta=10.0)  # 40 control intervals
V_S = 1.0
TAU_S = 1.0
OPTIMUM = pd.DataFrame(
    {"strategy": ["surf"], "v_s": [V_S], "param_opt": [TAU_S], "baseline": [True]}
)
IDX = {n: i for i, n in enumerate(NAMES)}


def _synthetic_obs(n, K, rng):
    """Observations with every case of the rule: tracking or not, swarm targets, invalid
    candidates, no valid candidate, equal J (ties go to the nearer), J equal to J_stay."""
    obs = rng.normal(size=(n, obs_dim(K)))
    c = obs[:, HEAD_DIM:].reshape(n, K, CAND_DIM)
    c[..., 7] = np.round(rng.normal(size=(n, K)), 1)  # J on a coarse grid: many ties
    c[..., 8] = (rng.random((n, K)) < 0.7).astype(float)
    c[: n // 10, :, 8] = 0.0  # no valid candidate
    c[..., 6] = np.abs(c[..., 6]) * 5  # tau (tau_eta)
    obs[:, J_STAY] = np.round(rng.normal(size=n), 1)
    obs[:, TRACKING] = (rng.random(n) < 0.3).astype(float)
    obs[:, ROLE] = (rng.random(n) < 0.1).astype(float)
    obs[:, T_LEFT] = rng.random(n)
    return obs


def _loop_actions(theta, obs, K, T):
    """The family's formulas swimmer by swimmer (module docstring of turbnav.rl.switching)."""
    out = np.empty(len(obs), dtype=np.int64)
    for i, o in enumerate(obs):
        th = theta[i] if theta.ndim == 2 else theta
        if o[ROLE] != 0.0:
            out[i] = K + 1
            continue
        best, s_best = -1, -math.inf
        for j in range(K):
            c = o[HEAD_DIM + CAND_DIM * j : HEAD_DIM + CAND_DIM * (j + 1)]
            if c[8] != 1.0:
                continue
            s = (
                c[7]
                + th[IDX["w_tau"]] * c[6] / T
                + th[IDX["w_dist"]] * math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2)
                + th[IDX["w_vz"]] * c[5]
                + th[IDX["w_Rz"]] * c[2]
            )
            if s > s_best:
                best, s_best = j, s
        js = o[J_STAY]
        if o[TRACKING] == 1.0:
            vz0 = o[HEAD_DIM + 5]
            if th[IDX["a_0"]] + th[IDX["a_vz"]] * vz0 + th[IDX["a_J"]] * js > 0:
                out[i] = K + 1
            elif best >= 0 and th[IDX["s_0"]] + th[IDX["s_gain"]] * (s_best - js) > 0:
                out[i] = 1 + best
            else:
                out[i] = 0
        elif best >= 0 and s_best > js + th[IDX["c_0"]] + th[IDX["c_tleft"]] * o[T_LEFT]:
            out[i] = 1 + best
        else:
            out[i] = K + 1
    return out


def test_start_is_the_paper_rule_and_the_family_its_formulas():
    rng = np.random.default_rng(0)
    K, T = 6, 30.0
    obs = _synthetic_obs(2000, K, rng)
    a0 = switching_actions(START, obs, K, T)
    np.testing.assert_array_equal(a0, paper_action(obs, K))
    np.testing.assert_array_equal(a0, _loop_actions(START, obs, K, T))
    # every branch of the rule occurs
    assert {0, K + 1} <= set(a0) and np.any((a0 >= 1) & (a0 <= K))
    # random parameters, one row per swimmer, against the loop
    theta = START + rng.normal(scale=0.7, size=(len(obs), len(NAMES)))
    a = switching_actions(theta, obs, K, T)
    np.testing.assert_array_equal(a, _loop_actions(theta, obs, K, T))
    assert np.mean(a != a0) > 0.2  # the parameters change the choice


def test_gates_abandon_and_switch():
    rng = np.random.default_rng(1)
    K, T = 5, 10.0
    obs = _synthetic_obs(500, K, rng)
    tracking = (obs[:, TRACKING] == 1.0) & (obs[:, ROLE] == 0.0)
    abandon = START.copy()
    abandon[IDX["a_0"]] = 1.0  # always abandon the tracked target
    a = switching_actions(abandon, obs, K, T)
    assert np.all(a[tracking] == K + 1)
    np.testing.assert_array_equal(a[~tracking], paper_action(obs, K)[~tracking])
    switch = START.copy()
    switch[IDX["s_0"]] = 0.0
    switch[IDX["s_gain"]] = 1.0  # switch whenever a candidate beats J_stay
    a = switching_actions(switch, obs, K, T)
    c = obs[:, HEAD_DIM:].reshape(len(obs), K, CAND_DIM)
    J = np.where(c[..., 8] == 1.0, c[..., 7], -np.inf)
    better = tracking & (J.max(axis=1) > obs[:, J_STAY])
    np.testing.assert_array_equal(a[better], 1 + np.argmax(J[better], axis=1))
    assert np.all(a[tracking & ~better] == 0)


@pytest.fixture(scope="module")
def mode_setup():
    flow = ModeFlow(MODES, L)
    spec = RunSpec("surf", V_S, param=TAU_S, n_swimmers=300, seed=2, **RUN)
    targets = build_target_population([run_ensemble(flow, CARD, spec, progress=False)], 150)
    return flow, targets


def test_start_policy_swims_the_workflows_pred_run(mode_setup):
    """The start vector and the kernel's own rule, each a block of one batch from the pred
    run's initial positions, give its chi_z bit for bit (all three modes occur there)."""
    flow, targets = mode_setup
    spec = GuidedRunSpec(
        "pred", V_S, variant="t", variant_params=VARIANT, n_swimmers=60, seed=4, **RUN
    )
    ds = run_guided(flow, CARD, spec, targets, OPTIMUM, progress=False)
    assert {0, 1, 2} <= set(np.unique(ds["mode"].values))
    pos0 = initial_positions(spec.n_swimmers, L, run_seed(spec.seed, spec.seed_key()))
    batch = GuidedBatch(
        flow,
        CARD,
        n_swimmers=2 * spec.n_swimmers,
        targets=targets,
        v_s=V_S,
        variant=VARIANT,
        baseline="surf",
        baseline_param=TAU_S,
        **RUN,
    )
    chi = swim_switching(batch, [START, "pred"], pos0)
    np.testing.assert_array_equal(chi[0], ds.chi_z.values)
    np.testing.assert_array_equal(chi[1], ds.chi_z.values)
    # a policy that abandons every tracked target swims otherwise
    abandon = START.copy()
    abandon[IDX["a_0"]] = 1.0
    chi2 = swim_switching(batch, [abandon, "pred"], pos0)
    assert not np.array_equal(chi2[0], chi2[1])
    np.testing.assert_array_equal(chi2[1], ds.chi_z.values)


def _train(mode_setup, seed, checkpoint=None, stop_after=None):
    flow, targets = mode_setup
    gf = [GuidedFlow("m", flow, CARD, targets, "surf", TAU_S)]
    return train_switching_policy(
        gf,
        v_s=V_S,
        variant=VARIANT,
        budget=Budget(generations=2, popsize=4, sigma0=0.3, n_swimmers=8),
        seed=seed,
        checkpoint=checkpoint,
        stop_after=stop_after,
        log=None,
        dt_ctrl_tau_eta=RUN["dt_ctrl_tau_eta"],
        substeps=RUN["substeps"],
    )


def test_switching_training_is_reproducible_and_resumes(mode_setup, tmp_path):
    a = _train(mode_setup, 3)
    ck = tmp_path / "ck.pkl"
    r1 = _train(mode_setup, 3, checkpoint=ck, stop_after=1)
    assert r1.generations == 1 and ck.exists()
    r2 = _train(mode_setup, 3, checkpoint=ck)
    np.testing.assert_array_equal(r2.theta, a.theta)
    drop = lambda res: [{k: v for k, v in r.items() if k != "wall_s"} for r in res.curve]  # noqa: E731
    assert drop(r2) == drop(a)
    assert not np.array_equal(a.theta, START)
    # 2 generations x (4 + centre + start) x 8 swimmers x 40 intervals x 3 substeps
    assert a.swimmer_steps == 2 * 6 * 8 * 40 * 3 and a.evaluations == 2 * 6
    # the curve's reference row is the pred rule's mean chi_z on the generation's swimmers
    # (stream (seed, train/g0/<flow>)), swum here on a batch of its own
    from turbnav.rl.train import stream

    flow, targets = mode_setup
    pos = initial_positions(8, L, np.random.default_rng(stream(3, "train/g0/m")))
    batch = GuidedBatch(
        flow,
        CARD,
        n_swimmers=8,
        targets=targets,
        v_s=V_S,
        variant=VARIANT,
        baseline="surf",
        baseline_param=TAU_S,
        **RUN,
    )
    pred = swim_switching(batch, ["pred"], pos)[0].mean()
    assert a.curve[0]["reference"] == pytest.approx(pred, rel=0, abs=1e-15)


def test_switching_study_jobs_end_to_end(tmp_path):
    """train -> evaluate (a training and a held-out flow) -> tables for kind guided_switch,
    on 16^3 stores with targets from their own baseline runs, through the functions the
    workflow's scripts call: the pred column is the workflow's pred run from the same
    swimmers, the start column equals it."""
    import json
    from types import SimpleNamespace as ns

    from turbnav.flows.analytic import sample_on_grid
    from turbnav.flows.store import FlowStoreWriter
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.io.results import write_dataset_atomic
    from turbnav.pipeline.learning_job import evaluate_job, train_job
    from turbnav.study.learning import learning_tables

    times = np.arange(22) * 0.2
    frames = sample_on_grid(MODES, 16, times, L)
    names = ["fa", "fb"]
    files = {}
    for n in names:
        d = tmp_path / n
        with FlowStoreWriter(
            d / "store.zarr", n=16, box_size=L, viscosity=0.01, source="t", provenance={}
        ) as w:
            for i, t in enumerate(times):
                w.write_frame(i, float(t), frames[i])
        (d / "card.json").write_text(json.dumps(CARD))
        OPTIMUM.to_csv(d / "optimum.csv", index=False)
        spec = RunSpec("surf", V_S, param=TAU_S, n_swimmers=60, seed=2, **RUN)
        run = run_ensemble(StoreFlow(str(d / "store.zarr")), CARD, spec, progress=False)
        write_dataset_atomic(build_target_population([run], 30), d / "targets.zarr")
        files[n] = {
            k: str(d / f)
            for k, f in [
                ("store", "store.zarr"),
                ("card", "card.json"),
                ("targets", "targets.zarr"),
                ("optimum", "optimum.csv"),
            ]
        }
    study = {"seed": 1, "train_flows": ["fa"], "test_flows": ["fb"]}
    policy = {
        "kind": "guided_switch",
        "variant": "t",
        "eval_swimmers": 6,
        "budget": {"generations": 2, "popsize": 4, "sigma0": 0.2, "n_swimmers": 5},
    }
    swimmers = {"dt_ctrl_tau_eta": RUN["dt_ctrl_tau_eta"], "substeps": 3, "sampling": "every_step"}
    variants = {"t": VARIANT}
    out = tmp_path / "out"
    fa = files["fa"]
    train_job(
        ns(
            stores=[fa["store"]],
            cards=[fa["card"]],
            baseline=[],
            targets=[fa["targets"]],
            optima=[fa["optimum"]],
        ),
        ns(policy=out / "policy.json", curve=out / "curve.csv"),
        ns(
            study=study,
            policy=policy,
            flows=["fa"],
            speed="1 u_rms",
            swimmers=swimmers,
            variants=variants,
        ),
        ns(policy="switch", vs="1"),
        1,
        None,
    )
    doc = json.loads((out / "policy.json").read_text())
    assert doc["baseline"]["strategy"] == "pred" and doc["names"] == list(NAMES)
    assert doc["baseline_local"] == {"fa": ["surf", TAU_S]} and doc["evaluations"] == 2 * 6
    assert pd.read_csv(out / "curve.csv")["generation"].tolist() == [1, 2]
    keys, chis, infos = [], [], []
    for n in names:
        e = out / "eval" / n
        f = files[n]
        evaluate_job(
            ns(
                store=f["store"],
                card=f["card"],
                policy=out / "policy.json",
                targets=[f["targets"]],
                optimum=[f["optimum"]],
            ),
            ns(chi=e / "chi.csv", info=e / "eval.json"),
            ns(study=study, policy=policy, swimmers=swimmers, variants=variants),
            ns(policy="switch", vs="1", flow=n),
            1,
            None,
        )
        keys.append(("switch", "1", n))
        chis.append(e / "chi.csv")
        infos.append(e / "eval.json")
        chi = pd.read_csv(e / "chi.csv")
        assert list(chi.columns) == ["learned", "start", "pred"] and len(chi) == 6
        np.testing.assert_array_equal(chi["start"], chi["pred"])
        assert json.loads((e / "eval.json").read_text())["start_minus_pred_max_abs"] == 0.0
    flows, table = learning_tables(keys, [out / "policy.json"] * 2, chis, infos)
    assert list(flows["split"]) == ["train", "test"] and list(flows["baseline"]) == ["pred"] * 2
    assert table.loc[1, "diff_mean"] == pytest.approx(
        (pd.read_csv(chis[1])["learned"] - pd.read_csv(chis[1])["pred"]).mean(), rel=1e-12
    )
