# Paths and helpers shared by the rules. Everything under results/ is an output. Every stage
# runs per flow: paths are keyed by the flow name (wildcard {flow}), so an ensemble
# (config flows:) is the same DAG repeated per flow plus the aggregates of each group.
# The config is validated with its defaults filled in (Snakefile), so rules read keys
# directly; the local strategies come from the registry (turbnav.swim.registry, plug-ins
# included), never from a list written here.
import re
from pathlib import Path

import turbnav
from turbnav.core.units import fmt_value, speed_token, speed_tokens
from turbnav.io.fingerprint import store_fingerprint
from turbnav.pipeline.config import (
    flow_checks_config,
    flow_groups,
    flows_config,
    local_grids,
    target_pool_strategies,
)
from turbnav.pipeline.digest import code_digest
from turbnav.pipeline.jobform import script_command, job_file
from turbnav.swim.registry import local_names

VERSION = turbnav.__version__
FLOWS = flows_config(config)
GROUPS = flow_groups(config)
ENSEMBLE = len(FLOWS) > 1
# the flow of the single-flow figures and of the JHTDB rules (which serve one flow)
FLOW = next(iter(FLOWS))
THREADS_FLOW = config["threads"]["flow"]
THREADS_SWIM = config["threads"]["swimmers"]
LOGS = "results/logs"
CONDA_ENV = "../envs/turbnav.yaml"
SCRIPTS = Path(workflow.basedir) / "workflow" / "scripts"


wildcard_constraints:
    flow="|".join(re.escape(n) for n in FLOWS),
    vs=r"[0-9.e+-]+(ueta)?",


def code(script, plugins=False):
    """Digest of a script and the turbnav modules it imports; as a param of a stage, a change
    reruns exactly the stages that run the changed code. ``plugins``: the stage runs local
    strategies or lists them (labels, units), so the plug-in modules' files (config plugins)
    are part of it; stages that only read tables are rerun by their inputs instead."""
    return code_digest(SCRIPTS / script, extra_files=PLUGIN_FILES if plugins else ())


# How the five jobs between a flow and the tables run (local_run, speed_optimum, targets,
# guided_run, swarm_run), config execution.swimmer_jobs. Each rule is written once, with a
# `run:` body that calls run_job:
# in_process (default): the job's function runs in a thread of this Snakemake process, which
# imported turbnav and loaded every numba kernel in onstart, so a job costs its integration
# and I/O only; it needs --force-use-threads (set by the workflow profile profiles/default;
# without it Snakemake spawns each `run:` job as a new Snakemake process).
# script: the rule's script (workflow/scripts/<rule>.py, which calls the same function) runs
# in a fresh Python process through Snakemake's shell(), so the rule's conda: environment
# (--sdm conda), container or modules apply; for cluster executors.
IN_PROCESS = config["execution"]["swimmer_jobs"] == "in_process"


def run_job(job, script, **run):
    """The body of a job rule: ``run_job(<job function>, "<script>.py", **locals())`` in its
    `run:` block (the block's locals carry Snakemake's job context, which shell() reads to
    activate the rule's software environment)."""
    args = {k: run[k] for k in ("input", "output", "params", "wildcards", "threads", "log")}
    if IN_PROCESS:
        job(**args, in_process=True)
        return
    with job_file(args, plugins=config["plugins"]) as path:
        shell(script_command(SCRIPTS / script, path, run), **run)


# ---- flows ---------------------------------------------------------------------------------


def flow_dir(flow):
    return f"results/flow/{flow}"


# the card every later stage reads: the one the flow job measured plus the flow checks and
# any waived check (rule flow_check)
def card_of(flow):
    return f"{flow_dir(flow)}/flow_card.json"


def flow_store(flow):
    f = FLOWS[flow]
    if f["source"] == "store":
        return f["store"]["path"]
    return f"{flow_dir(flow)}/store.zarr"


def store_input(wc):
    return flow_store(wc.flow)


def card_input(wc):
    return card_of(wc.flow)


# Content fingerprint of a user's store (file sizes and CRC-32, cached by size, mtime and
# inode): rewriting a frame or swapping the store for a different one reruns its card.
STORE_FINGERPRINTS = {
    n: store_fingerprint(f["store"]["path"], cache=f"{flow_dir(n)}/.store_fingerprint_cache.json")[
        "digest"
    ]
    for n, f in FLOWS.items()
    if f["source"] == "store"
}
FLOW_STORE = flow_store(FLOW)
FLOW_CARD = card_of(FLOW)


# ---- local strategies ------------------------------------------------------------------------

LOCAL = config["local"]
V_S = speed_tokens(LOCAL["v_s"], "local.v_s")
# file-name tokens of each registered strategy's parameter grid (local.<sweep_key>; "0" for
# a strategy without a parameter), in registration order
LOCAL_PARAMS = {s: [fmt_value(p) for p in grid] for s, grid in local_grids(LOCAL).items()}
# the strategies whose runs make a speed's target pool and optimum (the built-in ones)
POOL_STRATEGIES = target_pool_strategies()
# optimum chosen on half of the swimmers, measured on the other half (summary tables only)
HALF_SPLIT = ENSEMBLE if LOCAL["half_split"] is None else bool(LOCAL["half_split"])
KEEP_RUNS = LOCAL["keep_runs"]


def local_dir(flow):
    return f"results/local/{flow}"


def target_dir(flow):
    return f"results/targets/{flow}"


def local_runs_at(flow, vs, strategies=None):
    """The local runs of one flow at one speed: every parameter of every strategy (of
    ``strategies``, default all registered ones)."""
    d = local_dir(flow)
    return [
        f"{d}/vs{vs}/{s}-{p}.zarr"
        for s in (local_names() if strategies is None else strategies)
        for p in LOCAL_PARAMS[s]
    ]


def pool_runs_at(flow, vs):
    """The runs of a speed's target pool and optimum (rules speed_optimum, targets)."""
    return local_runs_at(flow, vs, POOL_STRATEGIES)


# local.keep_runs false: run datasets are temporary (deleted by Snakemake once every job
# that reads them has run), for ensembles whose trajectories would not fit the disk
def local_run_output(path):
    return directory(path) if KEEP_RUNS else temp(directory(path))


def local_runs(flow):
    return [r for vs in V_S for r in local_runs_at(flow, vs)]


def speeds_present(texts, key, simulated):
    """File-name tokens of the config speeds ``texts``: (those in ``simulated``, those
    missing)."""
    want = speed_tokens(texts, key)
    return [v for v in want if v in simulated], [v for v in want if v not in simulated]


# ---- guided, swarm, ensemble groups --------------------------------------------------------
# (the globals they read are set in guided.smk, swarm.smk and ensemble.smk; the run paths of
# every replicate, size and variant are turbnav.pipeline.runpaths.RunPaths, bound in
# guided.smk and swarm.smk)


def guided_dir(flow):
    return f"results/guided/{flow}"


def swarm_dir(flow):
    return f"results/swarm/{flow}/{SWARM_LABEL}"


def headline_dir(flow):
    return f"results/headline/{flow}"


def group_inputs(wc):
    names = GROUPS[wc.group]
    return {
        "cards": [card_of(n) for n in names],
        "local": [f"{local_dir(n)}/summary.csv" for n in names],
        "optimum": [f"{local_dir(n)}/optimum.csv" for n in names],
        "guided": [f"{guided_dir(n)}/summary.csv" for n in names if n in GUIDED_FLOWS],
        "swarm": [f"{swarm_dir(n)}/summary.csv" for n in names if n in SWARM_FLOWS],
    }


def ensemble_figures(group):
    """Figs. 1, 3, 5 of a group: 3 only if a flow of it runs guided navigation, 5 swarms."""
    names = GROUPS[group]
    ks = [1]
    if any(n in GUIDED_FLOWS for n in names):
        ks.append(3)
    if any(n in SWARM_FLOWS for n in names):
        ks.append(5)
    return [f"results/figures/{group}/fig{k}.{ext}" for k in ks for ext in ("pdf", "png")]


# ---- the Discussion studies (issue 25; rule study_guided_run in study_common.smk) -------


def study_guided_path(study, flow, population, variant, vs, strategy, replicate=0):
    """The guided run of ``strategy`` at speed token ``vs`` against a study's population."""
    rep = f"-r{int(replicate)}" if replicate else ""
    return (
        f"results/studies/{study}/{flow}/{population}/guided/{variant}/vs{vs}/"
        f"{strategy}{rep}.zarr"
    )
