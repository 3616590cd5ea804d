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
WARMUP = f"results/.numba/warmup-{VERSION}.done"
LOGS = "results/logs"
