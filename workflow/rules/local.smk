# Local strategies: one job per (v_s, strategy, parameter), the summary and optimum tables,
# and the target population per v_s. Adding one value to a list in the config runs only the
# new jobs and the aggregates that read them.

LOCAL = config["local"]
V_S = [fmt_value(v) for v in LOCAL["v_s"]]
THETAS = [fmt_value(t) for t in LOCAL["theta_c_deg"]]
TAUS = [fmt_value(t) for t in LOCAL["tau_surf_tau_eta"]]
LOCAL_DIR = f"results/local/{FLOW}"
TARGET_DIR = f"results/targets/{FLOW}"


def local_runs_at(vs):
    return ([f"{LOCAL_DIR}/vs{vs}/up-0.zarr"]
            + [f"{LOCAL_DIR}/vs{vs}/cga-{t}.zarr" for t in THETAS]
            + [f"{LOCAL_DIR}/vs{vs}/surf-{t}.zarr" for t in TAUS])


ALL_LOCAL_RUNS = [r for vs in V_S for r in local_runs_at(vs)]
TARGETS = [f"{TARGET_DIR}/vs{vs}.zarr" for vs in V_S]


rule local_run:
    input:
        store=FLOW_STORE,
        card=FLOW_CARD,
        warmup=WARMUP,
    output:
        directory(f"{LOCAL_DIR}/vs{{vs}}/{{strategy}}-{{param}}.zarr"),
    wildcard_constraints:
        strategy="up|cga|surf",
        vs=r"[0-9.e+-]+",
        param=r"[0-9.e+-]+",
    log:
        f"{LOGS}/local/{FLOW}/vs{{vs}}/{{strategy}}-{{param}}.log",
    params:
        swimmers=config["swimmers"],
        version=VERSION,
    threads: THREADS_SWIM
    script:
        "../scripts/local_run.py"


rule local_summary:
    input:
        runs=ALL_LOCAL_RUNS,
    output:
        summary=f"{LOCAL_DIR}/summary.csv",
        optimum=f"{LOCAL_DIR}/optimum.csv",
    log:
        f"{LOGS}/local/{FLOW}/summary.log",
    params:
        version=VERSION,
    script:
        "../scripts/local_summary.py"


rule targets:
    input:
        runs=lambda wc: local_runs_at(wc.vs),
    output:
        directory(f"{TARGET_DIR}/vs{{vs}}.zarr"),
    wildcard_constraints:
        vs=r"[0-9.e+-]+",
    log:
        f"{LOGS}/targets/{FLOW}/vs{{vs}}.log",
    params:
        n_target=config["targets"]["n_target"],
        version=VERSION,
    script:
        "../scripts/targets.py"
