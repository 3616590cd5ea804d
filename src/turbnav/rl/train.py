"""Training local policies with CMA-ES on the batch engine, and evaluating them beside the
built-in headings from the same swimmers.

Learning rule: CMA-ES (package ``cma``, optional extra ``[rl]``) over the parameters of a
policy family (:mod:`turbnav.rl.policies`), started at a given policy (the study starts at
the better of surfing and CGA, so the first generation is centred on the baseline). The
objective of a candidate is the mean over the training flows of its mean ``chi_z`` (paper
Eq. 5) over ``n_swimmers`` swimmers per flow, a whole episode swum in the kernel
(:func:`turbnav.rl.batch.evaluate_linear_policy`).

Common random numbers: in one generation every candidate swims from the same initial
positions and start time on each flow (one batch of ``P n_swimmers`` swimmers), so the
ranking of the candidates, which is all CMA-ES uses, compares policies and not swimmer
samples. The positions are drawn afresh each generation (stream ``(seed, "train/g<k>/<flow>")``):
a fixed sample would be a deterministic objective, but hundreds of candidates selected on
one sample fit its idiosyncrasies (the winner's curse), while fresh samples make the
distribution mean follow the expected objective. The result is therefore the distribution
mean after the last generation, not the best candidate seen (whose score is biased upward
by the selection).

Each generation also swims the current distribution mean (``centre``) and the starting
policy (``reference``) from the same swimmers, so the learning curve has an unbiased value
of the policy being learned and its paired difference to the start.

Reproducible: the same flows, arguments and seed give the same policy bit for bit (the
kernels do not reduce across swimmers, so the thread count does not matter; CMA-ES draws
from NumPy's global generator, whose state this module saves and restores around every call).
Resumable: with ``checkpoint``, the state after each generation (the CMA-ES object, the
generator state, the curve) is written atomically, and a call with the same arguments
continues from it; the live run also continues from the pickled state, so an interrupted
and resumed run equals an uninterrupted one.

Units: config units as :class:`turbnav.rl.batch.LocalBatch` takes them (``v_s`` in u_rms,
durations in tau_eta, ``tau_surf_tau_eta``, ``theta_c_deg`` for the features).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from turbnav.io.atomic import atomic_path
from turbnav.rl.batch import LocalBatch, evaluate_linear_policy
from turbnav.rl.episodes import draw_start
from turbnav.rl.policies import family as policy_family

__all__ = [
    "Budget",
    "TrainingFlow",
    "TrainResult",
    "stream",
    "fingerprint",
    "cma_train",
    "train_local_policy",
    "evaluate_policies",
    "whole_flow_tau_eta",
    "CURVE_COLUMNS",
]

#: columns of the learning curve (one row per generation)
CURVE_COLUMNS = (
    "generation",
    "best",
    "pop_mean",
    "pop_sd",
    "centre",
    "reference",
    "centre_minus_reference",
    "se_paired",
    "sigma",
    "evaluations",
    "swimmer_steps",
    "wall_s",
)


@dataclass(frozen=True)
class Budget:
    """A training budget: ``generations`` of ``popsize`` candidates (None: CMA-ES's default
    ``4 + floor(3 ln dim)``), initial step ``sigma0`` (parameter units), ``n_swimmers`` per
    candidate and training flow, the training episode ``duration_tau_eta`` (None: the
    paper's, :mod:`turbnav.rl.episodes`)."""

    generations: int
    popsize: int | None = None
    sigma0: float = 0.3
    n_swimmers: int = 500
    duration_tau_eta: float | None = None

    def __post_init__(self):
        if int(self.generations) != self.generations or self.generations < 1:
            raise ValueError(f"generations must be an integer >= 1, got {self.generations!r}")
        if self.popsize is not None and (int(self.popsize) != self.popsize or self.popsize < 2):
            raise ValueError(f"popsize must be an integer >= 2 or None, got {self.popsize!r}")
        if not (math.isfinite(self.sigma0) and self.sigma0 > 0):
            raise ValueError(f"sigma0 must be positive, got {self.sigma0!r}")
        if int(self.n_swimmers) != self.n_swimmers or self.n_swimmers < 1:
            raise ValueError(f"n_swimmers must be an integer >= 1, got {self.n_swimmers!r}")


@dataclass(frozen=True)
class TrainingFlow:
    """A flow to train or evaluate on: its name (part of the seed streams), the flow and its
    card."""

    name: str
    flow: object
    card: dict


@dataclass
class TrainResult:
    """The trained policy (``theta`` of ``family``, and its ``W``, ``b``), the learning curve
    (rows with :data:`CURVE_COLUMNS`), the cost: ``evaluations`` (policy episodes on one
    flow of ``n_swimmers`` swimmers, centre and reference included), ``swimmer_steps``
    (integration steps summed over swimmers), ``wall_s`` (over every call, resumed ones
    included), and ``generations`` done."""

    family: str
    theta: np.ndarray
    W: np.ndarray
    b: np.ndarray
    curve: list = field(default_factory=list)
    evaluations: int = 0
    swimmer_steps: int = 0
    wall_s: float = 0.0
    generations: int = 0
    popsize: int = 0


def _hms(s: float) -> str:
    m, sec = divmod(int(round(s)), 60)
    return f"{m}m{sec:02d}s" if m else f"{sec}s"


def stream(seed: int, key: str) -> np.random.SeedSequence:
    """The seed stream ``(seed, crc32(key))``: one per generation and flow, or per evaluation."""
    return np.random.SeedSequence([int(seed), zlib.crc32(key.encode())])


def _cma():
    try:
        import cma
    except ImportError as e:  # pragma: no cover - the optional extra
        raise ImportError(
            "training needs the optional extra [rl] (pip install 'turbnav[rl]': cma)"
        ) from e
    return cma


def fingerprint(**kw) -> str:
    """A short digest of a training's arguments (its checkpoint is resumed only by a call
    with the same digest)."""

    def conv(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, Budget):
            return asdict(v)
        return v

    text = json.dumps({k: conv(v) for k, v in kw.items()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def train_local_policy(
    flows,
    *,
    v_s,
    budget: Budget,
    seed: int,
    family: str = "symmetric",
    x0="surf",
    reference=None,
    checkpoint=None,
    threads=None,
    log=print,
    stop_after: int | None = None,
    **batch,
) -> TrainResult:
    """Train a policy of ``family`` on ``flows`` (:class:`TrainingFlow` list) with CMA-ES
    (module docstring).

    ``family``: a name of :data:`turbnav.rl.policies.FAMILIES` or a family object (``name``,
    ``names``, ``dim``, ``linear(theta) -> (W, b)``, ``of_strategy(name) -> theta``).
    ``x0``: the starting parameters, or a strategy name (``surf``, ``cga``, ``up``) whose
    heading the family contains; ``reference``: the parameters swum beside the centre every
    generation (default ``x0``). ``batch``: the other :class:`turbnav.rl.batch.LocalBatch`
    arguments (``dt_ctrl_tau_eta``, ``substeps``, ``sampling``, ``tau_surf_tau_eta``,
    ``theta_c_deg``). ``checkpoint``: a file for the state after each generation (resumed
    when it holds a run of the same arguments; replaced otherwise). ``stop_after``: return
    after this many generations of this call (the state stays in the checkpoint), for
    tests of the resume. ``log``: a callable for the per-generation progress line (None:
    silent).
    """
    _cma()  # without the extra, fail before any set-up
    fam = policy_family(family) if isinstance(family, str) else family
    flows = list(flows)
    if not flows:
        raise ValueError("train_local_policy: at least one training flow")
    start = fam.of_strategy(x0) if isinstance(x0, str) else np.asarray(x0, dtype=np.float64)
    ref = (
        start
        if reference is None
        else (
            fam.of_strategy(reference)
            if isinstance(reference, str)
            else np.asarray(reference, float)
        )
    )
    fam.linear(start), fam.linear(ref)  # shape checks
    n = int(budget.n_swimmers)
    setups = {
        tf.name: LocalBatch(
            tf.flow,
            tf.card,
            n_swimmers=1,
            v_s=v_s,
            duration_tau_eta=budget.duration_tau_eta,
            **batch,
        ).setup
        for tf in flows
    }
    fp = fingerprint(
        flows=[tf.name for tf in flows],
        v_s=v_s,
        budget=budget,
        seed=seed,
        family=fam.name,
        x0=start,
        reference=ref,
        batch=batch,
    )

    def objective(cands, g):
        Ws, bs = zip(*(fam.linear(x) for x in cands))
        Ws, bs = np.stack(Ws), np.stack(bs)
        chi = []
        steps = 0
        for tf in flows:
            c = evaluate_linear_policy(
                Ws,
                bs,
                tf.flow,
                tf.card,
                n_swimmers=n,
                seed=stream(seed, f"train/g{g}/{tf.name}"),
                threads=threads,
                v_s=v_s,
                duration_tau_eta=budget.duration_tau_eta,
                **batch,
            )
            chi.append(c)
            s = setups[tf.name]
            steps += len(cands) * n * s.n_steps * s.substeps
        return np.stack(chi), steps

    theta, state, popsize = cma_train(
        objective,
        start=start,
        reference=ref,
        budget=budget,
        seed=seed,
        fp=fp,
        checkpoint=checkpoint,
        log=log,
        stop_after=stop_after,
    )
    W, b = fam.linear(theta)
    return TrainResult(
        family=fam.name,
        theta=theta,
        W=W,
        b=b,
        curve=list(state["rows"]),
        evaluations=int(state["evaluations"]),
        swimmer_steps=int(state["swimmer_steps"]),
        wall_s=float(state["wall_s"]),
        generations=int(state["generation"]),
        popsize=popsize,
    )


def cma_train(
    objective,
    *,
    start,
    reference,
    budget: Budget,
    seed: int,
    fp: str,
    checkpoint=None,
    log=print,
    stop_after: int | None = None,
):
    """The CMA-ES loop of every policy kind (module docstring): per generation
    ``objective(cands, g)`` swims ``cands`` (the ``popsize`` candidates asked, then the
    distribution mean and ``reference``, parameter vectors) from the same swimmers and
    returns ``(chi (flows, len(cands), n_swimmers), swimmer_steps)``; the objective of a
    candidate is its mean chi_z over swimmers and flows (maximised). ``fp``: the digest of
    the training's arguments (:func:`fingerprint`), under which ``checkpoint`` is resumed.
    Returns ``(theta, state, popsize)``: the distribution mean after the last generation,
    the state (``rows`` of the learning curve, ``evaluations``, ``swimmer_steps``,
    ``wall_s``, ``generation``) and the population size."""
    cma = _cma()
    start = np.asarray(start, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    n = int(budget.n_swimmers)
    state = _load(checkpoint, fp, log)
    if state is None:
        saved = np.random.get_state()
        opts = {
            "seed": int(stream(seed, "cma").generate_state(1)[0]) % (2**31 - 2) + 1,
            "verbose": -9,
            "CMA_diagonal": False,
        }
        if budget.popsize is not None:
            opts["popsize"] = int(budget.popsize)
        es = cma.CMAEvolutionStrategy(start, float(budget.sigma0), opts)
        state = {
            "fingerprint": fp,
            "es": pickle.dumps(es),
            "np_state": np.random.get_state(),
            "rows": [],
            "generation": 0,
            "evaluations": 0,
            "swimmer_steps": 0,
            "wall_s": 0.0,
        }
        np.random.set_state(saved)
    es = pickle.loads(state["es"])
    popsize = int(es.popsize)
    G = int(budget.generations)
    done_here = 0
    t_call = time.perf_counter()
    wall0 = float(state["wall_s"])
    while state["generation"] < G and (stop_after is None or done_here < stop_after):
        g = state["generation"]
        t_gen = time.perf_counter()
        saved = np.random.get_state()
        np.random.set_state(state["np_state"])
        X = [np.asarray(x, dtype=np.float64) for x in es.ask()]
        cands = X + [np.asarray(es.mean, dtype=np.float64), ref]
        chi, steps = objective(cands, g)  # (flows, policies, swimmers)
        n_flows = chi.shape[0]
        f = chi.mean(axis=2).mean(axis=0)  # objective per policy
        es.tell(X, [-float(v) for v in f[:popsize]])  # cma minimises
        state["np_state"] = np.random.get_state()
        np.random.set_state(saved)
        blob = pickle.dumps(es)
        es = pickle.loads(blob)  # the live run continues from what a resume would load
        d = chi[:, -2, :] - chi[:, -1, :]  # centre - reference, paired per swimmer
        se = math.sqrt(float(np.sum(d.var(axis=1, ddof=1) / n))) / n_flows if n > 1 else math.nan
        state["evaluations"] += len(cands) * n_flows
        state["swimmer_steps"] += steps
        state["generation"] = g + 1
        state["wall_s"] = wall0 + (time.perf_counter() - t_call)
        row = {
            "generation": g + 1,
            "best": float(f[:popsize].max()),
            "pop_mean": float(f[:popsize].mean()),
            "pop_sd": float(f[:popsize].std(ddof=1)),
            "centre": float(f[-2]),
            "reference": float(f[-1]),
            "centre_minus_reference": float(f[-2] - f[-1]),
            "se_paired": se,
            "sigma": float(es.sigma),
            "evaluations": int(state["evaluations"]),
            "swimmer_steps": int(state["swimmer_steps"]),
            "wall_s": float(state["wall_s"]),
        }
        state["rows"].append(row)
        state["es"] = blob
        _save(checkpoint, state)
        done_here += 1
        if log is not None:
            dt = time.perf_counter() - t_gen
            log(
                f"[learn] generation {g + 1}/{G}: best {row['best']:.4f}, mean "
                f"{row['pop_mean']:.4f}, centre {row['centre']:.4f} (reference "
                f"{row['reference']:.4f}, diff {row['centre_minus_reference']:+.4f} "
                f"+- {se:.4f}), sigma {row['sigma']:.3g}; {steps / dt:.3g} swimmer-steps/s, "
                f"elapsed {_hms(row['wall_s'])}, ETA {_hms(dt * (G - g - 1))}"
            )
    theta = np.asarray(es.mean, dtype=np.float64).copy()
    return theta, state, popsize


def _load(path, fp, log):
    if path is None or not Path(path).exists():
        return None
    try:
        state = pickle.loads(Path(path).read_bytes())
    except Exception as e:  # a truncated file cannot happen (atomic), a foreign one can
        if log:
            log(f"[learn] checkpoint {path} unreadable ({e!r}): starting afresh")
        return None
    if state.get("fingerprint") != fp:
        if log:
            log(f"[learn] checkpoint {path} is of other arguments: starting afresh")
        return None
    if log:
        log(f"[learn] resuming from {path} after generation {state['generation']}")
    return state


def _save(path, state):
    if path is None:
        return
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            pickle.dump(state, fh)
            fh.flush()
            os.fsync(fh.fileno())


def whole_flow_tau_eta(flow, card) -> float:
    """The duration of a stored flow in tau_eta: the workflow's local runs span it whole
    (``swimmers.duration_tau_eta: null``)."""
    t0, t1 = (float(v) for v in flow.t_range)
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise ValueError("a flow without a time range has no whole duration")
    return (t1 - t0) / float(card["tau_eta"])


def evaluate_policies(
    policies: dict,
    tf: TrainingFlow,
    *,
    v_s,
    n_swimmers: int,
    seed,
    duration_tau_eta=None,
    threads=None,
    **batch,
):
    """chi_z per swimmer of each policy of ``policies`` (name -> ``(W, b)``) on the flow of
    ``tf`` from the same initial positions and start time (drawn from ``seed``, as
    :meth:`turbnav.rl.batch.LocalBatch.reset` draws them); returns
    ``(names -> chi (n_swimmers,), info)`` with ``info`` the episode's ``t_start``,
    ``n_steps``, ``substeps``, ``duration_tau_eta`` and ``swimmer_steps``."""
    names = list(policies)
    Ws = np.stack([np.asarray(policies[k][0], dtype=np.float64) for k in names])
    bs = np.stack([np.asarray(policies[k][1], dtype=np.float64) for k in names])
    probe = LocalBatch(
        tf.flow, tf.card, n_swimmers=1, v_s=v_s, duration_tau_eta=duration_tau_eta, **batch
    )
    t0, pos = draw_start(probe.setup, int(n_swimmers), np.random.default_rng(seed))
    chi = evaluate_linear_policy(
        Ws,
        bs,
        tf.flow,
        tf.card,
        n_swimmers=int(n_swimmers),
        t_start=t0,
        positions=pos,
        threads=threads,
        v_s=v_s,
        duration_tau_eta=duration_tau_eta,
        **batch,
    )
    s = probe.setup
    info = {
        "t_start": float(t0),
        "n_steps": int(s.n_steps),
        "substeps": int(s.substeps),
        "duration_tau_eta": float(s.T / s.units.tau_eta),
        "swimmer_steps": int(len(names) * int(n_swimmers) * s.n_steps * s.substeps),
    }
    return {k: chi[i] for i, k in enumerate(names)}, info
