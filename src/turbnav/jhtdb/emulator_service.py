"""The JHTDB service's numerics over a turbnav flow store, for the emulator
(:mod:`turbnav.jhtdb.emulator`, whose docstring describes the methods, the coordinate and
time mapping): the client's metadata of the one dataset served (:func:`metadata_json`) and
the answers (:class:`StoreService`)."""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from turbnav.flows.fields import grid_eval
from turbnav.flows.storeflow import StoreFlow

__all__ = ["GRADIENT_SCHEMES", "MISSING", "StoreService", "metadata_json"]

TWO_PI = 2.0 * math.pi
#: the client's placeholder for a value the service did not fill
MISSING = -999.9
TESTING_TOKEN = "edu.jhu.pha.turbulence.testing-201406"
#: how sop=gradient is answered: the service's finite differences, or (rehearsals) the
#: derivative of the lag4 interpolant
GRADIENT_SCHEMES = ("fd4", "lag4")
FIELD_METHODS = ("none", "lag4")
GRADIENT_METHODS = ("fd4noint", "fd4lag4")
#: within this many frame intervals of a frame, a time is that frame (turbnav's TIME_SNAP)
TIME_SNAP = 1e-9


# the methods and limits of isotropic1024coarse as in the client's metadata (sciserver/giverny
# metadata/configs/jhtdb_config.json); bucket indices: grid points left and right of the cell
_SPATIAL_METHODS = {
    "none": [0, 1],
    "lag4": [1, 2],
    "lag6": [2, 3],
    "lag8": [3, 4],
    "m1q4": [1, 2],
    "m2q8": [3, 4],
    "fd4noint": [2, 3],
    "fd6noint": [3, 4],
    "fd8noint": [4, 5],
    "fd4lag4": [3, 4],
}
_OPERATOR_METHODS = {
    "field": ["none", "lag4", "lag6", "lag8", "m1q4", "m2q8"],
    "gradient": ["m1q4", "m2q8", "fd4noint", "fd6noint", "fd8noint", "fd4lag4"],
}


def metadata_json(dataset: str, n: int, t_lo: float, t_hi: float, n_frames: int) -> dict:
    """The client's metadata for one dataset: velocity on an ``n^3`` periodic 2 pi grid, times
    ``[t_lo, t_hi]`` (``n_frames`` frames), the isotropic1024coarse methods and limits."""
    feat = lambda code, name=None: {"code": code, "name": name or code, "description": None}  # noqa: E731
    space = {
        "lower": "0",
        "upper": "2pi",
        "n": int(n),
        "isPeriodic": True,
        "spacing": TWO_PI / int(n),
    }
    return {
        "name": "JHTDB (turbnav emulator: one dataset served from a flow store)",
        "description": "methods and limits of isotropic1024coarse, grid and times of the store",
        "pickled_metadata_filepath": "/nonexistent",
        "variables": [
            {
                **feat("velocity", "Velocity"),
                "component_codes": ["ux", "uy", "uz"],
                "cardinality": 3,
            }
        ],
        "spatial_operators": [
            feat(c, c.capitalize()) for c in ("field", "gradient", "hessian", "laplacian")
        ],
        "spatial_methods": [{**feat(c), "bucketIndices": b} for c, b in _SPATIAL_METHODS.items()],
        "temporal_methods": [feat("none"), feat("pchip")],
        "giverny_constants": {
            "maximum_processes": 128,
            "missing_value_placeholder": MISSING,
            "bytes_per_datapoint": 4,
            "max_cutout_size": 16.0,
            "max_local_cutout_size": 3072.0,
            "max_data_points": 2_000_000,
            "max_num_chunks": 262144,
            "decimals": 7,
            "pyJHTDB_testing_token": TESTING_TOKEN,
            "turbulence_email_address": "turbulence@lists.johnshopkins.edu",
        },
        "datasets": [
            {
                **feat(dataset),
                "storage": {"filepath": "/nonexistent/emulated.zarr", "chunks": [64, 64, 64]},
                "simulation": {
                    "tlims": {
                        "lower": repr(float(t_lo)),
                        "upper": repr(float(t_hi)),
                        "n": int(n_frames),
                        "isPeriodic": False,
                        "isDiscrete": False,
                        "timeIndexShift": {"getcutout": -1, "getdata": 0},
                    },
                    "xlims": dict(space),
                    "ylims": dict(space),
                    "zlims": dict(space),
                },
                "physicalVariables": [
                    {
                        **feat("velocity", "Velocity"),
                        "isPersistent": True,
                        "offsets": [{"code": "velocity", "coordinate": [0, 0, 0]}],
                        "spatialOperatorMethods": [
                            {"operator": op, "methods": m} for op, m in _OPERATOR_METHODS.items()
                        ],
                        "temporalMethods": ["none", "pchip"],
                    }
                ],
            }
        ],
    }


# ---------------------------------------------------------------------------------------------
# the service's numerics over a store
# ---------------------------------------------------------------------------------------------


class StoreService:
    """The answers of the service from a flow store (see the module docstring for the methods
    and the coordinate and time mapping). Not thread-safe: the emulator serialises calls.

    ``store``: a store path or an opened store (:func:`turbnav.flows.store.open_flow_store`).
    ``gradient_scheme``: ``"fd4"`` (the service's) or ``"lag4"`` (the rehearsal option of the
    module docstring).
    """

    def __init__(
        self, store, time_offset: float = 0.0, max_cached: int = 8, gradient_scheme: str = "fd4"
    ):
        if gradient_scheme not in GRADIENT_SCHEMES:
            raise ValueError(
                f"gradient_scheme {gradient_scheme!r}: one of {', '.join(GRADIENT_SCHEMES)}"
            )
        self.gradient_scheme = gradient_scheme
        self.flow = StoreFlow(store, max_cached_frames=max(8, int(max_cached)))
        self.n = self.flow.n
        self.m = int(self.flow.times.size)
        self.L = self.flow.box_size
        self.dt = float(self.flow.dt_frame)
        self.t_first = float(self.flow.t_first)
        self.time_offset = float(time_offset)
        #: store length units per dataset length unit
        self.scale = self.L / TWO_PI
        self._fd: OrderedDict[int, np.ndarray] = OrderedDict()
        self._max_cached = max(4, int(max_cached))
        self.frames_used = 0

    @property
    def t_range(self) -> tuple[float, float]:
        """Dataset times ``(first frame, last frame)``."""
        lo = self.t_first - self.time_offset
        return (lo, lo + (self.m - 1) * self.dt)

    # -- time ------------------------------------------------------------------------------
    def time_weights(self, tint: str, t: float) -> list[tuple[int, float]]:
        """``[(frame index, weight), ...]`` whose weighted sum of frames is the answer at
        dataset time ``t`` (``tint`` none or pchip)."""
        s = (float(t) + self.time_offset - self.t_first) / self.dt
        last = self.m - 1
        if tint == "none":
            return [(min(max(int(math.floor(s + 0.5)), 0), last), 1.0)]
        k = round(s)
        if abs(s - k) < TIME_SNAP or self.m == 1:
            return [(min(max(int(k), 0), last), 1.0)]
        j = min(max(int(math.floor(s)), 0), last - 1)
        w = s - j
        w2c = w * w * (w - 1.0)
        # weights of f_{j-1}, f_j, f_{j+1}, f_{j+2} in a + b w + c w^2 + d w^2 (w - 1)
        cm = -0.5 * w + 0.5 * w * w - 0.5 * w2c
        c0 = 1.0 - w * w + 1.5 * w2c
        c1 = 0.5 * w + 0.5 * w * w - 1.5 * w2c
        c2 = 0.5 * w2c
        if j == 0:  # f_{-1} = 2 f_0 - f_1
            c0, c1, cm = c0 + 2.0 * cm, c1 - cm, 0.0
        if j + 1 == last:  # f_{m} = 2 f_{m-1} - f_{m-2}
            c1, c0, c2 = c1 + 2.0 * c2, c0 - c2, 0.0
        out = []
        for jj, c in ((j - 1, cm), (j, c0), (j + 1, c1), (j + 2, c2)):
            if c != 0.0:
                out.append((jj, c))
        return out

    # -- space -----------------------------------------------------------------------------
    def _fd4(self, j: int) -> np.ndarray:
        """float32 (3 directions, 3 components, n, n, n): 4th-order centred differences
        ``d u_i / d x_d`` of frame ``j`` (store units), cached for a few frames."""
        if j in self._fd:
            self._fd.move_to_end(j)
            return self._fd[j]
        u = np.asarray(self.flow.frame(j), dtype=np.float64)
        dx = self.L / self.n
        out = np.empty((3, 3, self.n, self.n, self.n), dtype=np.float32)
        # frame axes (component, z, y, x): direction d = x, y, z is array axis 3, 2, 1
        for d, ax in enumerate((3, 2, 1)):
            p1, m1 = np.roll(u, -1, axis=ax), np.roll(u, 1, axis=ax)
            p2, m2 = np.roll(u, -2, axis=ax), np.roll(u, 2, axis=ax)
            out[d] = (8.0 * (p1 - m1) - (p2 - m2)) / (12.0 * dx)
        self._fd[j] = out
        while len(self._fd) > self._max_cached:
            self._fd.popitem(last=False)
        return out

    def _lag4(self, frame: np.ndarray, xs: np.ndarray) -> np.ndarray:
        # a one-frame window evaluated at its own time is the spatial scheme alone
        u, _ = grid_eval(
            np.ascontiguousarray(frame)[None],
            0.0,
            1.0,
            self.L,
            0.0,
            xs[:, 0],
            xs[:, 1],
            xs[:, 2],
            want_grad=False,
        )
        return u  # (3, N)

    def _lag4_gradient(self, frame: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """(N, 9) row-major ``A_ij = du_i/dx_j`` of the lag4 interpolant (store units)."""
        _, A = grid_eval(
            np.ascontiguousarray(frame)[None],
            0.0,
            1.0,
            self.L,
            0.0,
            xs[:, 0],
            xs[:, 1],
            xs[:, 2],
            want_grad=True,
        )
        return A.reshape(9, -1).T

    def _nearest(self, xs: np.ndarray):
        i = np.floor(xs * (self.n / self.L) + 0.5).astype(np.int64) % self.n
        return i[:, 2], i[:, 1], i[:, 0]

    def spatial(self, j: int, sop: str, sint: str, xs: np.ndarray) -> np.ndarray:
        """float64 (N, 3 or 9) of frame ``j`` at store positions ``xs`` (N, 3), store units."""
        self.frames_used += 1
        if sop == "field":
            frame = self.flow.frame(j)
            if sint == "lag4":
                return self._lag4(frame, xs).T
            iz, iy, ix = self._nearest(xs)
            return np.asarray(frame[:, iz, iy, ix], dtype=np.float64).T
        if self.gradient_scheme == "lag4":
            if sint == "fd4noint":
                iz, iy, ix = self._nearest(xs)
                xs = np.stack([ix, iy, iz], axis=1) * (self.L / self.n)
            return self._lag4_gradient(self.flow.frame(j), xs)
        fd = self._fd4(j)
        out = np.empty((xs.shape[0], 9))
        if sint == "fd4lag4":
            for d in range(3):
                out[:, d::3] = self._lag4(fd[d], xs).T
        else:
            iz, iy, ix = self._nearest(xs)
            for d in range(3):
                out[:, d::3] = np.asarray(fd[d][:, iz, iy, ix], dtype=np.float64).T
        return out

    def answer(self, sop: str, sint: str, tint: str, t: float, points) -> np.ndarray:
        """float32 (N, 3) velocity or (N, 9) gradient at dataset time ``t`` and dataset points
        (N, 3) (any values: taken modulo 2 pi), in dataset units."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        xs = np.mod(pts, TWO_PI) * self.scale
        acc = None
        for j, wgt in self.time_weights(tint, t):
            v = self.spatial(j, sop, sint, xs)
            acc = v * wgt if acc is None else acc + v * wgt
        if sop == "field":
            acc = acc / self.scale  # store velocity -> dataset velocity
        return acc.astype(np.float32)
