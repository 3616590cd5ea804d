# Paths and helpers shared by the rules. Everything under results/ is an output.
from pathlib import Path

import turbnav
from turbnav.config import flow_checks_config, fmt_value
from turbnav.digest import code_digest
from turbnav.store import store_fingerprint

VERSION = turbnav.__version__
FLOW = config["flow"]["name"]
THREADS_FLOW = config.get("threads", {}).get("flow", 2)
THREADS_SWIM = config.get("threads", {}).get("swimmers", 1)
FLOW_DIR = f"results/flow/{FLOW}"
# the card as measured by the flow job, and the card every later stage reads: the measured
# one plus the flow checks and any waived check (rule flow_check)
FLOW_CARD_MEASURED = f"{FLOW_DIR}/flow_card.measured.json"
FLOW_CARD = f"{FLOW_DIR}/flow_card.json"
FLOW_CHECKS = flow_checks_config(config)
if config["flow"]["source"] == "store":
    FLOW_STORE = config["flow"]["store"]["path"]
    # Content fingerprint of the user's store (file sizes and CRC-32, cached by size, mtime
    # and inode): rewriting a frame or swapping the store for a different one reruns its card.
    STORE_FINGERPRINT = store_fingerprint(
        FLOW_STORE, cache=f"{FLOW_DIR}/.store_fingerprint_cache.json"
    )["digest"]
else:
    FLOW_STORE = f"{FLOW_DIR}/store.zarr"
    STORE_FINGERPRINT = None
LOGS = "results/logs"

LOCAL = config["local"]
V_S = [fmt_value(v) for v in LOCAL["v_s"]]
THETAS = [fmt_value(t) for t in LOCAL["theta_c_deg"]]
TAUS = [fmt_value(t) for t in LOCAL["tau_surf_tau_eta"]]
LOCAL_DIR = f"results/local/{FLOW}"
TARGET_DIR = f"results/targets/{FLOW}"
CONDA_ENV = "../envs/turbnav.yaml"
SCRIPTS = Path(workflow.basedir) / "workflow" / "scripts"


def code(script):
    """Digest of a script and the turbnav modules it imports; as a param of a stage, a change
    reruns exactly the stages that run the changed code."""
    return code_digest(SCRIPTS / script)


def local_runs_at(vs):
    """All baseline runs at one speed: up, every theta_c, every tau_surf."""
    return (
        [f"{LOCAL_DIR}/vs{vs}/up-0.zarr"]
        + [f"{LOCAL_DIR}/vs{vs}/cga-{t}.zarr" for t in THETAS]
        + [f"{LOCAL_DIR}/vs{vs}/surf-{t}.zarr" for t in TAUS]
    )


def speeds_present(speeds, simulated):
    """File-name texts of ``speeds``: (those in ``simulated``, those missing)."""
    want = [fmt_value(v) for v in speeds]
    return [v for v in want if v in simulated], [v for v in want if v not in simulated]
