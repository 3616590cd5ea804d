"""A swarm as a learning environment without Gymnasium (:class:`SwarmBatch`, the engine of
``turbnav/SwarmGuided-v0``): the workflow's swarm (paper Sec. IV,
:func:`turbnav.swim.swarm.simulate_swarm`) with each pursuer's decision taken by a policy.

At every control time the swarm elects its targets among its own swimmers
(:func:`turbnav.swim.swarm.swarm_roles`: the top ``round(p_target N)`` by ``ubar_z``, which
swim the baseline) and compacts them (:func:`turbnav.swim.swarm.swarm_targets`); each
pursuer then observes the K nearest current targets as a guided swimmer does
(:mod:`turbnav.rl.guided_features`, ``J`` of paper Eq. 11 over the horizon ``T_p``) and its
action is swum (:func:`turbnav.rl.guided_kernels.swarm_act`, then
:func:`turbnav.swim.swarm.swarm_move`: the smoothed velocities, the interval). A target's
observation has ``role = 1`` and no candidates; its action is ignored (it swims the
baseline, as the rule has it). ``paper_action`` is the rule's own choice per swimmer, so
stepping with it reproduces ``simulate_swarm`` from the same positions and start time bit
for bit.

The swimmers are coupled (who is a target depends on every swimmer's ``ubar_z``, and a
pursuer's move changes what the others observe), so a batch is one swarm: all its swimmers
start, step and end together. Units, reward and episodes as
:class:`turbnav.rl.batch.LocalBatch` (random start time and positions per episode; return =
chi_z).
"""

from __future__ import annotations

import numpy as np

from turbnav.rl.batch import EpisodeClock, _threads
from turbnav.rl.episodes import FlowWindows, draw_start
from turbnav.rl.guided_batch import check_actions, guided_config
from turbnav.rl.guided_features import obs_dim
from turbnav.rl.guided_kernels import scales, swarm_act, swarm_observe
from turbnav.swim.chi import chi_z
from turbnav.swim.drive import GUIDED_RECORD, record_arrays
from turbnav.swim.driver_support import positive_float
from turbnav.swim.modes import J_SWARM, PRED, ROLE_PURSUER, STAY_READINGS
from turbnav.swim.search_cells import target_cells
from turbnav.swim.search_lists import neighbour_lists
from turbnav.swim.stepping import SCRATCH_COLS
from turbnav.swim.swarm import (
    n_keep_of,
    n_targets_of,
    swarm_move,
    swarm_roles,
    swarm_scratch,
    swarm_targets,
)

__all__ = ["SwarmBatch"]


class SwarmBatch(EpisodeClock):
    """A swarm of ``n_swimmers`` on ``flow`` (module docstring).

    ``p_target``: the fraction of targets; ``T_p_T_E``: the horizon in T_E (the card's);
    ``stay``: the reading of J_stay (``horizon`` or ``remaining``,
    :data:`turbnav.swim.modes.STAY_READINGS`); the other keyword arguments as
    :class:`turbnav.rl.guided_batch.GuidedBatch` (``v_s`` default 2 u_rms, a speed of the
    paper's swarms).
    """

    def __init__(
        self,
        flow=None,
        card=None,
        n_swimmers: int = 1000,
        *,
        p_target: float = 0.5,
        T_p_T_E: float = 1.0,
        stay: str = "horizon",
        threads: int | None = None,
        **config,
    ):
        n = int(n_swimmers)
        if n != n_swimmers or n < 1:
            raise ValueError(f"n_swimmers must be an integer >= 1, got {n_swimmers!r}")
        if stay not in STAY_READINGS:
            raise ValueError(f"stay = {stay!r} (allowed: {', '.join(STAY_READINGS)})")
        config.setdefault("v_s", 2.0)
        cfg = guided_config(flow, card, **config)
        self.cfg = cfg
        self.flow, self.card, self.setup = cfg.flow, cfg.card, cfg.setup
        self.n = n
        self.threads = threads
        s = self.setup
        self.n_target = n_targets_of(p_target, n)
        self.T_p = positive_float("T_p_T_E", T_p_T_E) * s.units.T_E
        self.stay = STAY_READINGS[stay]
        self.gp = self._kernel_params(0.0)
        self.K = int(self.gp.n_candidates)
        self.n_actions = self.K + 2
        self.obs_dim = obs_dim(self.K)
        self.n_keep = int(n_keep_of(self.gp.hyst_keep, self.n_target, n))
        L = float(self.flow.box_size)
        self.cells = target_cells(self.n_target, L, capacity=n)
        if self.gp.declump_r > 0.0:
            self.clump = (
                target_cells(n - self.n_target, L, capacity=n),
                np.zeros((3, n)),
                np.zeros(n, dtype=np.int64),
            )
        else:
            self.clump = (target_cells(1, L, capacity=1), np.zeros((3, 1)), np.zeros(1, np.int64))
        self.pos = np.zeros((3, n))
        self.z0 = np.zeros(n)
        self.hist = np.zeros((2, 3, n))
        self.n_hist = np.zeros(n, dtype=np.int64)
        self.ctrl = np.zeros((n, SCRATCH_COLS))
        self.hd = np.zeros((3, n))
        self.aim = np.zeros((n, 7))
        self.ubar = np.zeros((3, n))
        self.vbar = np.zeros((3, n))
        self.role = np.zeros(n, dtype=np.int8)
        self.score = np.zeros((2, n))
        self.tt = swarm_scratch(n)
        self.obs = np.zeros((n, self.obs_dim))
        self.reward = np.zeros(n)
        K1 = max(self.K, 1)
        self.cand_m = np.full((n, K1), -1, dtype=np.int64)
        self.cand_tau = np.zeros((n, K1))
        self.cand_h = np.zeros((n, K1))
        self.m_near = np.full(n, -1, dtype=np.int64)
        self.paper = np.zeros(n, dtype=np.int64)
        self.rec = record_arrays(1, n)
        self.rec_role = np.zeros((1, n), dtype=np.int8)
        self.lists = None
        self.k = 0
        self.t_origin = 0.0
        self._tgt = None
        self._windows = None

    def _kernel_params(self, t_end):
        c, s = self.cfg, self.setup
        return c.params.kernel_params(
            PRED,
            s.v_s,
            float(self.flow.box_size),
            s.dt_ctrl,
            s.units.T_E,
            t_end,
            c.baseline_code,
            c.baseline_param,
            j_kind=J_SWARM,
            T_p=self.T_p,
            stay=self.stay,
        )

    # -- episode state (n_steps, t, done: EpisodeClock) --------------------------------------
    def reset(self, seed=None, *, rng=None, t_start=None, positions=None):
        """Start an episode (as :meth:`turbnav.rl.batch.LocalBatch.reset`: positions and
        start time drawn from ``rng`` or ``numpy.random.default_rng(seed)``, or given);
        returns the observations ``(N, obs_dim)`` (a view)."""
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
        s = self.setup
        self.pos[...] = pos
        self.z0[:] = self.pos[2]
        for a in (self.hist, self.ctrl, self.hd, self.aim, self.ubar, self.vbar, self.score):
            a[...] = 0.0
        self.n_hist[:] = 0
        self.role[:] = 0
        self.t_origin = t0
        t_end = t0 + s.n_steps * s.dt_ctrl
        self.gp = self._kernel_params(t_end)
        self.sc = scales(s, float(self.card["integral_length"]), t_end)
        self.lists = neighbour_lists(self.n, self.K, reuse=False)
        self.k = 0
        self._windows = FlowWindows(self.flow, s, t0)
        self._observe()
        return self.obs

    def _observe(self):
        s = self.setup
        k = self.k
        t_k = self.t_origin + k * s.dt_ctrl
        fb = self._windows.sample_window(k)
        pcells, pw, pidx = self.clump
        ttw, ttv, ttvb, tmap, dummy_tz, rec4_all, mode_all, _ = self.tt
        with _threads(self.threads):
            swarm_roles(
                fb,
                self.pos,
                t_k,
                k,
                s.dt_ctrl,
                self.ctrl,
                self.hd,
                self.aim,
                self.ubar,
                self.vbar,
                self.role,
                self.n_target,
                self.n_keep,
                self.gp,
                self.score,
                mode_all,
                rec4_all,
            )
            m = swarm_targets(
                self.pos,
                self.ctrl,
                self.hd,
                self.vbar,
                self.role,
                self.gp,
                self.tt,
                self.cells,
                pcells,
                pw,
                pidx,
            )
            self._tgt = (ttw[:, :m], ttv[:, :m], ttvb[:, :m], dummy_tz, self.t_origin, s.dt_ctrl)
            swarm_observe(
                self.pos,
                t_k,
                k,
                self.ctrl,
                self.ubar,
                self.role,
                self._tgt,
                self.cells,
                self.lists,
                self.gp,
                self.sc,
                pw,
                pidx,
                pcells,
                self.n - m,
                self.obs,
                self.cand_m,
                self.cand_tau,
                self.cand_h,
                self.m_near,
                self.paper,
            )
        self._check(self.obs)

    def check_actions(self, actions) -> np.ndarray:
        """``actions`` as the kernels take them
        (:func:`turbnav.rl.guided_batch.check_actions`)."""
        return check_actions(actions, self.n, self.K)

    def step(self, actions):
        """One control interval with ``actions (N,)`` (a target's is ignored); returns
        ``(obs, reward, done)`` (views of the batch's buffers)."""
        if self._windows is None:
            raise RuntimeError("reset() the batch first")
        if self.k >= self.setup.n_steps:
            raise RuntimeError("the episode is over: reset() the batch")
        a = self.check_actions(actions)
        s = self.setup
        k = self.k
        _, _, _, tmap, _, rec4_all, mode_all, _ = self.tt
        z_before = self.pos[2].copy()
        with _threads(self.threads):
            swarm_act(
                self.pos,
                self.ctrl,
                self.hd,
                self.aim,
                self.ubar,
                self.role,
                self._tgt,
                tmap,
                self.gp,
                a,
                self.cand_m,
                self.cand_tau,
                self.cand_h,
                self.m_near,
                mode_all,
                rec4_all,
            )
            swarm_move(
                self._windows.interval(k),
                self.pos,
                self.hist,
                self.n_hist,
                self.t_origin + k * s.dt_ctrl,
                self.t_origin + (k + 1) * s.dt_ctrl,
                k,
                0,
                s.substeps,
                s.sampling,
                self.ctrl,
                self.hd,
                self.aim,
                self.ubar,
                self.vbar,
                self.role,
                mode_all,
                rec4_all,
                self.gp,
                self.rec,
                self.rec_role,
                True,
            )
        self.reward[:] = (self.pos[2] - z_before - s.v_s * s.dt_ctrl) * (
            1.0 / (s.units.u_rms * s.T)
        )
        self.k = k + 1
        self._observe()
        return self.obs, self.reward, self.k >= s.n_steps

    @property
    def record(self) -> dict:
        """The last step's record per swimmer (:data:`GUIDED_RECORD` names and ``role``, as
        ``simulate_swarm`` records the control time it left; ``target`` a swimmer index)."""
        out = {name: r[0] for name, r in zip(GUIDED_RECORD, self.rec)}
        out["role"] = self.rec_role[0]
        return out

    @property
    def paper_action(self) -> np.ndarray:
        """The paper's swarm rule at the current control time, an action per swimmer (the
        baseline for a target)."""
        return self.paper

    def action_mask(self) -> np.ndarray:
        """Valid actions ``(N, K + 2)``; a target has the baseline only."""
        pursuer = self.role == ROLE_PURSUER
        mask = np.empty((self.n, self.n_actions), dtype=bool)
        mask[:, 0] = pursuer & (self.m_near >= 0)
        mask[:, 1 : self.K + 1] = pursuer[:, None] & (self.cand_m[:, : self.K] >= 0)
        mask[:, self.K + 1] = True
        return mask

    def chi_z(self) -> np.ndarray:
        """chi_z (paper Eq. 5) of every swimmer over the finished episode."""
        if not self.done:
            raise RuntimeError("chi_z is defined at the end of an episode")
        s = self.setup
        return chi_z(self.z0, self.pos[2], s.v_s, s.T, s.units.u_rms)
