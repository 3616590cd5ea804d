"""A batch of guided swimmers as a learning environment without Gymnasium
(:class:`GuidedBatch`, the engine of ``turbnav/Guided-v0``), the set-up it shares with the
swarm's (:func:`guided_config`) and the built-in target population
(:func:`baseline_population`).

A batch is ``N`` guided swimmers on one flow against precalculated targets
(:class:`turbnav.swim.guidance.TargetPaths`), as the workflow's ``pred`` and ``greedy``
runs: at every control time each swimmer observes what the predictive controller evaluates
(:mod:`turbnav.rl.guided_features`: the local features, the K nearest targets' separations,
velocities, interception times and ``J``) and chooses track / intercept candidate j /
baseline; the dynamics are the workflow's (:mod:`turbnav.rl.guided_kernels`: the decision
of :mod:`turbnav.swim.decision` split at the choice, the integrator of
:mod:`turbnav.swim.stepping`). ``paper_action`` is the rule's own choice, so stepping with
it reproduces a ``pred`` run bit for bit, and stepping with 0 (track) a ``greedy`` run.

Units: arguments in config units (:class:`turbnav.rl.episodes.LocalSetup`: ``v_s`` in
u_rms, times in tau_eta; ``variant`` a ``guided.variants`` entry, lengths in eta, L or
L_box); inside, simulation units. Reward per control interval ``(dz - v_s dt_ctrl) / (u_rms
T)``, so an episode's return is its chi_z (:meth:`GuidedBatch.chi_z` the exact one).

Episodes: the targets exist on their own time axis, so every episode starts at the targets'
first time and runs over their control times (the episode's duration: ``duration_tau_eta``,
else the targets' whole span); start positions are drawn per episode (uniform in the box).
With no ``targets``, the population is built from baseline runs on the same flow, at the
same speed and control times (:func:`baseline_population`, cached per process).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from turbnav.rl.batch import EpisodeClock, _threads, flow_and_card
from turbnav.rl.default_flow import default_flow
from turbnav.rl.episodes import FlowWindows, LocalSetup
from turbnav.rl.guided_features import obs_dim
from turbnav.rl.guided_kernels import guided_act, guided_observe, scales
from turbnav.swim.chi import chi_z
from turbnav.swim.drive import GUIDED_RECORD, record_arrays
from turbnav.swim.guidance import TargetPaths, check_time_axes
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import PRED
from turbnav.swim.registry import local_strategy
from turbnav.swim.runsetup import initial_positions
from turbnav.swim.search_cells import target_cells
from turbnav.swim.search_lists import neighbour_lists, target_drift
from turbnav.swim.stepping import SCRATCH_COLS

__all__ = [
    "DEFAULT_VARIANT",
    "GuidedConfig",
    "guided_config",
    "baseline_population",
    "check_actions",
    "target_paths",
    "GuidedBatch",
]

#: the guided parameters when none are given: the config's ``rescaled`` variant, the
#: paper's values in large-scale units (the built-in flow has no viscosity, so its eta is
#: a convention, ``k_max eta = 1``, and the paper's lengths in eta would not mean much)
DEFAULT_VARIANT = dict(
    r_track_L=0.0205,
    image_dz_L_box=0.0446,
    aim_margin_L=0.0205,
    smoothing_T_L=0.075,
    n_candidates=50,
    heading="reaim",
)


@dataclass(frozen=True)
class GuidedConfig:
    """What a guided or swarm batch shares, from config units: the flow and its card, the
    episode set-up, the guided parameters and the baseline (kernel code and parameter in
    simulation units; name and parameter in the registry's unit)."""

    flow: object
    card: dict
    setup: LocalSetup
    params: GuidedParams
    baseline_code: int
    baseline_param: float
    baseline_name: str
    baseline_param_paper: float
    dt_ctrl_tau_eta: float


_BUILTIN: list = []


def _builtin_flow():
    """The built-in flow, one object per process (so that its population is cached)."""
    if not _BUILTIN:
        _BUILTIN.append(default_flow())
    return _BUILTIN[0]


def guided_config(
    flow=None,
    card=None,
    *,
    v_s=0.89,
    dt_ctrl_tau_eta: float = 0.05,
    substeps: int = 10,
    sampling: str = "every_step",
    duration_tau_eta: float | None = None,
    tau_surf_tau_eta: float = 1.0,
    theta_c_deg: float = 45.0,
    variant: dict | None = None,
    baseline: str = "surf",
    baseline_param: float | None = None,
) -> GuidedConfig:
    """The shared set-up (see :class:`GuidedBatch` for the arguments). ``baseline``: a
    built-in local strategy (``surf``, ``cga``, ``up``); ``baseline_param`` in its unit
    (tau_eta, degrees), None for the feature's (``tau_surf_tau_eta``, ``theta_c_deg``)."""
    if flow is None and card is None:
        flow, card = _builtin_flow()
    flow, card = flow_and_card(flow, card)
    setup = LocalSetup.build(
        flow,
        card,
        v_s=v_s,
        dt_ctrl_tau_eta=dt_ctrl_tau_eta,
        substeps=substeps,
        sampling=sampling,
        duration_tau_eta=duration_tau_eta,
        tau_surf_tau_eta=tau_surf_tau_eta,
        theta_c_deg=theta_c_deg,
    )
    params = GuidedParams.from_config(
        DEFAULT_VARIANT if variant is None else dict(variant), card, where="variant"
    )
    strategy = local_strategy(baseline)
    if strategy.code >= 3:
        raise ValueError(f"baseline {baseline!r}: the guided kernels run built-in headings only")
    if baseline_param is None:
        baseline_param = {"surf": tau_surf_tau_eta, "cga": theta_c_deg}.get(baseline, 0.0)
    strategy.check_param(baseline_param)
    return GuidedConfig(
        flow=flow,
        card=card,
        setup=setup,
        params=params,
        baseline_code=strategy.code,
        baseline_param=strategy.param_to_sim(baseline_param, setup.units),
        baseline_name=baseline,
        baseline_param_paper=float(baseline_param),
        dt_ctrl_tau_eta=float(dt_ctrl_tau_eta),
    )


_POPULATIONS: dict = {}


def baseline_population(cfg: GuidedConfig, n_pool: int = 500, n_targets: int = 100, seed=0):
    """Targets as the workflow makes them (``turbnav.study.targets``): the ``n_targets``
    trajectories of largest chi_z (ties: the lower index, a stable sort) among ``n_pool``
    swimmers of the baseline strategy (the workflow's local run,
    :func:`turbnav.swim.runs.run_ensemble`, seed ``seed``) at the batch's speed and control
    times, over its episode from the flow's start (0 for an unbounded flow). Cached per
    process and flow object; returns a :class:`turbnav.swim.guidance.TargetPaths`."""
    from turbnav.swim.runs import RunSpec, run_ensemble

    s = cfg.setup
    dt_tau = cfg.dt_ctrl_tau_eta
    spec = RunSpec(
        cfg.baseline_name,
        s.v_s_u_rms,
        param=cfg.baseline_param_paper,
        n_swimmers=int(n_pool),
        seed=int(seed),
        dt_ctrl_tau_eta=dt_tau,
        substeps=s.substeps,
        sampling=s.sampling_name,
        duration_tau_eta=s.n_steps * dt_tau,
    )
    if not 1 <= int(n_targets) <= int(n_pool):
        raise ValueError(f"n_targets = {n_targets}: between 1 and n_pool = {n_pool}")
    key = (id(cfg.flow), repr(spec), int(n_targets), repr(sorted(cfg.card.items())))
    hit = _POPULATIONS.get(key)
    if hit is not None and hit[0] is cfg.flow:
        return hit[1]
    ds = run_ensemble(cfg.flow, cfg.card, spec, progress=False)
    if ds.sizes["time"] != s.n_steps + 1:
        raise RuntimeError("the baseline run's control times are not the episode's")
    order = np.argsort(-ds["chi_z"].values, kind="stable")[: int(n_targets)]
    paths = TargetPaths.from_dataset(ds.isel(trajectory=order))
    _POPULATIONS[key] = (cfg.flow, paths)
    return paths


def check_actions(actions, n: int, K: int) -> np.ndarray:
    """``actions`` of ``n`` swimmers as the kernels take them: int64 ``(n,)`` in
    ``[0, K + 1]`` (integers given as floats are accepted)."""
    a = np.asarray(actions)
    if a.shape != (n,):
        a = a.reshape(n) if a.size == n else a
        if a.shape != (n,):
            raise ValueError(f"actions must have shape ({n},), got {np.shape(actions)}")
    if a.dtype.kind not in "iub":
        if not np.all(np.isfinite(a)) or not np.array_equal(a, np.round(a)):
            raise ValueError("actions must be integers")
    a = np.ascontiguousarray(a, dtype=np.int64)
    if a.size and (a.min() < 0 or a.max() > K + 1):
        raise ValueError(f"actions must be in [0, {K + 1}]")
    return a


def target_paths(targets) -> TargetPaths:
    """A :class:`TargetPaths` from itself or a targets dataset (``turbnav.study.targets``)."""
    if isinstance(targets, TargetPaths):
        return targets
    return TargetPaths.from_dataset(targets)


class GuidedBatch(EpisodeClock):
    """``n_swimmers`` guided swimmers on ``flow`` against ``targets`` (module docstring).

    ``flow``, ``card``, ``v_s``, ``dt_ctrl_tau_eta``, ``substeps``, ``sampling``,
    ``duration_tau_eta``, ``tau_surf_tau_eta``, ``theta_c_deg``: as
    :class:`turbnav.rl.batch.LocalBatch`. ``variant``: the guided parameters, a config
    ``guided.variants`` entry (paper units; default :data:`DEFAULT_VARIANT`), its
    ``n_candidates`` the observation's K. ``baseline``, ``baseline_param``: the baseline
    local strategy (:func:`guided_config`). ``targets``: a
    :class:`turbnav.swim.guidance.TargetPaths` or a targets dataset sampled at the batch's
    control times (None: :func:`baseline_population` with ``n_pool``, ``n_targets``,
    ``target_seed``).
    """

    def __init__(
        self,
        flow=None,
        card=None,
        n_swimmers: int = 1,
        *,
        targets=None,
        n_pool: int = 500,
        n_targets: int = 100,
        target_seed: int = 0,
        threads: int | None = None,
        duration_tau_eta: float | None = None,
        **config,
    ):
        n = int(n_swimmers)
        if n != n_swimmers or n < 1:
            raise ValueError(f"n_swimmers must be an integer >= 1, got {n_swimmers!r}")
        paths = None if targets is None else target_paths(targets)
        if paths is not None and duration_tau_eta is None:
            # the targets' whole span (checked against the control times below)
            duration_tau_eta = (paths.times.size - 1) * float(config.get("dt_ctrl_tau_eta", 0.05))
        cfg = guided_config(flow, card, duration_tau_eta=duration_tau_eta, **config)
        if paths is None:
            paths = baseline_population(cfg, n_pool, n_targets, target_seed)
        self.cfg = cfg
        self.flow, self.card, self.setup = cfg.flow, cfg.card, cfg.setup
        self.paths = paths
        self.n = n
        self.threads = threads
        s = self.setup
        self.t_start = s.check_start(float(paths.times[0]))
        check_time_axes(paths.times, self.t_start, s.dt_ctrl, s.n_steps)
        self.t_end = self.t_start + s.n_steps * s.dt_ctrl
        L = float(self.flow.box_size)
        self.gp = cfg.params.kernel_params(
            PRED,
            s.v_s,
            L,
            s.dt_ctrl,
            s.units.T_E,
            self.t_end,
            cfg.baseline_code,
            cfg.baseline_param,
        )
        self.K = int(self.gp.n_candidates)
        self.n_actions = self.K + 2
        self.obs_dim = obs_dim(self.K)
        self.sc = scales(s, float(self.card["integral_length"]), self.t_end)
        self._tw, self._tv, self._tvb, self._tz, _ = paths.kernel_arrays(L, self.gp.alpha)
        self.cells = target_cells(paths.n_targets, L)
        self._drift = target_drift(paths.pos)
        self.lists = None
        self.pos = np.zeros((3, n))
        self.z0 = np.zeros(n)
        self.hist = np.zeros((2, 3, n))
        self.n_hist = np.zeros(n, dtype=np.int64)
        self.ctrl = np.zeros((n, SCRATCH_COLS))
        self.hd = np.zeros((3, n))
        self.aim = np.zeros((n, 7))
        self.ubar = np.zeros((3, n))
        self.obs = np.zeros((n, self.obs_dim))
        self.reward = np.zeros(n)
        K1 = max(self.K, 1)
        self.cand_m = np.full((n, K1), -1, dtype=np.int64)
        self.cand_tau = np.zeros((n, K1))
        self.cand_h = np.zeros((n, K1))
        self.m_near = np.full(n, -1, dtype=np.int64)
        self.paper = np.zeros(n, dtype=np.int64)
        self.rec4 = np.zeros((n, 4))
        self.rec = record_arrays(1, n)
        self.k = 0
        self._windows = None

    # -- episode state (n_steps, t, done: EpisodeClock) --------------------------------------
    @property
    def t_origin(self) -> float:
        """The episode's start: the targets' first time."""
        return self.t_start

    def targets_at(self, k: int):
        """The kernels' target tuple at control index ``k``."""
        return (self._tw[k], self._tv[k], self._tvb[k], self._tz, self.t_start, self.setup.dt_ctrl)

    def reset(self, seed=None, *, rng=None, positions=None):
        """Start an episode at the targets' first time; returns the observations
        ``(N, obs_dim)`` (a view). Positions uniform in the box from ``rng`` or
        ``numpy.random.default_rng(seed)``, or ``positions (3, N)`` (simulation units)."""
        if rng is None:
            rng = np.random.default_rng(seed)
        pos = initial_positions(self.n, self.setup.box_size, rng)
        if positions is not None:
            pos = np.asarray(positions, dtype=np.float64)
            if pos.shape != (3, self.n) or not np.all(np.isfinite(pos)):
                raise ValueError(f"positions must be finite with shape (3, {self.n})")
        self.pos[...] = pos
        self.z0[:] = self.pos[2]
        for a in (self.hist, self.ctrl, self.hd, self.aim, self.ubar):
            a[...] = 0.0
        self.n_hist[:] = 0
        # new lists: a list built in the last episode refers to its control times
        self.lists = neighbour_lists(self.n, self.K, self._drift)
        self.k = 0
        self._windows = FlowWindows(self.flow, self.setup, self.t_start)
        self._observe()
        return self.obs

    def _observe(self):
        k = self.k
        with _threads(self.threads):
            guided_observe(
                self._windows.sample_window(k),
                self.pos,
                self.t,
                k,
                self.ctrl,
                self.ubar,
                self.targets_at(k),
                self.cells,
                self.lists,
                self.gp,
                self.sc,
                self.obs,
                self.cand_m,
                self.cand_tau,
                self.cand_h,
                self.m_near,
                self.paper,
            )
        self._check(self.obs)

    def check_actions(self, actions) -> np.ndarray:
        """``actions`` as the kernels take them (:func:`check_actions`)."""
        return check_actions(actions, self.n, self.K)

    def step(self, actions):
        """One control interval with ``actions (N,)``; returns ``(obs, reward, done)``
        (views of the batch's buffers). :attr:`record` then holds the control time just
        left (mode, chosen target, heading, ...)."""
        if self._windows is None:
            raise RuntimeError("reset() the batch first")
        if self.k >= self.setup.n_steps:
            raise RuntimeError("the episode is over: reset() the batch")
        a = self.check_actions(actions)
        s = self.setup
        k = self.k
        with _threads(self.threads):
            guided_act(
                self._windows.interval(k),
                self.pos,
                self.hist,
                self.n_hist,
                self.t_start + k * s.dt_ctrl,
                self.t_start + (k + 1) * s.dt_ctrl,
                s.substeps,
                s.sampling,
                self.ctrl,
                self.hd,
                self.aim,
                self.ubar,
                self.targets_at(k),
                self.gp,
                a,
                self.cand_m,
                self.cand_tau,
                self.cand_h,
                self.m_near,
                self.rec4,
                self.rec,
                s.v_s * s.dt_ctrl,
                1.0 / (s.units.u_rms * s.T),
                self.reward,
            )
        self.k = k + 1
        self._observe()
        return self.obs, self.reward, self.k >= s.n_steps

    @property
    def record(self) -> dict:
        """The last step's record, one entry per swimmer (:data:`GUIDED_RECORD` names: the
        position, velocity, heading, mode, chosen target, ``|R|``, ``R_z/|R|``, ``tau``,
        ``ubar`` at the control time it left, as a ``pred`` run records them)."""
        return {name: r[0] for name, r in zip(GUIDED_RECORD, self.rec)}

    @property
    def paper_action(self) -> np.ndarray:
        """The paper's predictive rule at the current control time, as an action per
        swimmer (the kernel's own choice: ``turbnav.swim.decision.evaluate``)."""
        return self.paper

    def action_mask(self) -> np.ndarray:
        """Valid actions ``(N, K + 2)`` at the current control time: track when a target
        exists, intercept j when candidate j can be intercepted, the baseline always (an
        invalid action swims the baseline)."""
        mask = np.empty((self.n, self.n_actions), dtype=bool)
        mask[:, 0] = self.m_near >= 0
        mask[:, 1 : self.K + 1] = self.cand_m[:, : self.K] >= 0
        mask[:, self.K + 1] = True
        return mask

    def chi_z(self) -> np.ndarray:
        """chi_z (paper Eq. 5) of every swimmer over the finished episode, as the workflow's
        guided dataset computes it."""
        if not self.done:
            raise RuntimeError("chi_z is defined at the end of an episode")
        s = self.setup
        return chi_z(self.z0, self.pos[2], s.v_s, s.T, s.units.u_rms)
