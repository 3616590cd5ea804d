"""The swarm (paper Sec. IV) as a multi-agent environment, ``turbnav/SwarmGuided-v0``: a
Gymnasium vector environment over the swarm's swimmers (:class:`SwarmVectorEnv`, the id's
vector entry point), and one learning swimmer inside a swarm that follows the paper's rule
(:class:`SwarmEnv`, the id's entry point), both over a
:class:`turbnav.rl.swarm_batch.SwarmBatch`.

Why a vector environment and not a PettingZoo ``ParallelEnv``: the swarm's agents are its
swimmers, all alive from the episode's start to its end, acting at the same control times;
what changes is their role (targets are elected among them every control time), which the
observation states (``role``) and the action mask follows (a target's action is ignored).
That is the array form of a vector environment: one numba call steps the whole swarm, with
no per-agent dictionaries (a ``ParallelEnv`` takes and returns one dict entry per agent,
Python per swimmer at every step, for 1000 swimmers), no extra dependency, and the policy
sharing of the usual training of swarms (one policy, each swimmer a sample). The coupling
breaks one assumption of a vector environment, stated here: the sub-environments are
**not independent** (one swarm: they reset together, at one start time, and are truncated
together; a swimmer's transition depends on the others' actions). Trainers that treat
sub-environments as a batch of one shared policy's experience, as the usual ones do, are
unaffected.

Spaces and info as :mod:`turbnav.rl.guided` (observation ``Box((25 + 9 K,))``, action
``Discrete(K + 2)``; ``info["paper_action"]`` the rule's own choice: with it every swimmer
swims :func:`turbnav.swim.swarm.simulate_swarm`'s run from the same start bit for bit,
``tests/test_rl_guided.py``); ``J`` is that of paper Eq. 11 over the horizon ``T_p``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from turbnav.rl.guided import DecisionVectorEnv, action_space, observation_space
from turbnav.rl.swarm_batch import SwarmBatch

__all__ = ["SwarmEnv", "SwarmVectorEnv"]


def _reset_options(options):
    options = dict(options or {})
    unknown = set(options) - {"t_start", "positions"}
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)} (allowed: t_start, positions)")
    return options.get("t_start"), options.get("positions")


class SwarmEnv(gym.Env):
    """Swimmer ``learner`` (default 0) of a swarm of ``n_swimmers`` (default 1000) learns;
    the others take the paper's rule (``paper_action``). Keyword arguments: those of
    :class:`turbnav.rl.swarm_batch.SwarmBatch`; with none, the built-in analytic flow at
    v_s = 2 u_rms, p_target 0.5, T_p = T_E. The learner's action is ignored while it is a
    target (its observation's ``role`` is 1). ``reset(options={"t_start": t, "positions":
    (3, N)})`` fixes the start of the whole swarm (simulation units)."""

    metadata = {"render_modes": []}

    def __init__(self, flow=None, card=None, n_swimmers: int = 1000, learner: int = 0, **config):
        self.batch = SwarmBatch(flow, card, n_swimmers=n_swimmers, **config)
        self.learner = int(learner)
        if not 0 <= self.learner < self.batch.n:
            raise ValueError(f"learner = {learner}: a swimmer index below {self.batch.n}")
        self.observation_space = observation_space(self.batch.K)
        self.action_space = action_space(self.batch.K)

    def _info(self):
        i = self.learner
        return {
            "t": self.batch.t,
            "paper_action": int(self.batch.paper_action[i]),
            "action_mask": self.batch.action_mask()[i],
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        t_start, positions = _reset_options(options)
        obs = self.batch.reset(rng=self.np_random, t_start=t_start, positions=positions)
        return obs[self.learner].copy(), self._info()

    def step(self, action):
        i = self.learner
        actions = self.batch.paper_action.copy()
        actions[i] = int(np.asarray(action).reshape(()))
        obs, reward, done = self.batch.step(actions)
        info = self._info()
        rec = self.batch.record
        info["mode"] = int(rec["mode"][i])
        info["target"] = int(rec["target"][i])
        if done:
            info["chi_z"] = float(self.batch.chi_z()[i])
        return obs[i].copy(), float(reward[i]), False, bool(done), info


class SwarmVectorEnv(DecisionVectorEnv):
    """The ``num_envs`` swimmers of one swarm, one sub-environment each (module docstring);
    keyword arguments as :class:`SwarmEnv` less ``learner``.
    ``gymnasium.make_vec("turbnav/SwarmGuided-v0", num_envs=N)`` makes one."""

    batch_class = SwarmBatch
    record_keys = ("mode", "target", "role")

    def __init__(self, num_envs: int = 1000, flow=None, card=None, **config):
        super().__init__(num_envs, flow, card, **config)

    def _reset_kwargs(self, options) -> dict:
        t_start, positions = _reset_options(options)
        return {"t_start": t_start, "positions": positions}
