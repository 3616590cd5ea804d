"""Swimmer ensembles: initial positions, a run of the integrator, the trajectory dataset.

A run is one ensemble of swimmers with one strategy and parameter at one speed. Its dataset
follows the CF "orthogonal multidimensional" trajectory layout: dims ``(trajectory, time)``
with a 1-D ``time`` coordinate; ``trajectory`` carries ``cf_role: trajectory_id``.

Disk per run: 8 bytes x 3 positions + 4 bytes x 4 velocity/heading fields per swimmer and
control time, i.e. 40 bytes x N x n_times: 1000 swimmers x 653 times is 26 MB raw and 24 MB
in Zarr (measured on the default flow; zstd gains little on chaotic trajectories).
"""
from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from . import __version__
from .config import Units, fmt_value
from .integrate import chi_z

from .strategies import CGA, SURF, UP  # noqa: E402

STRATEGY_NAMES = {"up": UP, "cga": CGA, "surf": SURF}


@dataclass
class RunSpec:
    """One ensemble run, in paper units (converted with the flow card's :class:`Units`).

    ``param`` is theta_c in degrees for ``cga``, tau_surf in tau_eta for ``surf`` and ignored
    for ``up``. ``duration_tau_eta=None`` runs over the whole stored flow.
    """

    strategy: str
    v_s: float                       # u_rms
    param: float = 0.0               # degrees (cga) or tau_eta (surf)
    n_swimmers: int = 1000
    seed: int = 0
    dt_ctrl_tau_eta: float = 0.05
    substeps: int = 10
    sampling: str = "every_step"
    duration_tau_eta: float | None = None
    extra: dict = field(default_factory=dict)

    def key(self) -> str:
        p = "0" if self.strategy == "up" else fmt_value(self.param)
        return f"vs{fmt_value(self.v_s)}/{self.strategy}-{p}"

    def validate(self) -> None:
        if self.strategy not in STRATEGY_NAMES:
            raise ValueError(f"strategy {self.strategy!r} unknown (allowed: "
                             f"{', '.join(STRATEGY_NAMES)})")
        if not self.v_s >= 0:
            raise ValueError(f"v_s = {self.v_s}: must be >= 0 (units of u_rms)")
        if self.strategy == "cga" and not 0 <= self.param <= 90:
            raise ValueError(f"theta_c = {self.param} deg: allowed 0..90")
        if self.strategy == "surf" and not self.param >= 0:
            raise ValueError(f"tau_surf = {self.param} tau_eta: must be >= 0")
        if int(self.n_swimmers) < 1:
            raise ValueError(f"n_swimmers = {self.n_swimmers}: must be >= 1")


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


def strategy_arrays(spec: RunSpec, units: Units, n: int):
    """Per-swimmer strategy code and parameter in simulation units."""
    code = STRATEGY_NAMES[spec.strategy]
    if spec.strategy == "cga":
        p = np.deg2rad(spec.param)
    elif spec.strategy == "surf":
        p = units.time(spec.param)
    else:
        p = 0.0
    return np.full(n, code, dtype=np.int64), np.full(n, p, dtype=np.float64)


def run_ensemble(flow, card: dict, spec: RunSpec, threads=None, progress=True):
    """Integrate one ensemble on ``flow`` and return its trajectory ``xarray.Dataset``.

    ``flow`` implements the :mod:`turbnav.fields` interface (a stored flow or an analytic
    one); ``card`` is its flow card (for unit conversion and chi_z).
    """
    from .integrate import simulate

    spec.validate()
    units = Units.from_card(card)
    seq = run_seed(spec.seed, spec.key())
    pos0 = initial_positions(spec.n_swimmers, flow.box_size, seq)
    code, param = strategy_arrays(spec, units, spec.n_swimmers)
    t0, t1 = flow.t_range
    # simulate truncates the duration to a whole number of control intervals
    T = (t1 - t0) if spec.duration_tau_eta is None else units.time(spec.duration_tau_eta)
    res = simulate(flow, pos0, units.speed(spec.v_s), T, units.time(spec.dt_ctrl_tau_eta),
                   substeps=spec.substeps, strategy_code=code, strategy_param=param,
                   sampling=spec.sampling, t_start=t0, threads=threads, progress=progress)
    return trajectory_dataset(res, spec, units, card, seed_entropy=seq.entropy)


def trajectory_dataset(res, spec: RunSpec, units: Units, card: dict, seed_entropy=None):
    """Build the CF-style trajectory dataset from an integrator result."""
    import xarray as xr

    v_s, dt_ctrl, T, t_start = res.v_s, res.dt_ctrl, res.T, float(res.times[0])

    times = np.asarray(res["times"])            # (n_rec,) including t_start and t_start + T
    pos = np.asarray(res["pos"])                # (n_rec, 3, N)
    vel = np.asarray(res["vel"])                # (n_rec, 3, N)
    nz = np.asarray(res["nz"])                  # (n_rec, N)
    n = pos.shape[-1]
    chi = chi_z(pos[0, 2], pos[-1, 2], v_s, T, units.u_rms)
    uz = vel[:, 2, :] - v_s * nz
    length = {"units": "simulation length unit", "note": "unwrapped (never wrapped into the box)"}
    speed = {"units": "simulation length unit / time unit"}
    data_vars = {
        "x": (("trajectory", "time"), pos[:, 0].T, {**length, "long_name": "swimmer x"}),
        "y": (("trajectory", "time"), pos[:, 1].T, {**length, "long_name": "swimmer y"}),
        "z": (("trajectory", "time"), pos[:, 2].T, {**length, "long_name": "swimmer z (up)"}),
        "v_x": (("trajectory", "time"), vel[:, 0].T.astype(np.float32), {**speed, "long_name": "swimmer velocity u + v_s n, x"}),
        "v_y": (("trajectory", "time"), vel[:, 1].T.astype(np.float32), {**speed, "long_name": "swimmer velocity, y"}),
        "v_z": (("trajectory", "time"), vel[:, 2].T.astype(np.float32), {**speed, "long_name": "swimmer velocity, z"}),
        "n_z": (("trajectory", "time"), nz.T.astype(np.float32), {"units": "1", "long_name": "heading z component"}),
        "chi_z": (("trajectory",), chi, {"units": "1", "long_name": "vertical velocity enhancement (paper Eq. 5)"}),
        "mean_v_z": (("time",), vel[:, 2].mean(axis=1), {**speed, "long_name": "ensemble mean v_z"}),
        "mean_u_z": (("time",), uz.mean(axis=1), {**speed, "long_name": "ensemble mean flow u_z at swimmers"}),
        "strategy_code": (("trajectory",), np.full(n, STRATEGY_NAMES[spec.strategy], np.int16), {}),
    }
    coords = {
        "trajectory": ("trajectory", np.arange(n), {"cf_role": "trajectory_id"}),
        "time": ("time", times, {"units": "simulation time unit", "standard_name": "time"}),
    }
    attrs = {
        "featureType": "trajectory",
        "Conventions": "CF-1.10",
        "turbnav_version": __version__,
        "strategy": spec.strategy,
        "param": float(spec.param),
        "param_units": {"cga": "degree (theta_c)", "surf": "tau_eta (tau_surf)", "up": "none"}[spec.strategy],
        "v_s_u_rms": float(spec.v_s),
        "v_s": float(v_s),
        "u_rms": units.u_rms,
        "tau_eta": units.tau_eta,
        "eta": units.eta,
        "T": float(T),
        "T_tau_eta": float(T / units.tau_eta),
        "t_start": float(t_start),
        "dt_ctrl": float(dt_ctrl),
        "dt_ctrl_tau_eta": float(spec.dt_ctrl_tau_eta),
        "substeps": int(spec.substeps),
        "sampling": spec.sampling,
        "seed": int(spec.seed),
        "seed_entropy": str(seed_entropy),
        "run_key": spec.key(),
        "n_swimmers": int(n),
        "flow_Re_lambda": float(card.get("Re_lambda", float("nan"))),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def spec_dict(spec: RunSpec) -> dict:
    return asdict(spec)
