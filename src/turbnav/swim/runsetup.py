"""What every run driver (local, guided, swarm) does the same way in paper units: the speed
part of a run's key and its dataset attributes, the seed stream per run, uniform initial
positions, and the time window of a run on a flow.

NumPy only (no kernels), so reading these does not pull an integrator into a stage's code
digest.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from turbnav.core.units import Units, fmt_value

__all__ = [
    "speed_text",
    "speed_attrs",
    "replicate_key",
    "run_seed",
    "initial_positions",
    "run_window",
]


def speed_text(spec) -> str:
    """The speed part of a run's key: the config token, or the u_rms value."""
    return spec.speed if spec.speed else fmt_value(spec.v_s)


def speed_attrs(spec, units: Units) -> dict:
    """Speed attributes of a run dataset: u_rms and u_eta units and the config token."""
    return {
        "v_s_u_rms": float(spec.v_s),
        "v_s_u_eta": float(spec.v_s) * units.u_rms / units.u_eta,
        "speed": speed_text(spec),
    }


def replicate_key(key: str, replicate: int) -> str:
    """The seed key of replicate ``replicate`` of a run whose seed key is ``key``: ``key``
    itself for replicate 0 (so a run without replicates keeps its positions bit for bit),
    ``<key>/r<replicate>`` for replicate >= 1 (independent initial positions)."""
    r = int(replicate)
    if r != replicate or r < 0:
        raise ValueError(f"replicate must be an integer >= 0, got {replicate!r}")
    return key if r == 0 else f"{key}/r{r}"


def run_seed(base_seed: int, key: str) -> np.random.SeedSequence:
    """Independent, reproducible stream per run: the base seed plus a stable hash of the key.

    Independent initial positions per (v_s, strategy, parameter) keep target trajectories
    from different runs uncorrelated at t = 0 (the paper combines runs for diversity).
    """
    return np.random.SeedSequence([int(base_seed), zlib.crc32(key.encode())])


def initial_positions(n: int, box_size: float, seed) -> np.ndarray:
    """Uniform positions in the box, shape (3, n), float64, from a seeded generator."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, box_size, size=(3, int(n)))


def run_window(flow, spec, units: Units) -> tuple[float, float]:
    """Start time and duration (simulation units) of a run on ``flow``: the whole stored
    flow unless ``spec.duration_tau_eta`` is set; an unbounded (analytic) flow starts at
    0 and needs the duration. ``simulate`` truncates it to whole control intervals."""
    t0, t1 = (float(v) for v in flow.t_range)
    if spec.duration_tau_eta is None:
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise ValueError(
                "duration_tau_eta is required for a flow without a time range "
                "(an analytic flow): the run would never end"
            )
        return t0, t1 - t0
    return (t0 if math.isfinite(t0) else 0.0), units.time(spec.duration_tau_eta)
