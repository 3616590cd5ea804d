"""Pinned outputs of the paper's guided and swarm rules on small analytic set-ups.

``tests/data/paper_rule_digests.json`` holds SHA-256 digests of every record array of the
runs below, written by the code of commit 8a08aba (before the swarm remedies of issue 24
existed). ``tests/test_swarm_remedies.py`` reruns them with today's code and every remedy
off and requires the same digests: the remedies' code paths leave the paper rule bit for
bit. Regenerate (only after a deliberate change of the paper rule) with::

    python tests/paper_rule_reference.py --write

Digests are of the raw bytes, so they are specific to the floating-point results of this
machine's compiled kernels: the file records the CPU they were written on (``_host_cpu``),
and the test compares them only on a CPU of the same name and features (elsewhere other
vector widths in libm could change the last bits and, through a decision, a trajectory).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from turbnav.flows.analytic import random_modes
from turbnav.flows.fields import ModeFlow
from turbnav.swim import guidance as G
from turbnav.swim import headings as S
from turbnav.swim import swarm as W
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import GREEDY, PRED

L = 2 * np.pi
DIGESTS = Path(__file__).parent / "data" / "paper_rule_digests.json"
KW = dict(T_E=0.6, baseline_code=S.SURF, baseline_param=0.3, substeps=4, t_start=0.0)
ARRAYS = ("pos", "vel", "n", "mode", "target", "R", "Rz_over_R", "tau", "ubar", "role")


def setup(n=150, seed=3, amplitude=2.0, image_dz=math.inf):
    """A strong random-mode flow (interceptions pay), uniform initial positions and guided
    parameters with a non-zero aim margin."""
    flow = ModeFlow(random_modes(24, 3, seed=seed, amplitude=amplitude, omega=1.0), L)
    pos0 = np.random.default_rng(seed).uniform(0, L, (3, n))
    params = GuidedParams(
        r_track=0.15,
        image_dz=image_dz,
        aim_margin=0.15,
        smoothing_time=0.3,
        n_candidates=20,
        reaim=True,
    )
    return flow, pos0, params


def swarm_runs(params_of=lambda p: p):
    """The pinned swarm runs; ``params_of`` maps the paper's GuidedParams to those run."""
    flow, pos0, params = setup()
    p = params_of(params)
    out = {
        "swarm_p0.5": W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, p, 0.5, 1.0, **KW),
        "swarm_p0.3": W.simulate_swarm(flow, pos0, 2.0, 1.0, 0.05, p, 0.3, 0.5, **KW),
    }
    flow2, pos2, params2 = setup(n=120, seed=5, image_dz=1.0)
    out["swarm_image_rule"] = W.simulate_swarm(
        flow2, pos2, 1.0, 1.0, 0.05, params_of(params2), 0.4, 1.0, stay="remaining", **KW
    )
    return out


def _targets(T, dt, M=80, seed=7):
    rng = np.random.default_rng(seed)
    times = np.arange(int(round(T / dt)) + 1) * dt
    start = rng.uniform(0, L, (3, M))
    v = rng.normal(size=(3, M)) * 0.5
    v[2] += 0.8
    pos = start[None] + times[:, None, None] * v[None]
    return G.TargetPaths(times=times, pos=pos, vel=np.repeat(v[None], times.size, axis=0))


def guided_runs(params_of=lambda p: p):
    """The pinned guided runs (greedy and predictive against moving targets)."""
    flow, pos0, params = setup(n=100)
    p = params_of(params)
    T, dt = 1.0, 0.05
    tg = _targets(T, dt)
    return {
        f"guided_{name}": G.simulate_guided(flow, pos0, 1.0, T, dt, tg, p, code, **KW)
        for name, code in (("greedy", GREEDY), ("pred", PRED))
    }


def host_cpu() -> dict:
    """The CPU that numba compiles for here (LLVM's name and a digest of its features): the
    digests hold only where the kernels compile to the same code."""
    import llvmlite.binding as llvm

    feats = llvm.get_host_cpu_features().flatten()
    return {
        "name": llvm.get_host_cpu_name(),
        "features": hashlib.sha256(feats.encode()).hexdigest(),
    }


def digests(runs: dict) -> dict:
    out = {}
    for name, res in runs.items():
        out[name] = {
            key: hashlib.sha256(np.ascontiguousarray(res[key]).tobytes()).hexdigest()
            for key in ARRAYS
            if key in res
        }
        out[name]["summary_final_z_mean"] = float(np.mean(res["pos"][-1, 2]))
    return out


def all_runs(params_of=lambda p: p) -> dict:
    return {**swarm_runs(params_of), **guided_runs(params_of)}


if __name__ == "__main__":
    d = digests(all_runs())
    d["_host_cpu"] = host_cpu()
    if "--write" in sys.argv:
        DIGESTS.write_text(json.dumps(d, indent=1, sort_keys=True) + "\n")
        print(f"wrote {DIGESTS}")
    else:
        print(json.dumps(d, indent=1))
