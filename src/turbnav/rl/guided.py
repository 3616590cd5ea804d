"""Gymnasium environments of guided navigation (``turbnav/Guided-v0``): one swimmer
(:class:`GuidedEnv`) and a native vector environment of N swimmers stepped in one numba call
(:class:`GuidedVectorEnv`, the id's vector entry point), both over a
:class:`turbnav.rl.guided_batch.GuidedBatch` (its docstring has the episode rules and units,
:mod:`turbnav.rl.guided_features` the observation and the actions).

* observation ``Box((25 + 9 K,), float64)`` (K = the variant's ``n_candidates``, 50 by
  default): the local features, ``ubar``, ``J_stay``, the tracking flag, the time left, the
  role, and per candidate (the K nearest targets) its separation (L), smoothed velocity
  (u_rms), interception time (tau_eta), ``J`` (L) and whether the rule ranks it;
* action ``Discrete(K + 2)``: 0 track the nearest target, ``1 + j`` intercept candidate j,
  ``K + 1`` the baseline;
* reward ``(dz - v_s dt_ctrl) / (u_rms T)`` per control interval (the return is chi_z);
  ``terminated`` never, ``truncated`` at the episode's end, whose ``info["chi_z"]`` is exact;
* ``info``: ``paper_action``, the paper's predictive rule's own choice (the kernel's), and
  ``action_mask`` (the valid actions), for the observation returned with it; after a step
  also ``mode`` and ``target``, what the step swam (``turbnav.swim.modes`` codes; the target
  index, -1 for none).

A policy that returns ``info["paper_action"]`` reproduces the workflow's ``pred`` run from
the same positions bit for bit, one that always returns 0 its ``greedy`` run
(``tests/test_rl_guided.py``). The vector environment's swimmers share the episode (one
start time, the targets'; truncated together; ``NEXT_STEP`` autoreset as
:class:`turbnav.rl.local_env.LocalVectorEnv`).

``gymnasium.make("turbnav/Guided-v0")`` with no arguments builds the built-in analytic flow's
target population at the first call of the process (500 baseline swimmers, the 100 best).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from turbnav.rl.features import CGA, SURF
from turbnav.rl.guided_batch import GuidedBatch
from turbnav.rl.guided_features import (
    CAND_DIM,
    CAND_TAU,
    CAND_VALID,
    HEAD_DIM,
    ROLE,
    TRACKING,
    obs_dim,
)

__all__ = [
    "DecisionVectorEnv",
    "GuidedEnv",
    "GuidedVectorEnv",
    "observation_space",
    "action_space",
]


def observation_space(K: int) -> spaces.Box:
    """The headings in [-1, 1], the flags in [0, 1], ``tau >= 0``, the rest unbounded."""
    d = obs_dim(K)
    low = np.full(d, -np.inf)
    high = np.full(d, np.inf)
    for part in (SURF, CGA):
        low[part] = -1.0
        high[part] = 1.0
    for f in (TRACKING, ROLE):
        low[f] = 0.0
        high[f] = 1.0
    base = HEAD_DIM + CAND_DIM * np.arange(K)
    low[base + CAND_TAU] = 0.0
    low[base + CAND_VALID] = 0.0
    high[base + CAND_VALID] = 1.0
    return spaces.Box(low, high, dtype=np.float64)


def action_space(K: int) -> spaces.Discrete:
    return spaces.Discrete(int(K) + 2)


def _reset_options(options):
    options = dict(options or {})
    unknown = set(options) - {"positions"}
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)} (allowed: positions)")
    return options.get("positions")


class GuidedEnv(gym.Env):
    """One guided swimmer (``turbnav/Guided-v0``). Keyword arguments: those of
    :class:`turbnav.rl.guided_batch.GuidedBatch` but ``n_swimmers``; with none, the
    built-in analytic flow at v_s = 0.89 u_rms with its baseline target population.
    ``reset(options={"positions": (3,) or (3, 1)})`` fixes the start position (simulation
    units)."""

    metadata = {"render_modes": []}

    def __init__(self, flow=None, card=None, **config):
        self.batch = GuidedBatch(flow, card, n_swimmers=1, **config)
        self.observation_space = observation_space(self.batch.K)
        self.action_space = action_space(self.batch.K)

    def _info(self):
        return {
            "t": self.batch.t,
            "paper_action": int(self.batch.paper_action[0]),
            "action_mask": self.batch.action_mask()[0],
        }

    def paper_action(self) -> int:
        """The paper's predictive rule's action at the current control time."""
        return int(self.batch.paper_action[0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        positions = _reset_options(options)
        if positions is not None:
            positions = np.asarray(positions, dtype=np.float64).reshape(3, 1)
        obs = self.batch.reset(rng=self.np_random, positions=positions)
        return obs[0].copy(), self._info()

    def step(self, action):
        obs, reward, done = self.batch.step(np.asarray(action).reshape(1))
        info = self._info()
        rec = self.batch.record
        info["mode"] = int(rec["mode"][0])
        info["target"] = int(rec["target"][0])
        if done:
            info["chi_z"] = float(self.batch.chi_z()[0])
        return obs[0].copy(), float(reward[0]), False, bool(done), info


class DecisionVectorEnv(VectorEnv):
    """The vector environment of a batch of deciding swimmers (guided or swarm): the batch
    class :attr:`batch_class` (``n_swimmers`` = ``num_envs``), the record fields
    :attr:`record_keys` in ``info`` after a step, ``reset`` options as
    :meth:`_reset_kwargs` reads them; ``NEXT_STEP`` autoreset, ``info["chi_z"]`` at the
    truncation."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    batch_class = None
    record_keys: tuple = ()

    def __init__(self, num_envs: int = 1, flow=None, card=None, **config):
        self.batch = self.batch_class(flow, card, n_swimmers=num_envs, **config)
        self.num_envs = self.batch.n
        self.single_observation_space = observation_space(self.batch.K)
        self.single_action_space = action_space(self.batch.K)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = False
        self._zeros = np.zeros(self.num_envs)
        self._false = np.zeros(self.num_envs, dtype=bool)
        self._true = np.ones(self.num_envs, dtype=bool)

    def _reset_kwargs(self, options) -> dict:
        """The batch's ``reset`` arguments of ``reset(options=...)``."""
        raise NotImplementedError

    def _infos(self, stepped: bool) -> dict:
        b = self.batch
        infos = {
            "paper_action": b.paper_action.copy(),
            "_paper_action": self._true.copy(),
            "action_mask": b.action_mask(),
            "_action_mask": self._true.copy(),
        }
        if stepped:
            rec = b.record
            for key in self.record_keys:
                infos[key] = rec[key].astype(np.int64)
                infos[f"_{key}"] = self._true.copy()
        return infos

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        kwargs = self._reset_kwargs(options)
        self._autoreset = False
        obs = self.batch.reset(rng=self.np_random, **kwargs)
        return obs.copy(), self._infos(False)

    def step(self, actions):
        if self._autoreset:
            self._autoreset = False
            obs = self.batch.reset(rng=self.np_random)
            infos = self._infos(False)
            return obs.copy(), self._zeros.copy(), self._false.copy(), self._false.copy(), infos
        obs, reward, done = self.batch.step(actions)
        infos = self._infos(True)
        if done:
            self._autoreset = True
            infos["chi_z"] = self.batch.chi_z()
            infos["_chi_z"] = self._true.copy()
        trunc = np.full(self.num_envs, done)
        return obs.copy(), reward.copy(), self._false.copy(), trunc, infos

    def step_arrays(self, actions):
        """The batch's own ``step`` (no copies, no autoreset)."""
        return self.batch.step(actions)


class GuidedVectorEnv(DecisionVectorEnv):
    """``num_envs`` guided swimmers against one target population, stepped together
    (module docstring); keyword arguments as :class:`GuidedEnv`.
    ``gymnasium.make_vec("turbnav/Guided-v0", num_envs=N)`` makes one."""

    batch_class = GuidedBatch
    record_keys = ("mode", "target")

    def _reset_kwargs(self, options) -> dict:
        return {"positions": _reset_options(options)}
