# Local strategies, per flow: one job per (v_s, strategy, parameter), the summary and
# optimum tables, and the target population per v_s. Adding one value to a list in the
# config runs only the new jobs and the aggregates that read them.


rule local_run:
    input:
        store=store_input,
        card=card_input,
    output:
        directory("results/local/{flow}/vs{vs}/{strategy}-{param}.zarr"),
    log:
        f"{LOGS}/local/{{flow}}/vs{{vs}}/{{strategy}}-{{param}}.log",
    wildcard_constraints:
        strategy="up|cga|surf",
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
        runs=lambda wc: local_runs(wc.flow),
    output:
        summary="results/local/{flow}/summary.csv",
        optimum=report(
            "results/local/{flow}/optimum.csv",
            caption="../report/optimum.rst",
            category="Tables",
            subcategory="{flow}",
        ),
    log:
        f"{LOGS}/local/{{flow}}/summary.log",
    conda:
        CONDA_ENV
    params:
        half_split=HALF_SPLIT,
        version=VERSION,
        code=code("local_summary.py"),
    script:
        "../scripts/local_summary.py"


# The optimum of one speed from that speed's runs alone: guided and swarm runs read their
# baseline here, so adding a speed (which rewrites optimum.csv) reruns none of them.
rule speed_optimum:
    input:
        runs=lambda wc: local_runs_at(wc.flow, wc.vs),
    output:
        "results/local/{flow}/vs{vs}/optimum.csv",
    log:
        f"{LOGS}/local/{{flow}}/vs{{vs}}/optimum.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("speed_optimum.py"),
    script:
        "../scripts/speed_optimum.py"


rule targets:
    input:
        runs=lambda wc: local_runs_at(wc.flow, wc.vs),
    output:
        directory("results/targets/{flow}/vs{vs}.zarr"),
    log:
        f"{LOGS}/targets/{{flow}}/vs{{vs}}.log",
    conda:
        CONDA_ENV
    params:
        n_target=config["targets"]["n_target"],
        version=VERSION,
        code=code("targets.py"),
    script:
        "../scripts/targets.py"
