"""Workflow configuration: validation with clear messages, and paper-unit conversion.

The workflow's config speaks the paper's units (speeds in u_rms, lengths in eta, times in
tau_eta, horizons in T_E). The flow card (simulation units) converts them. A researcher who
uses the library directly passes simulation units to the library functions and may use
:class:`Units` for the conversion.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import yaml


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the key and what is allowed."""


def load_schema(path: str | Path) -> dict:
    with open(path) as fh:
        return yaml.safe_load(fh)


def _key(path) -> str:
    parts = []
    for p in path:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        else:
            parts.append(("." if parts else "") + str(p))
    return "".join(parts) or "<top level>"


def _allowed(err) -> str:
    s = err.schema if isinstance(err.schema, dict) else {}
    bits = []
    if "enum" in s:
        bits.append("one of " + ", ".join(repr(v) for v in s["enum"]))
    if "type" in s:
        bits.append(f"type {s['type']}")
    for k, word in (
        ("minimum", ">="),
        ("exclusiveMinimum", ">"),
        ("maximum", "<="),
        ("exclusiveMaximum", "<"),
    ):
        if k in s:
            bits.append(f"{word} {s[k]}")
    if "multipleOf" in s:
        bits.append(f"a multiple of {s['multipleOf']}")
    if "minItems" in s:
        bits.append(f"at least {s['minItems']} item(s)")
    if "pattern" in s:
        bits.append(f"matching {s['pattern']}")
    if "properties" in s and err.validator == "additionalProperties":
        bits.append("known keys: " + ", ".join(sorted(s["properties"])))
    if s.get("description"):
        bits.append(s["description"])
    return "; ".join(bits)


def validate_config(config: dict, schema: dict) -> dict:
    """Check ``config`` against the JSON schema and the cross-key rules.

    Before the schema check, numbers that YAML 1.1 (PyYAML, Snakemake) reads as strings,
    such as ``1.0e6`` or ``1e-3`` (YAML 1.1 wants ``1.0e+6``), are converted in place to
    numbers wherever the schema expects a number; NaN and infinities are refused everywhere.

    Raises :class:`ConfigError` listing every problem as ``config key <key>: <what is
    wrong> (allowed: ...)``. Returns the config (numbers converted) when valid.
    """
    import jsonschema

    _coerce_numbers(config, schema, ())
    problems = _nonfinite(config, ())
    validator = jsonschema.Draft202012Validator(schema)
    for err in sorted(validator.iter_errors(config), key=lambda e: list(map(str, e.absolute_path))):
        allowed = _allowed(err)
        msg = err.message
        if err.validator == "type" and isinstance(err.instance, str) and _wants_number(err.schema):
            # numeric text (YAML 1.1 reads 1e6 and 1.0e6 as strings) was converted above
            msg += f" (the text {err.instance!r} is not a number)"
        problems.append(
            f"config key {_key(err.absolute_path)}: {msg}"
            + (f" (allowed: {allowed})" if allowed else "")
        )
    if not problems:
        problems.extend(_cross_checks(config))
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return config


_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _types(schema) -> set:
    t = schema.get("type", []) if isinstance(schema, dict) else []
    return {t} if isinstance(t, str) else set(t)


def _wants_number(schema) -> bool:
    t = _types(schema)
    return bool(t & {"number", "integer"}) and "string" not in t


def _coerce_numbers(node, schema, path):
    """Replace numeric strings by numbers where ``schema`` expects a number (in place)."""
    if not isinstance(schema, dict):
        return
    if isinstance(node, dict):
        props = schema.get("properties", {})
        for k, v in list(node.items()):
            sub = props.get(k)
            if sub is None:
                continue
            node[k] = _coerced(v, sub)
            _coerce_numbers(node[k], sub, path + (k,))
    elif isinstance(node, list) and isinstance(schema.get("items"), dict):
        for i, v in enumerate(node):
            node[i] = _coerced(v, schema["items"])
            _coerce_numbers(node[i], schema["items"], path + (i,))


def _coerced(v, schema):
    if isinstance(v, str) and _wants_number(schema) and _NUMBER.match(v.strip()):
        f = float(v)
        if "integer" in _types(schema) and f.is_integer() and "number" not in _types(schema):
            return int(f)
        return f
    return v


def _nonfinite(node, path) -> list[str]:
    if isinstance(node, bool):
        return []
    if isinstance(node, float) and not math.isfinite(node):
        return [
            f"config key {_key(path)}: {node!r} is not a finite number "
            "(NaN and infinities are not allowed anywhere in the config)"
        ]
    if isinstance(node, dict):
        return [m for k, v in node.items() for m in _nonfinite(v, path + (k,))]
    if isinstance(node, list):
        return [m for i, v in enumerate(node) for m in _nonfinite(v, path + (i,))]
    return []


#: config lists whose values name files through :func:`fmt_value`
FILE_NAMED_LISTS = (
    ("local", "v_s"),
    ("local", "theta_c_deg"),
    ("local", "tau_surf_tau_eta"),
    ("local", "distributions_at"),
    ("guided", "v_s"),
    ("swarm", "v_s"),
    ("swarm", "p_target"),
    ("swarm", "T_p_T_E"),
)

#: flow checks and the override names that waive them (``flow.checks.override``)
FLOW_CHECKS = {
    "short_flow": "the recorded flow is shorter than flow.checks.min_duration_T_L",
    "under_resolved": "k_max eta of the flow is below flow.checks.min_k_max_eta",
    "spinup_not_converged": "the DNS spin-up did not reach a stationary state",
}
DEFAULT_CHECKS = {"min_duration_T_L": 1.0, "min_k_max_eta": 1.0, "override": []}


def flow_checks_config(cfg: dict) -> dict:
    """``flow.checks`` with defaults filled in."""
    return {**DEFAULT_CHECKS, **(cfg.get("flow", {}).get("checks") or {})}


def _cross_checks(cfg: dict) -> list[str]:
    out = []
    flow = cfg["flow"]
    if flow["source"] == "dns" and "dns" not in flow:
        out.append("config key flow.dns: required when flow.source is 'dns'")
    if flow["source"] == "store" and not (flow.get("store") or {}).get("path"):
        out.append(
            "config key flow.store.path: required when flow.source is 'store' "
            "(path of a turbnav flow store)"
        )
    loc = cfg["local"]
    pool = cfg["swimmers"]["n_swimmers"] * (
        1 + len(loc["theta_c_deg"]) + len(loc["tau_surf_tau_eta"])
    )
    if cfg["targets"]["n_target"] > pool:
        out.append(
            f"config key targets.n_target: {cfg['targets']['n_target']} is larger than the "
            f"pool of baseline trajectories per v_s ({pool} = swimmers.n_swimmers x "
            "(1 + len(theta_c_deg) + len(tau_surf_tau_eta)); allowed: 1..pool)"
        )
    out.extend(_guided_checks(cfg))
    for v in loc.get("distributions_at", []):
        if not any(math.isclose(v, w, rel_tol=1e-9) for w in loc["v_s"]):
            out.append(
                f"config key local.distributions_at: {v} is not in local.v_s "
                f"(allowed: {loc['v_s']})"
            )
    for keys in FILE_NAMED_LISTS:
        values = (cfg.get(keys[0]) or {}).get(keys[1]) or []
        seen = {}
        for i, v in enumerate(values):
            name = fmt_value(v)
            if name in seen:
                j = seen[name]
                out.append(
                    f"config key {'.'.join(keys)}: values [{j}] = {values[j]!r} and "
                    f"[{i}] = {v!r} both map to the file name '{name}' (6 significant "
                    "digits); make them differ in the first 6 digits or drop one"
                )
            else:
                seen[name] = i
    checks = flow_checks_config(cfg)
    if (
        flow["source"] == "dns"
        and "dns" in flow
        and "short_flow" not in checks["override"]
        and flow["dns"]["duration_T_L"] < checks["min_duration_T_L"]
    ):
        out.append(
            f"config key flow.dns.duration_T_L: {flow['dns']['duration_T_L']} is shorter "
            f"than flow.checks.min_duration_T_L = {checks['min_duration_T_L']} (allowed: "
            ">= the minimum, or add 'short_flow' to flow.checks.override)"
        )
    if flow["source"] == "dns" and "dns" in flow and "under_resolved" not in checks["override"]:
        kme = predicted_k_max_eta(flow["dns"])
        if kme < checks["min_k_max_eta"]:
            out.append(
                f"config key flow.dns.nu: with n = {flow['dns']['n']}, nu = "
                f"{flow['dns']['nu']} and power = {flow['dns']['power']} the DNS will "
                f"have k_max eta = {kme:.3g} (eta = (nu^3/power)^(1/4): the stationary "
                f"dissipation equals the injected power), below "
                f"flow.checks.min_k_max_eta = {checks['min_k_max_eta']} (allowed: raise "
                "flow.dns.nu or flow.dns.n, or add 'under_resolved' to "
                "flow.checks.override)"
            )
    return out


def predicted_k_max_eta(dns: dict) -> float:
    """k_max eta of the embedded DNS before it runs: with constant power input P the
    stationary dissipation is P, so ``eta = (nu^3 / P)^(1/4)`` (the card measures it; within
    a few per cent of this on the shipped configs)."""
    from .dns import dealias_k_max

    return dealias_k_max(int(dns["n"])) * (float(dns["nu"]) ** 3 / float(dns["power"])) ** 0.25


def check_flow(card: dict, cfg: dict) -> dict:
    """The flow checks of a computed flow card against the config (the first job after the
    flow exists runs this; see ``workflow/rules/flow.smk``).

    Returns ``{"checks": {name: {...}}, "overrides": [names that failed and are waived]}``.
    Raises :class:`ConfigError` naming the config key for every check that fails and is not
    in ``flow.checks.override``, and always for a swimmer duration longer than the flow
    (``swimmers.duration_tau_eta``: nothing can be integrated beyond the stored flow).
    """
    checks = flow_checks_config(cfg)
    override = set(checks["override"])
    res, problems, waived = {}, [], []

    def one(name, key, value, threshold, ok, what):
        res[name] = {
            "key": key,
            "value": value,
            "threshold": threshold,
            "passed": bool(ok),
            "overridden": (not ok) and name in override,
        }
        if ok:
            return
        if name in override:
            waived.append(name)
        else:
            problems.append(
                f"config key {key}: {what} (allowed: fix the flow or add "
                f"'{name}' to flow.checks.override)"
            )

    dur = _finite_or_nan(card.get("duration_T_L"))
    one(
        "short_flow",
        "flow.checks.min_duration_T_L",
        dur,
        checks["min_duration_T_L"],
        dur >= checks["min_duration_T_L"],
        f"the flow lasts {dur:.3g} T_L, less than the minimum {checks['min_duration_T_L']} T_L "
        "(statistics over less than a large-eddy time are not stationary averages)",
    )
    kme = _finite_or_nan(card.get("k_max_eta"))
    one(
        "under_resolved",
        "flow.checks.min_k_max_eta",
        kme,
        checks["min_k_max_eta"],
        kme >= checks["min_k_max_eta"],
        f"k_max eta = {kme:.3g} is below {checks['min_k_max_eta']}: the grid does not resolve "
        "the dissipative scales (raise flow.dns.n or flow.dns.nu)",
    )
    conv = card.get("spinup_converged")
    if conv is not None:
        one(
            "spinup_not_converged",
            "flow.dns",
            bool(conv),
            True,
            bool(conv),
            "the DNS spin-up did not converge to a stationary state (see the flow log; "
            "raise the viscosity or the resolution)",
        )
    dur_sw = (cfg.get("swimmers") or {}).get("duration_tau_eta")
    flow_tau = _finite_or_nan(card.get("duration_tau_eta"))
    if dur_sw is not None:
        ok = dur_sw <= flow_tau * (1 + 1e-9)
        res["swimmer_duration"] = {
            "key": "swimmers.duration_tau_eta",
            "value": dur_sw,
            "threshold": flow_tau,
            "passed": ok,
            "overridden": False,
        }
        if not ok:
            problems.append(
                f"config key swimmers.duration_tau_eta: {dur_sw} tau_eta is longer "
                f"than the flow ({flow_tau:.4g} tau_eta) (allowed: <= the flow "
                "duration, or null for the whole flow)"
            )
    if problems:
        raise ConfigError("the flow does not pass its checks:\n  " + "\n  ".join(problems))
    return {"checks": res, "overrides": waived}


def _finite_or_nan(v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f if math.isfinite(f) else math.nan


#: unit suffixes allowed for each guided parameter (see turbnav.guidance.GuidedParams)
GUIDED_UNIT_KEYS = {
    "r_track": ("eta", "L", "L_box"),
    "image_dz": ("eta", "L", "L_box"),
    "aim_margin": ("eta", "L", "L_box"),
    "smoothing": ("tau_eta", "T_E", "T_L"),
}


def _guided_checks(cfg: dict) -> list[str]:
    out = []
    g = cfg.get("guided")
    if not g:
        return out
    local = cfg["local"]["v_s"]
    for v in g.get("v_s") or []:
        if not any(math.isclose(v, w, rel_tol=1e-9) for w in local):
            out.append(
                f"config key guided.v_s: {v} is not in local.v_s (targets exist only "
                f"there; allowed: {local})"
            )
    for name, var in g["variants"].items():
        for stem, units in GUIDED_UNIT_KEYS.items():
            given = [f"{stem}_{u}" for u in units if f"{stem}_{u}" in var]
            if len(given) != 1:
                out.append(
                    f"config key guided.variants.{name}: give exactly one of "
                    + ", ".join(f"{stem}_{u}" for u in units)
                    + f" (got {given or 'none'})"
                )
    sw = cfg.get("swarm")
    if sw:
        if sw.get("variant", "paper") not in g["variants"]:
            out.append(
                f"config key swarm.variant: {sw.get('variant', 'paper')!r} is not a "
                f"guided variant (allowed: {', '.join(g['variants'])})"
            )
        for v in sw["v_s"]:
            if not any(math.isclose(v, w, rel_tol=1e-9) for w in local):
                out.append(
                    f"config key swarm.v_s: {v} is not in local.v_s (the baseline of "
                    f"a speed comes from there; allowed: {local})"
                )
        f5 = sw.get("fig5b")
        if f5 and sw["v_s"]:
            for key, lst in (("v_s", "v_s"), ("p_target", "p_target"), ("T_p_T_E", "T_p_T_E")):
                if not any(math.isclose(f5[key], w, rel_tol=1e-9) for w in sw[lst]):
                    out.append(
                        f"config key swarm.fig5b.{key}: {f5[key]} is not in swarm.{lst} "
                        f"(allowed: {sw[lst]})"
                    )
    fig = g.get("figures", {})
    if fig.get("variant") is not None and fig["variant"] not in g["variants"]:
        out.append(
            f"config key guided.figures.variant: {fig['variant']!r} is not a variant "
            f"(allowed: {', '.join(g['variants'])})"
        )
    return out


def fmt_value(v: float) -> str:
    """Stable text of a parameter value for file names (no float noise: 0.1+0.2 -> '0.3')."""
    return f"{float(v):.6g}"


@dataclass(frozen=True)
class Units:
    """Conversion between paper units and simulation units, from a flow card."""

    u_rms: float
    eta: float
    tau_eta: float
    u_eta: float
    T_E: float
    box_size: float

    @classmethod
    def from_card(cls, card: dict) -> "Units":
        return cls(
            u_rms=card["u_rms"],
            eta=card["eta"],
            tau_eta=card["tau_eta"],
            u_eta=card["u_eta"],
            T_E=card["T_E"],
            box_size=card["box_size"],
        )

    def speed(self, v_in_u_rms: float) -> float:
        return float(v_in_u_rms) * self.u_rms

    def time(self, t_in_tau_eta: float) -> float:
        return float(t_in_tau_eta) * self.tau_eta

    def length(self, l_in_eta: float) -> float:
        return float(l_in_eta) * self.eta
