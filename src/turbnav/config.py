"""Workflow configuration: validation with clear messages, and paper-unit conversion.

The workflow's config speaks the paper's units (speeds in u_rms, lengths in eta, times in
tau_eta, horizons in T_E). The flow card (simulation units) converts them. A researcher who
uses the library directly passes simulation units to the library functions and may use
:class:`Units` for the conversion.
"""
from __future__ import annotations

import math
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
    for k, word in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="),
                    ("exclusiveMaximum", "<")):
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

    Raises :class:`ConfigError` listing every problem as ``config key <key>: <what is
    wrong> (allowed: ...)``. Returns the config unchanged when valid.
    """
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema)
    problems = []
    for err in sorted(validator.iter_errors(config), key=lambda e: list(map(str, e.absolute_path))):
        allowed = _allowed(err)
        problems.append(f"config key {_key(err.absolute_path)}: {err.message}"
                        + (f" (allowed: {allowed})" if allowed else ""))
    if not problems:
        problems.extend(_cross_checks(config))
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return config


def _cross_checks(cfg: dict) -> list[str]:
    out = []
    flow = cfg["flow"]
    if flow["source"] == "dns" and "dns" not in flow:
        out.append("config key flow.dns: required when flow.source is 'dns'")
    if flow["source"] == "store" and not (flow.get("store") or {}).get("path"):
        out.append("config key flow.store.path: required when flow.source is 'store' "
                   "(path of a turbnav flow store)")
    loc = cfg["local"]
    pool = cfg["swimmers"]["n_swimmers"] * (1 + len(loc["theta_c_deg"]) + len(loc["tau_surf_tau_eta"]))
    if cfg["targets"]["n_target"] > pool:
        out.append(f"config key targets.n_target: {cfg['targets']['n_target']} is larger than the "
                   f"pool of baseline trajectories per v_s ({pool} = swimmers.n_swimmers x "
                   "(1 + len(theta_c_deg) + len(tau_surf_tau_eta)); allowed: 1..pool)")
    out.extend(_guided_checks(cfg))
    for v in loc.get("distributions_at", []):
        if not any(math.isclose(v, w, rel_tol=1e-9) for w in loc["v_s"]):
            out.append(f"config key local.distributions_at: {v} is not in local.v_s "
                       f"(allowed: {loc['v_s']})")
    return out


#: unit suffixes allowed for each guided parameter (see turbnav.guidance.GuidedParams)
GUIDED_UNIT_KEYS = {"r_track": ("eta", "L", "L_box"), "image_dz": ("eta", "L", "L_box"),
                    "aim_margin": ("eta", "L", "L_box"), "smoothing": ("tau_eta", "T_E", "T_L")}


def _guided_checks(cfg: dict) -> list[str]:
    out = []
    g = cfg.get("guided")
    if not g:
        return out
    local = cfg["local"]["v_s"]
    for v in g.get("v_s") or []:
        if not any(math.isclose(v, w, rel_tol=1e-9) for w in local):
            out.append(f"config key guided.v_s: {v} is not in local.v_s (targets exist only "
                       f"there; allowed: {local})")
    for name, var in g["variants"].items():
        for stem, units in GUIDED_UNIT_KEYS.items():
            given = [f"{stem}_{u}" for u in units if f"{stem}_{u}" in var]
            if len(given) != 1:
                out.append(f"config key guided.variants.{name}: give exactly one of "
                           + ", ".join(f"{stem}_{u}" for u in units)
                           + f" (got {given or 'none'})")
    fig = g.get("figures", {})
    if fig.get("variant") is not None and fig["variant"] not in g["variants"]:
        out.append(f"config key guided.figures.variant: {fig['variant']!r} is not a variant "
                   f"(allowed: {', '.join(g['variants'])})")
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
        return cls(u_rms=card["u_rms"], eta=card["eta"], tau_eta=card["tau_eta"],
                   u_eta=card["u_eta"], T_E=card["T_E"], box_size=card["box_size"])

    def speed(self, v_in_u_rms: float) -> float:
        return float(v_in_u_rms) * self.u_rms

    def time(self, t_in_tau_eta: float) -> float:
        return float(t_in_tau_eta) * self.tau_eta

    def length(self, l_in_eta: float) -> float:
        return float(l_in_eta) * self.eta
