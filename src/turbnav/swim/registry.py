"""The one registry of local (baseline) strategies: name, kernel code, parameter and unit.

Every rule, figure, table, fit and the JHTDB jobs read the strategies from here, so a name
list is never repeated elsewhere. A local strategy is a heading chosen from the flow at the
swimmer alone (paper Eqs. 2-4); its one parameter is swept over the grid given in the
workflow config under ``local.<sweep_key>`` (in the unit ``param_unit``), and the best value
per speed is its optimum. The baseline of the guided and swarm stages is the better of the
optimised strategies marked ``baseline``.

Plug-ins: a researcher's own module (``mystrategies.py`` on ``sys.path`` or in the working
directory) defines a numba heading function and registers a :class:`LocalStrategy` with
``heading=`` that function when it is imported; the workflow names the module in its config
(``plugins: [mystrategies]``) and :func:`load_plugins` imports it. The strategy then runs in
the same integrator kernels as the built-in ones (:mod:`turbnav.swim.plugin_kernels`) and gets
the sweeps, optimum, figure rows and tables of the built-in ones. The heading contract::

    @numba.njit(cache=True)
    def heading(param, u, A, out):
        # param: float, the strategy parameter in simulation units (param_to_sim);
        # u: float64[3], the flow velocity at the swimmer (simulation units);
        # A: float64[9], A[3*i + j] = du_i/dx_j (1/time), valid only with
        #    needs_gradient=True (else it holds an earlier sample);
        # out: float64[3], write the unit heading vector here (no allocation)

It is called once per swimmer and control time inside a ``prange`` over swimmers, so it must
not allocate or keep state; the heading is held over the control interval. Plug-in codes are
``>= FIRST_PLUGIN_CODE`` (codes below are the built-in and guided ones). A plug-in cannot be
the baseline of the guided and swarm stages (their kernels run the built-in headings only).

Unlisted strategies (``listed=False``): a study's own local strategy, run by
:func:`turbnav.swim.runs.run_ensemble` and the plug-in kernels like any plug-in, but kept
out of :data:`LOCAL_STRATEGIES` and so out of every rule, sweep, figure and table that lists
the local strategies (:func:`local_strategy` and :func:`by_code` still find it). A strategy
whose parameter differs per swimmer (a heading that must not keep state can only read its
swimmer's parameter) gives ``draw_param``: ``run_ensemble`` draws the parameters from the
run's own seed stream.

This module holds data only (no numba): reading it does not pull any kernel into a stage's
code digest.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from turbnav.core.errors import ConfigError

__all__ = [
    "LocalStrategy",
    "LOCAL_STRATEGIES",
    "STRATEGY_CODES",
    "local_strategy",
    "local_names",
    "swept_strategies",
    "baseline_names",
    "by_code",
    "register",
    "plugin_strategies",
    "load_plugins",
    "PARAM_UNITS",
    "FIRST_PLUGIN_CODE",
    "MAX_CODE",
]

#: parameter units a strategy may declare, converted to simulation units by
#: :meth:`LocalStrategy.param_to_sim`: ``none`` (no parameter, 0), ``degree`` (to radians),
#: ``tau_eta`` (a time), ``eta`` (a length), ``1`` (dimensionless, passed unchanged)
PARAM_UNITS = ("none", "degree", "tau_eta", "eta", "1")

#: codes of plug-in strategies start here (0..2 built-in local, 3.. guided and swarm)
FIRST_PLUGIN_CODE = 100
#: largest strategy code (the run datasets store it as int16)
MAX_CODE = 32767


@dataclass(frozen=True)
class LocalStrategy:
    """One local strategy.

    ``name``: its name in config, file names (``<name>-<param>.zarr``) and tables.
    ``code``: the kernel's strategy code (``turbnav.swim.headings``).
    ``label``: legend text (matplotlib mathtext).
    ``param_name``: the parameter's name (``"theta_c"``), None for a strategy without one.
    ``param_unit``: the config unit of the parameter, one of :data:`PARAM_UNITS`.
    ``sweep_key``: the config key under ``local:`` with the parameter grid (None: no
    parameter, one run per speed with parameter 0).
    ``param_min``/``param_max``: allowed parameter values (config units, inclusive).
    ``needs_gradient``: whether the heading reads the velocity gradient A.
    ``baseline``: whether its optimum is a candidate for the baseline of later stages.
    ``heading``: a plug-in's numba heading function ``heading(param, u, A, out)`` (module
    docstring); None for the built-in strategies, which ``turbnav.swim.headings.heading``
    dispatches by code.
    ``listed``: False keeps the strategy out of :data:`LOCAL_STRATEGIES` (module docstring).
    ``draw_param``: None (every swimmer runs ``RunSpec.param``), or a function
    ``draw_param(rng, n) -> float64[n]``, the per-swimmer parameters in simulation units
    from ``rng`` (a ``numpy.random.Generator`` of the run's seed stream).
    """

    name: str
    code: int
    label: str
    param_name: str | None = None
    param_unit: str = "none"
    sweep_key: str | None = None
    param_min: float = 0.0
    param_max: float = math.inf
    needs_gradient: bool = False
    baseline: bool = False
    heading: object = None
    listed: bool = True
    draw_param: object = None

    @property
    def swept(self) -> bool:
        return self.sweep_key is not None

    @property
    def plugin(self) -> bool:
        """Whether the heading is a plug-in's function (not one of the built-in codes)."""
        return self.heading is not None

    @property
    def param_units_attr(self) -> str:
        """The ``param_units`` attribute of a run dataset: ``"degree (theta_c)"``, ``"none"``."""
        if self.param_name is None or self.param_unit == "none":
            return "none"
        return f"{self.param_unit} ({self.param_name})"

    def param_to_sim(self, value: float, units) -> float:
        """The parameter in simulation units (``units``: :class:`turbnav.core.units.Units`)."""
        if self.param_unit == "degree":
            return math.radians(float(value))
        if self.param_unit == "tau_eta":
            return units.time(float(value))
        if self.param_unit == "eta":
            return units.length(float(value))
        if self.param_unit == "1":
            return float(value)
        return 0.0

    def check_param(self, value: float) -> None:
        """ValueError naming the strategy, its parameter and the allowed range."""
        if not self.swept:
            return
        v = float(value)
        if not (self.param_min <= v <= self.param_max):
            hi = "" if math.isinf(self.param_max) else f"..{self.param_max:g}"
            raise ValueError(
                f"{self.param_name} = {v:g} {self.param_unit} for strategy {self.name!r}: "
                f"allowed {self.param_min:g}{hi}" + ("" if hi else " or more")
            )


LOCAL_STRATEGIES: dict[str, LocalStrategy] = {}
#: the registered strategies with ``listed=False`` (module docstring), by name
_UNLISTED: dict[str, LocalStrategy] = {}


class _StrategyCodes(Mapping):
    """Local strategy name -> kernel code, read from the registry at each access (so that a
    strategy registered after import is in it)."""

    def __getitem__(self, name):
        return LOCAL_STRATEGIES[name].code

    def __iter__(self):
        return iter(list(LOCAL_STRATEGIES))

    def __len__(self):
        return len(LOCAL_STRATEGIES)

    def __repr__(self):
        return repr(dict(self))


#: ``{"up": 0, "cga": 1, "surf": 2, ...}``: the code of every registered local strategy
STRATEGY_CODES: Mapping[str, int] = _StrategyCodes()


def register(strategy: LocalStrategy) -> LocalStrategy:
    """Add a strategy (its name and code must be new). Returns it.

    Registering an equal entry again (a module imported twice) returns the registered one.
    A plug-in (``heading`` set) needs a code in ``FIRST_PLUGIN_CODE..MAX_CODE`` and a numba
    function (``@njit``) as heading, and cannot be a baseline.
    """
    where = f"strategy {strategy.name!r}"
    if strategy.param_unit not in PARAM_UNITS:
        raise ValueError(
            f"{where}: param_unit {strategy.param_unit!r} (allowed: {', '.join(PARAM_UNITS)})"
        )
    if not strategy.name.isidentifier():
        raise ValueError(f"{where}: the name must be an identifier (it names files and rules)")
    if strategy.swept and strategy.param_name is None:
        raise ValueError(f"{where}: a swept strategy (sweep_key) needs a param_name")
    if strategy.plugin:
        if not (FIRST_PLUGIN_CODE <= strategy.code <= MAX_CODE):
            raise ValueError(
                f"{where}: a plug-in's code must lie in {FIRST_PLUGIN_CODE}..{MAX_CODE}, "
                f"got {strategy.code}"
            )
        if not hasattr(strategy.heading, "py_func"):
            raise ValueError(
                f"{where}: heading must be a numba function (@numba.njit), got {strategy.heading!r}"
            )
        if strategy.baseline:
            raise ValueError(
                f"{where}: a plug-in cannot be a baseline (the guided and swarm kernels run "
                "the built-in headings only)"
            )
    elif strategy.code >= FIRST_PLUGIN_CODE:
        raise ValueError(f"{where}: code {strategy.code} is a plug-in code but heading is None")
    if not strategy.listed and (strategy.swept or strategy.baseline):
        raise ValueError(f"{where}: an unlisted strategy has no sweep and is no baseline")
    home = LOCAL_STRATEGIES if strategy.listed else _UNLISTED
    if home.get(strategy.name) == strategy:
        return home[strategy.name]
    if strategy.name in LOCAL_STRATEGIES or strategy.name in _UNLISTED:
        raise ValueError(f"a local strategy named {strategy.name!r} is already registered")
    if any(s.code == strategy.code for s in _all_strategies()):
        raise ValueError(f"strategy {strategy.name!r}: code {strategy.code} is taken")
    home[strategy.name] = strategy
    return strategy


def _all_strategies() -> list[LocalStrategy]:
    """Every registered strategy, listed ones first."""
    return [*LOCAL_STRATEGIES.values(), *_UNLISTED.values()]


def local_strategy(name: str) -> LocalStrategy:
    """The registered strategy ``name``, listed or not (ValueError naming the allowed names)."""
    try:
        return LOCAL_STRATEGIES[name] if name in LOCAL_STRATEGIES else _UNLISTED[name]
    except KeyError:
        raise ValueError(
            f"local strategy {name!r} unknown (allowed: {', '.join(LOCAL_STRATEGIES)})"
        ) from None


def local_names() -> list[str]:
    """Names of every registered local strategy, in registration order."""
    return list(LOCAL_STRATEGIES)


def swept_strategies() -> list[LocalStrategy]:
    """Strategies with a parameter grid (config ``local.<sweep_key>``)."""
    return [s for s in LOCAL_STRATEGIES.values() if s.swept]


def baseline_names() -> list[str]:
    """Strategies whose optimum may be the baseline (the better of them at each speed)."""
    return [s.name for s in LOCAL_STRATEGIES.values() if s.baseline]


def by_code(code: int) -> LocalStrategy:
    """The registered strategy with kernel code ``code``, listed or not (ValueError if none)."""
    for s in _all_strategies():
        if s.code == code:
            return s
    raise ValueError(f"no local strategy has code {code}")


def plugin_strategies() -> list[LocalStrategy]:
    """Registered plug-in strategies (``heading`` set), listed ones first, in registration
    order (the kernels of :mod:`turbnav.swim.plugin_kernels` run all of them)."""
    return [s for s in _all_strategies() if s.plugin]


def _module_files(module) -> list[Path]:
    """Source files of an imported module: the file, or every ``.py`` of a package."""
    file = getattr(module, "__file__", None)
    if file is None:
        raise ConfigError(f"plugins: module {module.__name__!r} has no source file")
    path = Path(file).resolve()
    if path.name == "__init__.py":
        return sorted(path.parent.rglob("*.py"))
    return [path]


def load_plugins(names) -> list[Path]:
    """Import the plug-in modules ``names`` (config key ``plugins``); return their source files.

    Each is a plain Python module (or package) importable from ``sys.path`` or the working
    directory (added to the end of ``sys.path`` if missing); importing it registers its
    strategies with :func:`register`. Importing twice is harmless. The returned files (for the
    stage code digests) are resolved paths, one per module file, in the order of ``names``.
    """
    if names is None:
        return []
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, (list, tuple)):
        raise ConfigError(
            f"config key plugins: {names!r} is not a list of module names (e.g. [mystrategies])"
        )
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    files: list[Path] = []
    for name in names:
        if not isinstance(name, str) or not all(p.isidentifier() for p in name.split(".")):
            raise ConfigError(f"plugins: {name!r} is not a module name (e.g. mystrategies)")
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name is not None and name.split(".")[0] != e.name.split(".")[0]:
                raise  # the plug-in itself imports something missing: keep that message
            raise ConfigError(
                f"plugins: module {name!r} not found (searched sys.path and the working "
                f"directory {cwd}); put {name.split('.')[0]}.py there or install it"
            ) from None
        for f in _module_files(module):
            if f not in files:
                files.append(f)
    return files


# The paper's three (Eqs. 2-4); codes as in turbnav.swim.headings.
register(LocalStrategy("up", 0, r"$\mathbf{n}^{\rm up}$"))
register(
    LocalStrategy(
        "cga",
        1,
        r"$\mathbf{n}^{\rm CGA}$",
        param_name="theta_c",
        param_unit="degree",
        sweep_key="theta_c_deg",
        param_min=0.0,
        param_max=90.0,
        needs_gradient=True,
        baseline=True,
    )
)
register(
    LocalStrategy(
        "surf",
        2,
        r"$\mathbf{n}^{\rm surf}$",
        param_name="tau_surf",
        param_unit="tau_eta",
        sweep_key="tau_surf_tau_eta",
        param_min=0.0,
        needs_gradient=True,
        baseline=True,
    )
)
