"""A batch of local swimmers as a learning environment without Gymnasium: the engine under
:class:`turbnav.rl.local_env.LocalVectorEnv` and the entry point of a trainer that steps
arrays itself (:class:`LocalBatch`), and whole batch episodes of linear policies in the
kernel (:func:`evaluate_linear_policy`).

A batch is ``N`` swimmers on one flow sharing the episode clock (:mod:`turbnav.rl.episodes`).
``reset`` starts an episode and returns the observations ``(N, OBS_DIM)``
(:mod:`turbnav.rl.features`: u in u_rms, A in 1/tau_eta, the surfing and CGA headings);
``step(headings)`` takes one heading per swimmer ``(N, 3)`` (normalised inside; zero means
up), advances every swimmer by one control interval in one numba call
(:func:`turbnav.rl.kernels.step_headings`) and returns the observations, the rewards and
whether the episode is over.

Reward of swimmer i for control interval k:
``r = (z(t_k+1) - z(t_k) - v_s dt_ctrl) / (u_rms T)`` with ``T`` the episode duration, so
the sum over an episode is the run's ``chi_z`` (paper Eq. 5,
:func:`turbnav.swim.chi.chi_z`) up to the round-off of the sum; :meth:`LocalBatch.chi_z`
gives the exact one at the end.

The arrays ``step`` and ``reset`` return are the batch's own buffers, overwritten by the
next call (copy what you keep). Threads: ``threads`` sets the numba thread count for every
kernel call (None: the current setting); results do not depend on it.
"""

from __future__ import annotations

import contextlib

import numpy as np

from turbnav.rl.default_flow import default_flow
from turbnav.rl.episodes import FlowWindows, LocalSetup, draw_start
from turbnav.rl.features import OBS_DIM
from turbnav.rl.kernels import linear_headings, linear_policy_controls, observe, step_headings
from turbnav.swim.chi import chi_z
from turbnav.swim.driver_support import NonFiniteFlowError
from turbnav.swim.stepping import SCRATCH_COLS

__all__ = ["EpisodeClock", "LocalBatch", "evaluate_linear_policy", "linear_policy_arrays"]


@contextlib.contextmanager
def _threads(n):
    from turbnav import _numba

    old = _numba.set_threads(None)
    if n is not None:
        _numba.set_threads(n)
    try:
        yield
    finally:
        _numba.set_threads(old)


def flow_and_card(flow, card):
    """The flow and its card: the built-in flow when both are None; a store flow's own card
    when only the card is None."""
    if flow is None:
        if card is not None:
            raise ValueError("a card without a flow: pass the flow too")
        return default_flow()
    if card is None:
        card = getattr(flow, "card", None)
        if card is None:
            raise ValueError(f"{flow!r} has no card: pass card= (u_rms, tau_eta, ... of the flow)")
    return flow, card


class EpisodeClock:
    """The episode state the batches share (:class:`LocalBatch`, the guided and swarm
    batches): they hold ``setup`` (a :class:`turbnav.rl.episodes.LocalSetup`), ``k`` (control
    intervals done), ``t_origin`` (the episode's start, simulation units), ``_windows``
    (None before the first ``reset``), ``pos (3, N)``, ``flow``."""

    @property
    def n_steps(self) -> int:
        """Control intervals per episode."""
        return self.setup.n_steps

    @property
    def t(self) -> float:
        """The current control time (simulation units)."""
        return self.t_origin + self.k * self.setup.dt_ctrl

    @property
    def done(self) -> bool:
        return self._windows is not None and self.k >= self.setup.n_steps

    def _check(self, obs):
        """Raise :class:`NonFiniteFlowError` naming the first swimmer whose observation row
        ``obs[i]`` or position is not finite."""
        if np.isfinite(obs).all() and np.isfinite(self.pos).all():
            return
        bad = ~(np.isfinite(obs).all(axis=1) & np.isfinite(self.pos).all(axis=0))
        raise NonFiniteFlowError(
            f"not finite at t = {self.t:.9g} (simulation time) for swimmer "
            f"{int(np.argmax(bad))}; flow: {self.flow!r}"
        )


class LocalBatch(EpisodeClock):
    """``n_swimmers`` local swimmers on ``flow`` (module docstring).

    ``flow``: any turbnav flow with a kernel-level evaluation (``StoreFlow`` of a DNS or a
    JHTDB cutout store, ``GridFlow``, ``ModeFlow``; the point-query ``JHTDBFlow`` has none),
    None for the built-in analytic flow
    (:func:`turbnav.rl.default_flow.default_flow`); ``card``: its flow card (None: the
    store's own). ``v_s`` in u_rms (or a speed text, ``"1 u_eta"``), ``dt_ctrl_tau_eta``
    the control interval, ``substeps`` integration steps per interval, ``sampling`` as in
    ``simulate``, ``duration_tau_eta`` the episode (None: the paper's,
    :mod:`turbnav.rl.episodes`), ``tau_surf_tau_eta`` and ``theta_c_deg`` the parameters
    of the surfing and CGA features.
    """

    def __init__(
        self,
        flow=None,
        card=None,
        n_swimmers: int = 1,
        v_s=0.89,
        dt_ctrl_tau_eta: float = 0.05,
        substeps: int = 10,
        sampling: str = "every_step",
        duration_tau_eta: float | None = None,
        tau_surf_tau_eta: float = 1.0,
        theta_c_deg: float = 45.0,
        threads: int | None = None,
    ):
        self.flow, self.card = flow_and_card(flow, card)
        self.setup = LocalSetup.build(
            self.flow,
            self.card,
            v_s=v_s,
            dt_ctrl_tau_eta=dt_ctrl_tau_eta,
            substeps=substeps,
            sampling=sampling,
            duration_tau_eta=duration_tau_eta,
            tau_surf_tau_eta=tau_surf_tau_eta,
            theta_c_deg=theta_c_deg,
        )
        n = int(n_swimmers)
        if n != n_swimmers or n < 1:
            raise ValueError(f"n_swimmers must be an integer >= 1, got {n_swimmers!r}")
        self.n = n
        self.threads = threads
        self.pos = np.zeros((3, n))
        self.z0 = np.zeros(n)
        self.hist = np.zeros((2, 3, n))
        self.n_hist = np.zeros(n, dtype=np.int64)
        self.ctrl = np.zeros((n, SCRATCH_COLS))
        self.hd = np.zeros((3, n))
        self.obs = np.zeros((n, OBS_DIM))
        self.reward = np.zeros(n)
        self.k = 0
        self.t_origin = 0.0
        self._windows = None

    # -- episode state (n_steps, t, done: EpisodeClock) --------------------------------------
    def reset(self, seed=None, *, rng=None, t_start=None, positions=None):
        """Start an episode; returns the observations ``(N, OBS_DIM)`` (a view).

        Positions and start time are drawn (:func:`turbnav.rl.episodes.draw_start`) from
        ``rng`` (a ``numpy.random.Generator``) or ``numpy.random.default_rng(seed)``;
        ``positions (3, N)`` (simulation units) and ``t_start`` replace the drawn ones.
        """
        if rng is None:
            rng = np.random.default_rng(seed)
        t0, pos = draw_start(self.setup, self.n, rng)
        if t_start is not None:
            t0 = t_start
        t0 = self.setup.check_start(t0)
        if positions is not None:
            pos = np.asarray(positions, dtype=np.float64)
            if pos.shape != (3, self.n) or not np.all(np.isfinite(pos)):
                raise ValueError(f"positions must be finite with shape (3, {self.n})")
        self.pos[...] = pos
        self.z0[:] = self.pos[2]
        self.hist[...] = 0.0
        self.n_hist[:] = 0
        self.t_origin = t0
        self.k = 0
        self._windows = FlowWindows(self.flow, self.setup, t0)
        self._observe()
        return self.obs

    def _observe(self):
        s = self.setup
        with _threads(self.threads):
            observe(
                self._windows.sample_window(self.k),
                self.pos,
                self.t,
                self.ctrl,
                s.u_scale,
                s.a_scale,
                s.tau_s,
                s.theta_c,
                self.obs,
            )
        self._check(self.obs)

    def step(self, headings):
        """One control interval with ``headings (N, 3)``; returns ``(obs, reward, done)``
        (views of the batch's buffers; ``done`` true after the episode's last interval)."""
        if self._windows is None:
            raise RuntimeError("reset() the batch first")
        if self.k >= self.setup.n_steps:
            raise RuntimeError("the episode is over: reset() the batch")
        a = np.ascontiguousarray(headings, dtype=np.float64)
        if a.shape != (self.n, 3):
            a = a.reshape(self.n, 3) if a.size == 3 * self.n else a
            if a.shape != (self.n, 3):
                raise ValueError(
                    f"headings must have shape ({self.n}, 3), got {np.shape(headings)}"
                )
        if not np.isfinite(a).all():
            raise ValueError("headings must be finite")
        s = self.setup
        k = self.k
        with _threads(self.threads):
            step_headings(
                self._windows.interval(k),
                self._windows.sample_window(k + 1),
                self.pos,
                self.hist,
                self.n_hist,
                self.t_origin + k * s.dt_ctrl,
                self.t_origin + (k + 1) * s.dt_ctrl,
                s.substeps,
                s.v_s,
                s.sampling,
                self.ctrl,
                self.hd,
                a,
                s.v_s * s.dt_ctrl,
                1.0 / (s.units.u_rms * s.T),
                s.u_scale,
                s.a_scale,
                s.tau_s,
                s.theta_c,
                self.obs,
                self.reward,
            )
        self.k = k + 1
        self._check(self.obs)
        return self.obs, self.reward, self.k >= s.n_steps

    def chi_z(self) -> np.ndarray:
        """chi_z (paper Eq. 5) of every swimmer over the finished episode, exactly as the
        workflow's run dataset computes it (:func:`turbnav.swim.chi.chi_z`)."""
        if not self.done:
            raise RuntimeError("chi_z is defined at the end of an episode")
        s = self.setup
        return chi_z(self.z0, self.pos[2], s.v_s, s.T, s.units.u_rms)

    # -- linear policies -------------------------------------------------------------------
    def linear_headings(self, W, b, policy_index=None) -> np.ndarray:
        """Headings ``(N, 3)`` of the linear policy ``normalise(W @ obs + b)`` at the current
        observations, as :meth:`run_linear` swims them (arguments: :func:`linear_policy_arrays`)."""
        W, b, pidx = linear_policy_arrays(W, b, self.n, policy_index)
        hd = np.empty((3, self.n))
        with _threads(self.threads):
            linear_headings(W, b, pidx, self.obs, hd)
        return hd.T.copy()

    def run_linear(self, W, b, policy_index=None) -> np.ndarray:
        """Run the linear policy from the current control time to the episode's end in the
        kernel (:func:`turbnav.rl.kernels.linear_policy_controls`, one call per flow
        window) and return :meth:`chi_z`. Bit-identical to stepping the batch with
        :meth:`linear_headings` at every control time."""
        if self._windows is None:
            raise RuntimeError("reset() the batch first")
        W, b, pidx = linear_policy_arrays(W, b, self.n, policy_index)
        s = self.setup
        with _threads(self.threads):
            while self.k < s.n_steps:
                k0, k1 = self._windows.bounds(self.k)
                linear_policy_controls(
                    self._windows.interval(self.k),
                    self.pos,
                    self.hist,
                    self.n_hist,
                    self.t_origin,
                    self.k,
                    k1 - self.k,
                    s.dt_ctrl,
                    s.substeps,
                    s.v_s,
                    s.sampling,
                    self.ctrl,
                    self.hd,
                    W,
                    b,
                    pidx,
                    s.u_scale,
                    s.a_scale,
                    s.tau_s,
                    s.theta_c,
                    self.obs,
                )
                self.k = k1
                if not np.isfinite(self.pos).all():
                    self._check(self.obs)
        self._observe()
        return self.chi_z()


def linear_policy_arrays(W, b, n: int, policy_index=None):
    """``(W (P, 3, F), b (P, 3), pidx (n,))`` as the kernels take them, from ``W (3, F)`` or
    ``(P, 3, F)`` and ``b (3,)`` or ``(P, 3)``; ``F = OBS_DIM``. ``policy_index (n,)``:
    the policy of each swimmer (default: all 0 for one policy, else
    ``i // (n // P)``, P equal consecutive groups)."""
    W = np.asarray(W, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if W.ndim == 2:
        W = W[None]
    if b.ndim == 1:
        b = b[None]
    P = W.shape[0]
    if W.shape != (P, 3, OBS_DIM) or b.shape != (P, 3):
        raise ValueError(
            f"W must have shape (3, {OBS_DIM}) or (P, 3, {OBS_DIM}) and b (3,) or (P, 3); "
            f"got {W.shape} and {b.shape}"
        )
    if not (np.isfinite(W).all() and np.isfinite(b).all()):
        raise ValueError("W and b must be finite")
    if policy_index is None:
        if n % P:
            raise ValueError(f"{n} swimmers do not split into {P} equal policy groups")
        pidx = np.arange(n, dtype=np.int64) // (n // P)
    else:
        pidx = np.asarray(policy_index, dtype=np.int64)
        if pidx.shape != (n,) or pidx.min() < 0 or pidx.max() >= P:
            raise ValueError(f"policy_index must have shape ({n},) with values in [0, {P})")
    return np.ascontiguousarray(W), np.ascontiguousarray(b), np.ascontiguousarray(pidx)


def evaluate_linear_policy(
    W,
    b,
    flow=None,
    card=None,
    *,
    n_swimmers: int = 1000,
    seed=None,
    t_start=None,
    positions=None,
    threads=None,
    **config,
) -> np.ndarray:
    """chi_z of every swimmer of one batch episode of the linear policy
    ``n = normalise(W @ obs + b)`` (``obs``: :mod:`turbnav.rl.features`), run in the kernel
    with no Python per step.

    ``W (3, OBS_DIM)`` and ``b (3,)`` give ``(n_swimmers,)``; ``W (P, 3, OBS_DIM)`` and
    ``b (P, 3)`` evaluate P policies on the same swimmers (the same start positions and
    time: common random numbers, as a ranking of candidates wants) in one batch of
    ``P n_swimmers`` and give ``(P, n_swimmers)``. The episode is drawn as
    ``LocalBatch(n_swimmers).reset(seed)`` draws it (``positions (3, n_swimmers)`` and
    ``t_start`` replace the draw). ``config``: the other :class:`LocalBatch` arguments
    (``v_s``, ``dt_ctrl_tau_eta``, ``duration_tau_eta``, ...).
    """
    W3 = np.asarray(W, dtype=np.float64)
    P = 1 if W3.ndim == 2 else W3.shape[0]
    n = int(n_swimmers)
    probe = LocalBatch(flow, card, n_swimmers=n, threads=threads, **config)
    t0, pos = draw_start(probe.setup, n, np.random.default_rng(seed))
    if positions is not None:
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (3, n):
            raise ValueError(f"positions must have shape (3, {n})")
    if t_start is not None:
        t0 = t_start
    batch = (
        probe
        if P == 1
        else LocalBatch(probe.flow, probe.card, n_swimmers=P * n, threads=threads, **config)
    )
    batch.reset(t_start=t0, positions=np.tile(pos, (1, P)))
    chi = batch.run_linear(W, b)
    return chi if W3.ndim == 2 else chi.reshape(P, n)
