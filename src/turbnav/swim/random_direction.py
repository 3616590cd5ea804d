"""The local strategy "fixed random direction": each swimmer swims with its own fixed,
isotropically random heading over the whole run (the paper's Discussion: "including
trajectories with fixed random swimming directions could broaden the target population").

A heading may not keep state (:mod:`turbnav.swim.registry`), so the direction lives in the
swimmer's parameter: one float ``s`` in [0, 1) maps to the unit vector

    n_z = cos(theta) = 1 - 2 s,    phi = 2 pi frac(2**20 s),
    n = (sin(theta) cos(phi), sin(theta) sin(phi), cos(theta)).

For ``s`` uniform in [0, 1), ``n_z`` is uniform in [-1, 1] (Archimedes) and ``phi`` is
uniform in [0, 2 pi) and independent of ``n_z`` up to a resolution of 2**-20 in ``s`` (the
bits of ``s`` below 2**-20 set ``phi``, those above set ``n_z``; a float64 in [0, 1) keeps
32 or more bits below 2**-20), so ``n`` is uniform on the sphere. The heading reads neither
the flow velocity nor its gradient, so it is the same at every control time.

Importing this module registers the strategy ``random_dir`` (plug-in code
:data:`RANDOM_DIR_CODE`) as an *unlisted* one (``listed=False``): ordinary local runs through
:func:`turbnav.swim.runs.run_ensemble` and the plug-in kernels, with ``draw_param`` drawing
``s`` per swimmer from the run's own seed stream, but in no local sweep, Fig. 1 row or table
of the workflow (a study's rules produce its runs, config ``random_pool_study``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from turbnav.swim.registry import LocalStrategy, register

__all__ = ["RANDOM_DIR", "RANDOM_DIR_CODE", "direction_of", "draw_directions", "heading_random"]

#: the kernel code of ``random_dir`` (a plug-in code; the tests' example plug-ins use 101-102)
RANDOM_DIR_CODE = 120
#: 2**20: the factor whose fractional part gives the azimuth
_PHI_SCALE = 1048576.0


@njit(cache=True)
def heading_random(param, u, A, out):
    """The fixed heading of a swimmer with parameter ``param`` = s in [0, 1) (module
    docstring); ``u`` and ``A`` are not read."""
    cos_t = 1.0 - 2.0 * param
    if cos_t > 1.0:
        cos_t = 1.0
    elif cos_t < -1.0:
        cos_t = -1.0
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    w = param * _PHI_SCALE
    phi = 2.0 * math.pi * (w - math.floor(w))
    out[0] = sin_t * math.cos(phi)
    out[1] = sin_t * math.sin(phi)
    out[2] = cos_t


def direction_of(s) -> np.ndarray:
    """The headings ``(3, N)`` of parameters ``s`` (N,), the same formula as the kernel's
    :func:`heading_random`, in NumPy (for tables and tests)."""
    s = np.asarray(s, dtype=np.float64)
    cos_t = np.clip(1.0 - 2.0 * s, -1.0, 1.0)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    w = s * _PHI_SCALE
    phi = 2.0 * np.pi * (w - np.floor(w))
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t])


def draw_directions(rng, n: int) -> np.ndarray:
    """``n`` parameters uniform in [0, 1) from ``rng`` (a ``numpy.random.Generator``): the
    ``draw_param`` of ``random_dir``."""
    return rng.random(int(n))


RANDOM_DIR = register(
    LocalStrategy(
        "random_dir",
        RANDOM_DIR_CODE,
        r"$\mathbf{n}^{\rm rand}$",
        param_unit="none",
        heading=heading_random,
        listed=False,
        draw_param=draw_directions,
    )
)
