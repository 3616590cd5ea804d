# Local strategies: one job per (v_s, strategy, parameter), the summary and optimum tables,
# and the target population per v_s. Adding one value to a list in the config runs only the
# new jobs and the aggregates that read them.

ALL_LOCAL_RUNS = [r for vs in V_S for r in local_runs_at(vs)]
TARGETS = [f"{TARGET_DIR}/vs{vs}.zarr" for vs in V_S]


rule local_run:
    input:
        store=FLOW_STORE,
        card=FLOW_CARD,
    output:
        directory(f"{LOCAL_DIR}/vs{{vs}}/{{strategy}}-{{param}}.zarr"),
    log:
        f"{LOGS}/local/{FLOW}/vs{{vs}}/{{strategy}}-{{param}}.log",
    wildcard_constraints:
        strategy="up|cga|surf",
        vs=r"[0-9.e+-]+",
        param=r"[0-9.e+-]+",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        version=VERSION,
        code=code("local_run.py"),
    script:
        "../scripts/local_run.py"


rule local_summary:
    input:
        runs=ALL_LOCAL_RUNS,
    output:
        summary=f"{LOCAL_DIR}/summary.csv",
        optimum=report(
            f"{LOCAL_DIR}/optimum.csv", caption="../report/optimum.rst", category="Tables"
        ),
    log:
        f"{LOGS}/local/{FLOW}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("local_summary.py"),
    script:
        "../scripts/local_summary.py"


# The optimum of one speed from that speed's runs alone: guided and swarm runs read their
# baseline here, so adding a speed (which rewrites optimum.csv) reruns none of them.
rule speed_optimum:
    input:
        runs=lambda wc: local_runs_at(wc.vs),
    output:
        f"{LOCAL_DIR}/vs{{vs}}/optimum.csv",
    log:
        f"{LOGS}/local/{FLOW}/vs{{vs}}/optimum.log",
    wildcard_constraints:
        vs=r"[0-9.e+-]+",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("speed_optimum.py"),
    script:
        "../scripts/speed_optimum.py"


rule targets:
    input:
        runs=lambda wc: local_runs_at(wc.vs),
    output:
        directory(f"{TARGET_DIR}/vs{{vs}}.zarr"),
    log:
        f"{LOGS}/targets/{FLOW}/vs{{vs}}.log",
    wildcard_constraints:
        vs=r"[0-9.e+-]+",
    conda:
        CONDA_ENV
    params:
        n_target=config["targets"]["n_target"],
        version=VERSION,
        code=code("targets.py"),
    script:
        "../scripts/targets.py"
