# Paths and helpers shared by the rules. Everything under results/ is an output.
import turbnav
from turbnav.config import fmt_value

VERSION = turbnav.__version__
FLOW = config["flow"]["name"]
THREADS_FLOW = config.get("threads", {}).get("flow", 2)
THREADS_SWIM = config.get("threads", {}).get("swimmers", 1)
FLOW_DIR = f"results/flow/{FLOW}"
FLOW_CARD = f"{FLOW_DIR}/flow_card.json"
if config["flow"]["source"] == "store":
    FLOW_STORE = config["flow"]["store"]["path"]
else:
    FLOW_STORE = f"{FLOW_DIR}/store.zarr"
LOGS = "results/logs"

LOCAL = config["local"]
V_S = [fmt_value(v) for v in LOCAL["v_s"]]
THETAS = [fmt_value(t) for t in LOCAL["theta_c_deg"]]
TAUS = [fmt_value(t) for t in LOCAL["tau_surf_tau_eta"]]
LOCAL_DIR = f"results/local/{FLOW}"
TARGET_DIR = f"results/targets/{FLOW}"
CONDA_ENV = "../envs/turbnav.yaml"


def local_runs_at(vs):
    """All baseline runs at one speed: up, every theta_c, every tau_surf."""
    return ([f"{LOCAL_DIR}/vs{vs}/up-0.zarr"]
            + [f"{LOCAL_DIR}/vs{vs}/cga-{t}.zarr" for t in THETAS]
            + [f"{LOCAL_DIR}/vs{vs}/surf-{t}.zarr" for t in TAUS])


def split_present(speeds, simulated):
    """Speeds (formatted) asked for, split into those simulated and those missing."""
    want = [fmt_value(v) for v in speeds]
    return [v for v in want if v in simulated], [v for v in want if v not in simulated]
