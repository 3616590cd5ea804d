"""Runs of the local strategies: a run spec in paper units, the integrator run, the dataset.

A run is one ensemble of swimmers with one local strategy (built-in or plug-in, see
:mod:`turbnav.swim.registry`) and parameter at one speed. The guided and swarm runs are in
:mod:`turbnav.swim.guided_runs` and :mod:`turbnav.swim.swarm_runs`; what all three share
(seeds, initial positions, the time window) in :mod:`turbnav.swim.runsetup`. Its dataset
follows the CF "orthogonal multidimensional" trajectory layout: dims ``(trajectory, time)``
with a 1-D ``time`` coordinate; ``trajectory`` carries ``cf_role: trajectory_id``.

Disk per run: 8 bytes x 3 positions + 4 bytes x 4 velocity/heading fields per swimmer and
control time, i.e. 40 bytes x N x n_times: 1000 swimmers x 653 times is 26 MB raw and 24 MB
in Zarr (measured on the default flow; zstd gains little on chaotic trajectories).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from turbnav import __version__
from turbnav.core.units import Units, fmt_value
from turbnav.swim.chi import chi_z
from turbnav.swim.registry import STRATEGY_CODES, local_strategy
from turbnav.swim.runsetup import (
    initial_positions,
    replicate_key,
    run_seed,
    run_window,
    speed_attrs,
    speed_text,
)

__all__ = [
    "STRATEGY_NAMES",
    "RunSpec",
    "strategy_arrays",
    "run_ensemble",
    "trajectory_dataset",
    "spec_dict",
]


#: name -> kernel code of every registered local strategy (a live view of the registry)
STRATEGY_NAMES = STRATEGY_CODES


@dataclass
class RunSpec:
    """One ensemble run, in paper units (converted with the flow card's :class:`Units`).

    ``strategy``: a registered local strategy; ``param`` its parameter in the registry's
    ``param_unit`` (theta_c in degrees for ``cga``, tau_surf in tau_eta for ``surf``),
    ignored for a strategy without one (``up``). ``duration_tau_eta=None`` runs over the
    whole stored flow.
    """

    strategy: str
    v_s: float  # u_rms
    param: float = 0.0  # in the strategy's param_unit (degree for cga, tau_eta for surf)
    n_swimmers: int = 1000
    seed: int = 0
    dt_ctrl_tau_eta: float = 0.05
    substeps: int = 10
    sampling: str = "every_step"
    duration_tau_eta: float | None = None
    extra: dict = field(default_factory=dict)
    #: the config's speed token (``turbnav.core.units.Speed.token``: "0.89", "1ueta"); None:
    #: the u_rms value. It names the run (file names, seeds), so "1ueta" and the equal speed
    #: in u_rms are different runs.
    speed: str | None = None
    #: initial-position replicate (0: the run of old, bit for bit; r >= 1: the seed key
    #: ``<key>/r<r>``, :func:`turbnav.swim.runsetup.replicate_key`, so independent positions)
    replicate: int = 0

    def key(self) -> str:
        p = fmt_value(self.param) if local_strategy(self.strategy).swept else "0"
        rep = f"-r{int(self.replicate)}" if self.replicate else ""
        return f"vs{speed_text(self)}/{self.strategy}-{p}{rep}"

    def seed_key(self) -> str:
        """The key of the run's seed stream: the run key of replicate 0
        (``vs<v_s>/<strategy>-<param>``), with ``/r<r>`` for replicate r >= 1."""
        p = fmt_value(self.param) if local_strategy(self.strategy).swept else "0"
        return replicate_key(f"vs{speed_text(self)}/{self.strategy}-{p}", self.replicate)

    def validate(self) -> None:
        s = local_strategy(self.strategy)
        if not self.v_s >= 0:
            raise ValueError(f"v_s = {self.v_s}: must be >= 0 (units of u_rms)")
        s.check_param(self.param)
        if int(self.n_swimmers) < 1:
            raise ValueError(f"n_swimmers = {self.n_swimmers}: must be >= 1")
        replicate_key("", self.replicate)  # an integer >= 0


def strategy_arrays(spec: RunSpec, units: Units, n: int):
    """Per-swimmer strategy code and parameter in simulation units."""
    s = local_strategy(spec.strategy)
    p = s.param_to_sim(spec.param, units)
    return np.full(n, s.code, dtype=np.int64), np.full(n, p, dtype=np.float64)


def run_ensemble(flow, card: dict, spec: RunSpec, threads=None, progress=True):
    """Integrate one ensemble on ``flow`` and return its trajectory ``xarray.Dataset``.

    ``flow`` implements the :mod:`turbnav.flows.fields` interface (a stored flow or an analytic
    one); ``card`` is its flow card (for unit conversion and chi_z). A strategy with
    ``draw_param`` (:class:`turbnav.swim.registry.LocalStrategy`) runs per-swimmer
    parameters drawn from the run's seed stream, kept in the variable ``strategy_param``.
    """
    from turbnav.swim.integrate import simulate

    spec.validate()
    units = Units.from_card(card)
    seq = run_seed(spec.seed, spec.seed_key())
    pos0 = initial_positions(spec.n_swimmers, flow.box_size, seq)
    code, param = strategy_arrays(spec, units, spec.n_swimmers)
    draw = local_strategy(spec.strategy).draw_param
    if draw is not None:  # per-swimmer parameters, from a child of the run's seed stream
        param = _drawn_params(draw, seq, spec.n_swimmers)
    t0, T = run_window(flow, spec, units)
    res = simulate(
        flow,
        pos0,
        units.speed(spec.v_s),
        T,
        units.time(spec.dt_ctrl_tau_eta),
        substeps=spec.substeps,
        strategy_code=code,
        strategy_param=param,
        sampling=spec.sampling,
        t_start=t0,
        threads=threads,
        progress=progress,
    )
    ds = trajectory_dataset(res, spec, units, card, seed_entropy=seq.entropy)
    if draw is not None:
        ds["strategy_param"] = (
            ("trajectory",),
            param,
            {"units": "simulation units", "long_name": "per-swimmer strategy parameter"},
        )
    return ds


def _drawn_params(draw, seq, n: int) -> np.ndarray:
    """``draw(rng, n)`` with ``rng`` on the first child of the run's seed stream ``seq``
    (independent of the initial positions, which use ``seq`` itself)."""
    param = np.asarray(draw(np.random.default_rng(seq.spawn(1)[0]), n), dtype=np.float64)
    if param.shape != (n,):
        raise ValueError(f"draw_param returned shape {param.shape} for {n} swimmers")
    return param


def trajectory_dataset(res, spec: RunSpec, units: Units, card: dict, seed_entropy=None):
    """Build the CF-style trajectory dataset from an integrator result."""
    import xarray as xr

    v_s, dt_ctrl, T, t_start = res.v_s, res.dt_ctrl, res.T, float(res.times[0])
    strategy = local_strategy(spec.strategy)

    times = np.asarray(res["times"])  # (n_rec,) including t_start and t_start + T
    pos = np.asarray(res["pos"])  # (n_rec, 3, N)
    vel = np.asarray(res["vel"])  # (n_rec, 3, N)
    nz = np.asarray(res["nz"])  # (n_rec, N)
    n = pos.shape[-1]
    chi = chi_z(pos[0, 2], pos[-1, 2], v_s, T, units.u_rms)
    uz = vel[:, 2, :] - v_s * nz
    length = {"units": "simulation length unit", "note": "unwrapped (never wrapped into the box)"}
    speed = {"units": "simulation length unit / time unit"}
    data_vars = {
        "x": (("trajectory", "time"), pos[:, 0].T, {**length, "long_name": "swimmer x"}),
        "y": (("trajectory", "time"), pos[:, 1].T, {**length, "long_name": "swimmer y"}),
        "z": (("trajectory", "time"), pos[:, 2].T, {**length, "long_name": "swimmer z (up)"}),
        "v_x": (
            ("trajectory", "time"),
            vel[:, 0].T.astype(np.float32),
            {**speed, "long_name": "swimmer velocity u + v_s n, x"},
        ),
        "v_y": (
            ("trajectory", "time"),
            vel[:, 1].T.astype(np.float32),
            {**speed, "long_name": "swimmer velocity, y"},
        ),
        "v_z": (
            ("trajectory", "time"),
            vel[:, 2].T.astype(np.float32),
            {**speed, "long_name": "swimmer velocity, z"},
        ),
        "n_z": (
            ("trajectory", "time"),
            nz.T.astype(np.float32),
            {"units": "1", "long_name": "heading z component"},
        ),
        "chi_z": (
            ("trajectory",),
            chi,
            {"units": "1", "long_name": "vertical velocity enhancement (paper Eq. 5)"},
        ),
        "mean_v_z": (
            ("time",),
            vel[:, 2].mean(axis=1),
            {**speed, "long_name": "ensemble mean v_z"},
        ),
        "mean_u_z": (
            ("time",),
            uz.mean(axis=1),
            {**speed, "long_name": "ensemble mean flow u_z at swimmers"},
        ),
        "strategy_code": (("trajectory",), np.full(n, strategy.code, np.int16), {}),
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
        "param_units": strategy.param_units_attr,
        **speed_attrs(spec, units),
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
    if spec.replicate:  # replicate 0 keeps the attributes of old (bit-identical outputs)
        attrs["replicate"] = int(spec.replicate)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def spec_dict(spec: RunSpec) -> dict:
    return asdict(spec)
