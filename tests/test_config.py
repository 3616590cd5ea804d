"""Config validation: bad values are refused with a message naming the key."""
import copy
from pathlib import Path

import pytest
import yaml

from turbnav.config import ConfigError, Units, fmt_value, load_schema, validate_config

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = load_schema(ROOT / "workflow/schemas/config.schema.yaml")


def default():
    with open(ROOT / "config/config.yaml") as fh:
        return yaml.safe_load(fh)


def test_shipped_configs_are_valid():
    validate_config(default(), SCHEMA)
    for name in ("smoke.yaml",):
        cfg = default()
        with open(ROOT / "config" / name) as fh:
            over = yaml.safe_load(fh)
        for k, v in over.items():
            cfg[k] = {**cfg[k], **v} if isinstance(v, dict) else v
        validate_config(cfg, SCHEMA)


@pytest.mark.parametrize("edit, key, allowed", [
    (lambda c: c["flow"]["dns"].update(n=-64), "flow.dns.n", ">= 8"),
    (lambda c: c["flow"]["dns"].update(n=33), "flow.dns.n", "multiple of 2"),
    (lambda c: c["flow"]["dns"].update(dt_store_tau_eta=0), "flow.dns.dt_store_tau_eta", "> 0"),
    (lambda c: c["flow"].update(source="ftp"), "flow.source", "'dns', 'store'"),
    (lambda c: c["local"].update(v_s=[]), "local.v_s", "at least 1"),
    (lambda c: c["local"].update(theta_c_deg=[30, 120]), "local.theta_c_deg[1]", "<= 90"),
    (lambda c: c["local"].update(tau_surf_tau_eta=[-1.0]), "local.tau_surf_tau_eta[0]", ">= 0"),
    (lambda c: c["swimmers"].update(sampling="sometimes"), "swimmers.sampling", "every_step"),
    (lambda c: c["swimmers"].update(n_swimmers=0), "swimmers.n_swimmers", ">= 1"),
    (lambda c: c.update(colour="red"), "<top level>", "known keys"),
    (lambda c: c["targets"].update(n_target=10**9), "targets.n_target", "pool"),
    (lambda c: c["local"].update(distributions_at=[0.3]), "local.distributions_at", "not in local.v_s"),
    (lambda c: c["flow"].update(source="store"), "flow.store.path", "required"),
])
def test_bad_values_name_the_key(edit, key, allowed):
    cfg = copy.deepcopy(default())
    edit(cfg)
    with pytest.raises(ConfigError) as e:
        validate_config(cfg, SCHEMA)
    msg = str(e.value)
    assert f"config key {key}" in msg
    assert allowed in msg


def test_fmt_value_is_stable():
    assert fmt_value(0.1 + 0.2) == "0.3"
    assert fmt_value(2) == "2" and fmt_value(2.0) == "2"
    assert fmt_value(0.22) == "0.22"


def test_units_convert_with_the_card():
    u = Units(u_rms=2.0, eta=0.05, tau_eta=0.3, u_eta=0.1, T_E=3.0, box_size=6.0)
    assert u.speed(0.5) == 1.0 and u.time(2) == pytest.approx(0.6) and u.length(10) == pytest.approx(0.5)
