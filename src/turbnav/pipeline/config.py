"""Workflow configuration: validation with clear messages, defaults, flow ensembles.

The workflow's config speaks the paper's units (speeds in u_rms, lengths in eta, times in
tau_eta, horizons in T_E). The flow card (simulation units) converts them
(:mod:`turbnav.core.units`). Every error is a :class:`~turbnav.core.errors.ConfigError`
naming the key and the allowed values. The schema (``workflow/schemas/config.schema.yaml``)
is the one home of the config's defaults: :func:`validate_config` fills them in, so rules
and jobs read every key directly. The flow checks run on a computed card are in
:mod:`turbnav.pipeline.flow_checks`.

The local strategies and their parameter grids (``local.<sweep_key>``) come from the
strategy registry (:mod:`turbnav.swim.registry`), plug-ins included: load the plug-ins
(config ``plugins``) before validating.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import yaml
from turbnav.core.errors import ConfigError
from turbnav.core.units import Speed, fmt_value
from turbnav.swim.modes import GUIDED_UNIT_KEYS
from turbnav.swim.registry import LOCAL_STRATEGIES, plugin_strategies, swept_strategies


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
    """Check ``config`` against the JSON schema and the cross-key rules; fill in defaults.

    Before the schema check, numbers that YAML 1.1 (PyYAML, Snakemake) reads as strings,
    such as ``1.0e6`` or ``1e-3`` (YAML 1.1 wants ``1.0e+6``), are converted in place to
    numbers wherever the schema expects a number; NaN and infinities are refused everywhere.
    Every key the schema gives a ``default`` and the config leaves out is set (in place) to
    that default, inside objects that exist or have a default themselves. The parameter grid
    of every registered local strategy (``local.<sweep_key>``, plug-ins included) is
    required.

    Raises :class:`ConfigError` listing every problem as ``config key <key>: <what is
    wrong> (allowed: ...)``. Returns the config (numbers converted, defaults set) when valid.
    """
    schema = with_strategy_grids(schema)
    _coerce_numbers(config, schema, ())
    problems = _nonfinite(config, ())
    problems.extend(_missing_plugin_grids(config))
    validator = _filling_validator(schema)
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
        problems.extend(_cross_checks(config, schema))
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return config


def _filling_validator(schema: dict):
    """A Draft 2020-12 validator that sets each missing property with a ``default`` (a copy)
    before validating it (the recipe of the jsonschema FAQ), so nested defaults of a block
    that is itself a default are filled too."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    check_properties = base.VALIDATORS["properties"]

    def properties(validator, props, instance, sub):
        if isinstance(instance, dict):
            for name, prop in props.items():
                if isinstance(prop, dict) and "default" in prop and name not in instance:
                    instance[name] = copy.deepcopy(prop["default"])
        yield from check_properties(validator, props, instance, sub)

    return jsonschema.validators.extend(base, {"properties": properties})(schema)


def schema_defaults(schema: dict, *keys: str) -> dict:
    """The defaults of the config block at ``keys`` (e.g. ``"flow", "checks"``), as
    :func:`validate_config` fills them into an empty block."""
    sub = schema
    for k in keys:
        sub = sub["properties"][k]
        if "$ref" in sub:
            sub = schema["$defs"][sub["$ref"].split("/")[-1]]
    block: dict = {}
    _filling_validator({**sub, "$defs": schema.get("$defs", {})}).validate(block)
    return block


def local_grids(local: dict) -> dict[str, list]:
    """``{strategy name: parameter values}`` of every registered local strategy, in
    registration order: its grid ``local.<sweep_key>``, or ``[0]`` for a strategy without a
    parameter (one run per speed)."""
    return {
        name: list(local[s.sweep_key]) if s.swept else [0] for name, s in LOCAL_STRATEGIES.items()
    }


def with_strategy_grids(schema: dict) -> dict:
    """``schema`` with ``local.<sweep_key>`` of every registered swept strategy that the
    schema file does not list (the plug-ins): a list of numbers within the strategy's
    ``param_min``/``param_max``, in its ``param_unit``."""
    local = schema["properties"]["local"]
    missing = [s for s in swept_strategies() if s.sweep_key not in local["properties"]]
    if not missing:
        return schema
    out = copy.deepcopy(schema)
    props = out["properties"]["local"]["properties"]
    for s in missing:
        items = {"type": "number", "minimum": s.param_min}
        if math.isfinite(s.param_max):
            items["maximum"] = s.param_max
        props[s.sweep_key] = {
            "type": "array",
            "minItems": 1,
            "uniqueItems": True,
            "items": items,
            "description": f"grid of {s.param_name} ({s.param_unit}) of the plug-in local "
            f"strategy {s.name!r}",
        }
    return out


def _missing_plugin_grids(config: dict) -> list[str]:
    """A plug-in strategy's grid ``local.<sweep_key>`` missing from the config, by name
    (the schema file lists the built-in grids as required)."""
    local = config.get("local") if isinstance(config.get("local"), dict) else {}
    return [
        f"config key local.{s.sweep_key}: required by the plug-in local strategy {s.name!r} "
        f"(module {s.heading.__module__}), its grid of {s.param_name} in {s.param_unit} "
        f"(allowed: a list of numbers, e.g. local.{s.sweep_key}: [...]; or drop the module "
        "from plugins)"
        for s in plugin_strategies()
        if s.swept and s.sweep_key not in local
    ]


_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _types(schema) -> set:
    t = schema.get("type", []) if isinstance(schema, dict) else []
    return {t} if isinstance(t, str) else set(t)


def _wants_number(schema) -> bool:
    t = _types(schema)
    return bool(t & {"number", "integer"}) and "string" not in t


def _coerce_numbers(node, schema, path, root=None):
    """Replace numeric strings by numbers where ``schema`` expects a number (in place)."""
    if not isinstance(schema, dict):
        return
    root = schema if root is None else root
    if "$ref" in schema and schema["$ref"].startswith("#/$defs/"):
        schema = root["$defs"][schema["$ref"].split("/")[-1]]
    if isinstance(node, dict):
        props = schema.get("properties", {})
        for k, v in list(node.items()):
            sub = props.get(k)
            if sub is None:
                continue
            node[k] = _coerced(v, sub)
            _coerce_numbers(node[k], sub, path + (k,), root)
    elif isinstance(node, list) and isinstance(schema.get("items"), dict):
        for i, v in enumerate(node):
            node[i] = _coerced(v, schema["items"])
            _coerce_numbers(node[i], schema["items"], path + (i,), root)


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


#: config lists whose values name files through :func:`fmt_value` (and the grid of every
#: swept local strategy, ``local.<sweep_key>``: :func:`file_named_lists`)
FILE_NAMED_LISTS = (
    ("local", "v_s"),
    ("guided", "v_s"),
    ("swarm", "v_s"),
    ("swarm", "p_target"),
    ("swarm", "T_p_T_E"),
)


def file_named_lists() -> tuple:
    return (
        FILE_NAMED_LISTS[:1]
        + tuple(("local", s.sweep_key) for s in swept_strategies())
        + (FILE_NAMED_LISTS[1:])
    )


def target_pool_strategies() -> list[str]:
    """The local strategies whose runs of a speed make its target pool and its optimum
    (rules ``targets``, ``speed_optimum``): the built-in ones. A plug-in's runs enter the
    summary tables and figures, never the guided and swarm stages, so adding one reruns
    none of those."""
    return [name for name, s in LOCAL_STRATEGIES.items() if not s.plugin]


def flow_checks_config(cfg: dict, name: str | None = None) -> dict:
    """``flow.checks`` of a validated config (of flow ``name`` in an ensemble)."""
    flow = flows_config(cfg)[name] if name is not None else cfg["flow"]
    return dict(flow["checks"])


def flows_config(cfg: dict) -> dict[str, dict]:
    """The flows of a config, ``{name: flow block}`` in config order.

    With no ``flows:`` list, the one ``flow:`` block (its group is its name). With a list,
    each entry is merged over ``flow:`` (nested blocks such as ``dns`` key by key), so an
    ensemble entry names only what differs, typically ``{name, group, dns: {seed: 2}}``;
    ``group`` (default ``ensemble``) names the set of flows whose statistics are pooled.
    """
    base = cfg["flow"]
    items = cfg.get("flows") or []
    if not items:
        return {base["name"]: {**base, "group": base.get("group") or base["name"]}}
    out = {}
    for it in items:
        merged = _merged(base, it)
        merged["group"] = it.get("group") or "ensemble"
        out[merged["name"]] = merged
    return out


def flow_groups(cfg: dict) -> dict[str, list[str]]:
    """``{group: [flow names]}`` in config order."""
    groups: dict[str, list[str]] = {}
    for name, f in flows_config(cfg).items():
        groups.setdefault(f["group"], []).append(name)
    return groups


def _merged(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def _cross_checks(cfg: dict, schema: dict | None = None) -> list[str]:
    out = []
    out.extend(_ensemble_checks(cfg, schema))
    if out:
        return out
    listed = bool(cfg.get("flows"))
    for i, flow in enumerate(flows_config(cfg).values()):  # in config order
        out.extend(_flow_checks(flow, f"flows[{i}]" if listed else "flow"))
    grids = local_grids(cfg["local"])
    pooled = target_pool_strategies()
    pool = cfg["swimmers"]["n_swimmers"] * sum(len(grids[n]) for n in pooled)
    if cfg["targets"]["n_target"] > pool:
        runs = " + ".join(
            f"len(local.{LOCAL_STRATEGIES[n].sweep_key})" if LOCAL_STRATEGIES[n].swept else "1"
            for n in pooled
        )
        out.append(
            f"config key targets.n_target: {cfg['targets']['n_target']} is larger than the "
            f"pool of baseline trajectories per v_s ({pool} = swimmers.n_swimmers x "
            f"({runs}); allowed: 1..pool)"
        )
    speeds, problems, parsed = _speed_checks(cfg)
    out.extend(problems)
    if not parsed:
        return out
    out.extend(_guided_checks(cfg, speeds, schema))
    for keys in file_named_lists():
        values = (cfg.get(keys[0]) or {}).get(keys[1]) or []
        seen = {}
        for i, v in enumerate(values):
            name = speeds[keys][i] if keys in speeds else fmt_value(v)
            if name in seen:
                j = seen[name]
                out.append(
                    f"config key {'.'.join(keys)}: values [{j}] = {values[j]!r} and "
                    f"[{i}] = {v!r} both map to the file name '{name}' (6 significant "
                    "digits); make them differ in the first 6 digits or drop one"
                )
            else:
                seen[name] = i
    return out


#: config keys that hold speeds (lists, then single values); each needs its unit
SPEED_LISTS = (
    ("local", "v_s"),
    ("local", "distributions_at"),
    ("guided", "v_s"),
    ("swarm", "v_s"),
)


SPEED_VALUES = (
    ("guided", "figures", "vz_at"),
    ("guided", "figures", "p_chi_at"),
    ("guided", "figures", "stats_at"),
    ("swarm", "fig5b", "v_s"),
)


def swarm_sizes(cfg: dict) -> list[int]:
    """The swarm sizes of a validated config, the main one first: ``swarm.n_swimmers`` as a
    list (null: ``[swimmers.n_swimmers]``, an integer: ``[it]``). The main size is drawn in
    Fig. 5 and the headline and its run paths carry no size; each other size is run too."""
    n = cfg["swarm"]["n_swimmers"]
    if n is None:
        return [int(cfg["swimmers"]["n_swimmers"])]
    return [int(v) for v in (n if isinstance(n, list) else [n])]


def swarm_variants(cfg: dict) -> list[str]:
    """The guided variants whose swarms run: ``swarm.variant`` first, then those of
    ``swarm.compare_variants`` (``swarm.variant`` itself once)."""
    sw = cfg["swarm"]
    return [sw["variant"]] + [v for v in sw["compare_variants"] if v != sw["variant"]]


def _speed_checks(cfg: dict):
    """Parse every speed of the config: ``({keys: [tokens]}, problems, all parsed)``; picks
    such as ``local.distributions_at`` must name speeds of ``local.v_s``."""
    tokens, problems = {}, []

    def get(keys):
        node = cfg
        for k in keys:
            node = (node or {}).get(k) if isinstance(node, dict) else None
        return node

    for keys in SPEED_LISTS + SPEED_VALUES:
        v = get(keys)
        if v is None:
            continue
        single = not isinstance(v, list)
        got = []
        for i, t in enumerate([v] if single else v):
            key = ".".join(keys) + ("" if single else f"[{i}]")
            try:
                got.append(Speed.parse(t, key).token)
            except ConfigError as e:
                problems.append(str(e))
        tokens[keys] = got
    if problems:
        return tokens, problems, False
    local = tokens[("local", "v_s")]
    labels = ", ".join(repr(t) for t in cfg["local"]["v_s"])
    for keys, why in (
        (("local", "distributions_at"), ""),
        (("guided", "v_s"), " (targets exist only there)"),
        (("swarm", "v_s"), " (the baseline of a speed comes from there)"),
    ):  # guided.figures speeds not simulated are named in the figure instead
        v = get(keys)
        for tok, text in zip(tokens.get(keys, []), v if isinstance(v, list) else [v]):
            if tok not in local:
                problems.append(
                    f"config key {'.'.join(keys)}: {text!r} is not in local.v_s{why} "
                    f"(allowed: {labels})"
                )
    return tokens, problems, True


def _ensemble_checks(cfg: dict, schema: dict | None) -> list[str]:
    """``flows:``: unique names, each merged flow valid as a ``flow:`` block, no JHTDB in a
    list (its rules serve one flow), ``guided.flows`` / ``swarm.flows`` naming flows and
    ``reynolds.groups`` naming groups."""
    items = cfg.get("flows") or []
    out = []
    names = [it["name"] for it in items]
    for n in sorted({n for n in names if names.count(n) > 1}):
        out.append(f"config key flows: the name {n!r} appears more than once (names are folders)")
    if out:
        return out
    flows = flows_config(cfg)
    if items and schema is not None and "$defs" in schema:
        import jsonschema

        sub = {**schema["$defs"]["flow"], "$defs": schema["$defs"]}
        validator = jsonschema.Draft202012Validator(sub)
        for i, name in enumerate(names):
            flow = flows[name]
            flow = {k: v for k, v in flow.items() if k != "group"}
            for err in validator.iter_errors(flow):
                out.append(
                    f"config key {_key(('flows', i) + tuple(err.absolute_path))}: {err.message} "
                    f"(the entry merged over flow:; allowed: {_allowed(err)})"
                )
            if flow["source"] == "jhtdb":
                out.append(
                    f"config key flows[{i}].source: 'jhtdb' serves a single flow (allowed in "
                    "flows: dns, store, single_scale; put a JHTDB flow in flow: with no flows "
                    "list)"
                )
    for stage in ("guided", "swarm"):
        sel = (cfg.get(stage) or {}).get("flows")
        for n in sel or []:
            if n not in flows:
                out.append(
                    f"config key {stage}.flows: {n!r} is not a flow (allowed: "
                    + ", ".join(flows)
                    + ")"
                )
    groups = (cfg.get("reynolds") or {}).get("groups")
    if groups is not None:
        known = flow_groups(cfg)
        for g in groups:
            if g not in known:
                out.append(
                    f"config key reynolds.groups: {g!r} is not a group of the flows list (allowed: "
                    + ", ".join(known)
                    + ")"
                )
    return out


def _flow_checks(flow: dict, key: str) -> list[str]:
    """Cross-key checks of one flow block; ``key``: its config key (``flow``, ``flows[i]``)."""
    out = []
    if flow["source"] == "dns" and "dns" not in flow:
        out.append(f"config key {key}.dns: required when {key}.source is 'dns'")
    if flow["source"] == "single_scale" and "single_scale" not in flow:
        out.append(f"config key {key}.single_scale: required when {key}.source is 'single_scale'")
    if flow["source"] == "store" and not (flow.get("store") or {}).get("path"):
        out.append(
            f"config key {key}.store.path: required when {key}.source is 'store' "
            "(path of a turbnav flow store)"
        )
    checks = flow["checks"]
    if (
        flow["source"] == "dns"
        and "dns" in flow
        and "short_flow" not in checks["override"]
        and flow["dns"]["duration_T_L"] < checks["min_duration_T_L"]
    ):
        out.append(
            f"config key {key}.dns.duration_T_L: {flow['dns']['duration_T_L']} is shorter "
            f"than {key}.checks.min_duration_T_L = {checks['min_duration_T_L']} (allowed: "
            f">= the minimum, or add 'short_flow' to {key}.checks.override)"
        )
    if flow["source"] == "dns" and "dns" in flow and "under_resolved" not in checks["override"]:
        kme = predicted_k_max_eta(flow["dns"])
        if kme < checks["min_k_max_eta"]:
            out.append(
                f"config key {key}.dns.nu: with n = {flow['dns']['n']}, nu = "
                f"{flow['dns']['nu']} and power = {flow['dns']['power']} the DNS will "
                f"have k_max eta = {kme:.3g} (eta = (nu^3/power)^(1/4): the stationary "
                f"dissipation equals the injected power), below "
                f"{key}.checks.min_k_max_eta = {checks['min_k_max_eta']} (allowed: raise "
                f"{key}.dns.nu or {key}.dns.n, or add 'under_resolved' to "
                f"{key}.checks.override)"
            )
    return out


def predicted_k_max_eta(dns: dict) -> float:
    """k_max eta of the embedded DNS before it runs: with constant power input P the
    stationary dissipation is P, so ``eta = (nu^3 / P)^(1/4)`` (the card measures it; within
    a few per cent of this on the shipped configs)."""
    from turbnav.flows.dns_params import dealias_k_max

    return dealias_k_max(int(dns["n"])) * (float(dns["nu"]) ** 3 / float(dns["power"])) ** 0.25


def swarm_variant_params(cfg: dict) -> dict[str, dict]:
    """The guided parameters of every variant a swarm may use (paper units): each of
    ``guided.variants``, and each swarm-only variant of ``swarm.variants``, whose keys
    override those of its ``base`` (a guided variant; default ``swarm.variant``), so that
    a remedy is one key over the paper's values and runs no guided job."""
    g = cfg["guided"]["variants"]
    sw = cfg.get("swarm") or {}
    out = dict(g)
    for name, over in (sw.get("variants") or {}).items():
        base = over.get("base", sw.get("variant"))
        out[name] = {**g.get(base, {}), **{k: v for k, v in over.items() if k != "base"}}
    return out


def _variant_unit_problems(key: str, var: dict) -> list[str]:
    out = []
    for stem, units in GUIDED_UNIT_KEYS.items():
        given = [f"{stem}_{u}" for u in units if f"{stem}_{u}" in var]
        if len(given) != 1:
            out.append(
                f"config key {key}: give exactly one of "
                + ", ".join(f"{stem}_{u}" for u in units)
                + f" (got {given or 'none'})"
            )
    return out


def _swarm_variant_checks(cfg: dict, schema: dict | None) -> list[str]:
    """swarm.variants: new names, an existing base, and (merged over the base) a valid
    guided variant; every problem names its key."""
    import jsonschema

    g = cfg["guided"]["variants"]
    sw = cfg.get("swarm") or {}
    out = []
    item = None
    if schema is not None:
        item = schema["properties"]["guided"]["properties"]["variants"]["additionalProperties"]
    merged = swarm_variant_params(cfg)
    for name, over in (sw.get("variants") or {}).items():
        key = f"swarm.variants.{name}"
        if name in g:
            out.append(f"config key {key}: {name!r} is a guided variant already; rename it")
            continue
        base = over.get("base", sw.get("variant"))
        if base not in g:
            out.append(
                f"config key {key}.base: {base!r} is not a guided variant (allowed: {', '.join(g)})"
            )
            continue
        if item is not None:
            for err in jsonschema.Draft202012Validator(item).iter_errors(merged[name]):
                out.append(f"config key {key}: {err.message}")
        out.extend(_variant_unit_problems(key, merged[name]))
    return out


def _guided_checks(cfg: dict, speeds: dict, schema: dict | None = None) -> list[str]:
    out = []
    g = cfg.get("guided")
    if not g:
        return out
    for name, var in g["variants"].items():
        out.extend(_variant_unit_problems(f"guided.variants.{name}", var))
    sw = cfg.get("swarm")
    if sw:
        out.extend(_swarm_variant_checks(cfg, schema))
        usable = list(swarm_variant_params(cfg))
        if sw["variant"] not in g["variants"]:
            out.append(
                f"config key swarm.variant: {sw['variant']!r} is not a "
                f"guided variant (allowed: {', '.join(g['variants'])})"
            )
        for i, v in enumerate(sw.get("compare_variants") or []):
            if v not in usable:
                out.append(
                    f"config key swarm.compare_variants[{i}]: {v!r} is not a guided or swarm "
                    f"variant (allowed: {', '.join(usable)})"
                )
        f5 = sw.get("fig5b")
        if f5 and sw["v_s"]:
            if speeds[("swarm", "fig5b", "v_s")][0] not in speeds[("swarm", "v_s")]:
                out.append(
                    f"config key swarm.fig5b.v_s: {f5['v_s']!r} is not in swarm.v_s "
                    f"(allowed: {sw['v_s']})"
                )
            for key, lst in (("p_target", "p_target"), ("T_p_T_E", "T_p_T_E")):
                if not any(math.isclose(f5[key], w, rel_tol=1e-9) for w in sw[lst]):
                    out.append(
                        f"config key swarm.fig5b.{key}: {f5[key]} is not in swarm.{lst} "
                        f"(allowed: {sw[lst]})"
                    )
    fig = g["figures"]
    if fig["variant"] is not None and fig["variant"] not in g["variants"]:
        out.append(
            f"config key guided.figures.variant: {fig['variant']!r} is not a variant "
            f"(allowed: {', '.join(g['variants'])})"
        )
    return out
