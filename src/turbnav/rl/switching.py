"""A switching policy for guided navigation: when to intercept, abandon or switch targets,
read off what the predictive controller evaluates, and its training and evaluation on the
guided batch engine (:class:`turbnav.rl.guided_batch.GuidedBatch`).

The paper's predictive rule (Eq. 10; :func:`turbnav.rl.guided_features.paper_action`)
tracks the nearest target whenever it is within ``r_track``, and otherwise intercepts the
valid candidate of the largest ``J`` if that beats ``J_stay``, else swims the baseline. The
:class:`SwitchingLinear` family (:data:`NAMES`, 11 parameters) widens each of its three
choices by a linear term, and contains the rule exactly at :data:`START`:

* *which target*: the candidate of the largest score
  ``s_j = J_j + w_tau tau_j / T + w_dist |R_j| + w_vz vbar_z,j + w_Rz R_z,j`` (ties: the
  nearer, as the rule), among the valid ones;
* *whether to intercept* (not tracking): ``s_j* > J_stay + c_0 + c_tleft t_left``;
* *abandon* (tracking): swim the baseline instead when
  ``a_0 + a_vz vbar_z,0 + a_J J_stay > 0`` (``vbar_z,0``: the tracked, nearest target's
  smoothed vertical velocity);
* *switch* (tracking, not abandoning): intercept the best candidate instead when
  ``s_0 + s_gain (s_j* - J_stay) > 0``.

At :data:`START` (``a_0 = s_0 = -1``, all else 0) the gates never open and every score is
``J_j`` exactly (a zero times a finite number adds exactly 0), so the policy's action is
the rule's read off the observation, bit for bit (which equals the kernel's own choice
except where two ``J`` differ by about one unit in the last place after the division by L,
:func:`turbnav.rl.guided_features.paper_action`). Units as the observation: lengths
(``J``, ``|R|``, ``R_z``) in L, velocities in u_rms, ``tau / T`` and ``t_left`` fractions of
the episode; the parameters are therefore in L, L / u_rms and 1 / L.

Training (:func:`train_switching_policy`): CMA-ES through :func:`turbnav.rl.train.cma_train`,
the loop of the local policies (common random numbers per generation, fresh positions each
generation, the distribution mean as the result, checkpoint and resume), from
:data:`START`; every candidate swims from the same positions against each training flow's
targets over the targets' whole span, each flow with the baseline of its own local runs (as
the workflow's ``pred`` runs). Evaluation (:func:`evaluate_switching`): the learned policy,
the start policy and the kernel's own rule (``pred``) from the same swimmers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from turbnav.rl.batch import _threads
from turbnav.rl.guided_features import (
    CAND_DIM,
    CAND_J,
    CAND_R,
    CAND_TAU,
    CAND_VALID,
    CAND_VBAR,
    HEAD_DIM,
    J_STAY,
    ROLE,
    T_LEFT,
    TRACK,
    TRACKING,
)

__all__ = [
    "NAMES",
    "START",
    "SwitchingLinear",
    "GuidedFlow",
    "switching_actions",
    "swim_switching",
    "train_switching_policy",
    "evaluate_switching",
]

NAMES = (
    "w_tau",  # score: interception time / T
    "w_dist",  # score: distance |R| (L)
    "w_vz",  # score: the target's smoothed vertical velocity (u_rms)
    "w_Rz",  # score: the target's height above the swimmer R_z (L)
    "c_0",  # intercept (not tracking) when the best score beats J_stay + c_0 + ...
    "c_tleft",  # ... + c_tleft t_left
    "a_0",  # abandon the tracked target when a_0 + a_vz vbar_z + a_J J_stay > 0
    "a_vz",
    "a_J",
    "s_0",  # switch from tracking to the best candidate when s_0 + s_gain (s* - J_stay) > 0
    "s_gain",
)
_I = {n: i for i, n in enumerate(NAMES)}
# the first entry of a candidate's separation and smoothed velocity (numba reads ints)
CAND_R0 = CAND_R.start
CAND_VBAR0 = CAND_VBAR.start
#: the paper's predictive rule
# the kernel reads the parameters by position
assert NAMES.index("w_tau") == 0 and NAMES.index("s_gain") == 10 and NAMES.index("a_0") == 6
START = np.zeros(len(NAMES))
START[_I["a_0"]] = -1.0
START[_I["s_0"]] = -1.0


class SwitchingLinear:
    """The family of the module docstring, in the interface of
    :mod:`turbnav.rl.policies` (``name``, ``names``, ``dim``; ``of_strategy("pred")`` the
    start)."""

    name = "switching"
    names = NAMES
    dim = len(NAMES)

    @staticmethod
    def of_strategy(name: str) -> np.ndarray:
        if name != "pred":
            raise ValueError(f"the switching family contains 'pred' only, not {name!r}")
        return START.copy()


def switching_actions(theta, obs, K: int, T_tau_eta: float, threads=None) -> np.ndarray:
    """Actions ``(N,)`` (int64; :mod:`turbnav.rl.guided_features`) of the policy ``theta``
    (``(dim,)``, or ``(N, dim)``: one row per swimmer) on observations ``(N, obs_dim(K))``;
    ``T_tau_eta`` the episode's duration in tau_eta (the scale of ``tau``). One numba call
    over the swimmers (``threads``: numba threads, None for numba's setting)."""
    obs = np.ascontiguousarray(obs, dtype=np.float64)
    n = obs.shape[0]
    th = np.ascontiguousarray(np.broadcast_to(np.asarray(theta, dtype=np.float64), (n, len(NAMES))))
    out = np.empty(n, dtype=np.int64)
    with _threads(threads):
        _actions_kernel(th, obs, int(K), float(T_tau_eta), out)
    return out


@njit(parallel=True, cache=True, nogil=True)
def _actions_kernel(th, obs, K, T, out):
    """The family's choice per swimmer (module docstring); ``th (N, 11)`` in :data:`NAMES`
    order. A candidate's slot ``j`` starts at ``HEAD_DIM + CAND_DIM j``; the first of equal
    scores (the nearer) wins, as in the rule."""
    base = K + 1
    for i in prange(obs.shape[0]):
        o = obs[i]
        t = th[i]
        if o[ROLE] != 0.0:
            out[i] = base
            continue
        best = -1
        s_best = -np.inf
        for j in range(K):
            c0 = HEAD_DIM + CAND_DIM * j
            if o[c0 + CAND_VALID] != 1.0:
                continue
            rx = o[c0 + CAND_R0]
            ry = o[c0 + CAND_R0 + 1]
            rz = o[c0 + CAND_R0 + 2]
            s = (
                o[c0 + CAND_J]
                + t[0] * (o[c0 + CAND_TAU] / T)
                + t[1] * math.sqrt(rx * rx + ry * ry + rz * rz)
                + t[2] * o[c0 + CAND_VBAR0 + 2]
                + t[3] * rz
            )
            if s > s_best:
                best = j
                s_best = s
        j_stay = o[J_STAY]
        if o[TRACKING] == 1.0:
            vz0 = o[HEAD_DIM + CAND_VBAR0 + 2]
            if t[6] + t[7] * vz0 + t[8] * j_stay > 0.0:
                out[i] = base
            elif best >= 0 and t[9] + t[10] * (s_best - j_stay) > 0.0:
                out[i] = 1 + best
            else:
                out[i] = TRACK
        elif best >= 0 and s_best > j_stay + t[4] + t[5] * o[T_LEFT]:
            out[i] = 1 + best
        else:
            out[i] = base


@dataclass(frozen=True)
class GuidedFlow:
    """A flow to train or evaluate a switching policy on: name (part of the seed streams),
    flow, card, the targets of the speed (a targets dataset or
    :class:`turbnav.swim.guidance.TargetPaths`) and the baseline local strategy of its
    guided swimmers (name, parameter in its paper unit: the flow's ``optimum.csv``)."""

    name: str
    flow: object
    card: dict
    targets: object
    baseline: str
    baseline_param: float


def _batch(gf: GuidedFlow, n: int, v_s, variant, threads, batch_kw):
    from turbnav.rl.guided_batch import GuidedBatch

    return GuidedBatch(
        gf.flow,
        gf.card,
        n_swimmers=n,
        targets=gf.targets,
        threads=threads,
        v_s=v_s,
        variant=variant,
        baseline=gf.baseline,
        baseline_param=gf.baseline_param,
        **batch_kw,
    )


def swim_switching(batch, policies, positions) -> np.ndarray:
    """chi_z ``(P, n)`` of ``P`` policies on a batch of ``P n`` swimmers (``P`` blocks of
    ``n``), each block from the same ``positions (3, n)`` (simulation units); a policy is a
    parameter vector of :class:`SwitchingLinear` or the string ``"pred"`` (the kernel's own
    rule, ``batch.paper_action``)."""
    P = len(policies)
    n = positions.shape[1]
    if batch.n != P * n:
        raise ValueError(f"the batch has {batch.n} swimmers, not {P} x {n}")
    rows = np.zeros((P * n, len(NAMES)))
    kernel = np.zeros(P * n, dtype=bool)
    for p, pol in enumerate(policies):
        if isinstance(pol, str):
            if pol != "pred":
                raise ValueError(f"policy {pol!r}: a parameter vector or 'pred'")
            kernel[p * n : (p + 1) * n] = True
        else:
            rows[p * n : (p + 1) * n] = np.asarray(pol, dtype=np.float64)
    T_tau = batch.setup.T / batch.setup.units.tau_eta
    obs = batch.reset(positions=np.tile(positions, (1, P)))
    done = batch.n_steps == 0
    while not done:
        a = switching_actions(rows, obs, batch.K, T_tau, threads=batch.threads)
        if kernel.any():
            a = np.where(kernel, batch.paper_action, a)
        obs, _, done = batch.step(a)
    return batch.chi_z().reshape(P, n)


def train_switching_policy(
    flows,
    *,
    v_s,
    variant: dict,
    budget,
    seed: int,
    checkpoint=None,
    threads=None,
    log=print,
    stop_after: int | None = None,
    **batch_kw,
):
    """Train a :class:`SwitchingLinear` policy from :data:`START` on ``flows``
    (:class:`GuidedFlow` list) with CMA-ES (:func:`turbnav.rl.train.cma_train`); ``v_s`` in
    u_rms, ``variant`` a ``guided.variants`` entry, ``budget`` a
    :class:`turbnav.rl.train.Budget` (its ``duration_tau_eta`` is ignored: an episode is
    the targets' whole span), ``batch_kw`` the other :class:`GuidedBatch` arguments
    (``dt_ctrl_tau_eta``, ``substeps``, ``sampling``). Returns a
    :class:`turbnav.rl.train.TrainResult` (``W``, ``b`` empty)."""
    from turbnav.rl.train import TrainResult, cma_train, fingerprint, stream
    from turbnav.swim.runsetup import initial_positions

    flows = list(flows)
    if not flows:
        raise ValueError("train_switching_policy: at least one training flow")
    n = int(budget.n_swimmers)
    batches: dict = {}

    def objective(cands, g):
        P = len(cands)
        chi, steps = [], 0
        for gf in flows:
            b = batches.get((gf.name, P))
            if b is None:
                b = batches[(gf.name, P)] = _batch(gf, P * n, v_s, variant, threads, batch_kw)
            rng = np.random.default_rng(stream(seed, f"train/g{g}/{gf.name}"))
            pos = initial_positions(n, b.setup.box_size, rng)
            chi.append(swim_switching(b, list(cands), pos))
            steps += P * n * b.n_steps * b.setup.substeps
        return np.stack(chi), steps

    fp = fingerprint(
        kind="switching",
        flows=[(gf.name, gf.baseline, gf.baseline_param) for gf in flows],
        v_s=v_s,
        variant=variant,
        budget=budget,
        seed=seed,
        x0=START,
        batch=batch_kw,
    )
    theta, state, popsize = cma_train(
        objective,
        start=START,
        reference=START,
        budget=budget,
        seed=seed,
        fp=fp,
        checkpoint=checkpoint,
        log=log,
        stop_after=stop_after,
    )
    return TrainResult(
        family=SwitchingLinear.name,
        theta=theta,
        W=np.zeros((0,)),
        b=np.zeros((0,)),
        curve=list(state["rows"]),
        evaluations=int(state["evaluations"]),
        swimmer_steps=int(state["swimmer_steps"]),
        wall_s=float(state["wall_s"]),
        generations=int(state["generation"]),
        popsize=popsize,
    )


def evaluate_switching(
    policies: dict, gf: GuidedFlow, *, v_s, variant, n_swimmers, seed, threads=None, **batch_kw
):
    """chi_z per swimmer of each policy of ``policies`` (name -> parameter vector or
    ``"pred"``) on ``gf`` from the same ``n_swimmers`` initial positions (drawn from
    ``seed``) over the targets' whole span; returns ``(name -> chi (n,), info)``."""
    from turbnav.swim.runsetup import initial_positions

    names = list(policies)
    n = int(n_swimmers)
    t = time.perf_counter()
    b = _batch(gf, len(names) * n, v_s, variant, threads, batch_kw)
    pos = initial_positions(n, b.setup.box_size, np.random.default_rng(seed))
    chi = swim_switching(b, [policies[k] for k in names], pos)
    s = b.setup
    info = {
        "t_start": float(b.t_start),
        "n_steps": int(s.n_steps),
        "substeps": int(s.substeps),
        "duration_tau_eta": float(s.T / s.units.tau_eta),
        "swimmer_steps": int(len(names) * n * s.n_steps * s.substeps),
        "baseline_local": {"strategy": gf.baseline, "param": gf.baseline_param},
        "wall_s": time.perf_counter() - t,
    }
    return {k: chi[i] for i, k in enumerate(names)}, info
