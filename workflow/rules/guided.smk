# Guided navigation (paper Sec. III), per flow: one job per (variant, v_s, strategy) against
# the target population of that speed, and the guided summary table. A variant is a named
# set of guided parameters (config guided.variants); adding a speed, strategy or variant
# runs only the new jobs and the summary. guided.flows picks the flows that run it.

GUIDED = config.get("guided", {})
GUIDED_V_S = speed_tokens(GUIDED.get("v_s") or LOCAL["v_s"], "guided.v_s")
GUIDED_STRATEGIES = GUIDED.get("strategies", [])
GUIDED_VARIANTS = list(GUIDED.get("variants", {}))
GUIDED_FLOWS = [n for n in FLOWS if n in (GUIDED.get("flows") or FLOWS)]
if not (GUIDED_STRATEGIES and GUIDED_VARIANTS):
    GUIDED_FLOWS = []


GUIDED_RUN = {
    "input": dict(
        store=store_input,
        card=card_input,
        targets="results/targets/{flow}/vs{vs}.zarr",
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    ),
    "output": "results/guided/{flow}/{variant}/vs{vs}/{strategy}.zarr",
    "log": f"{LOGS}/guided/{{flow}}/{{variant}}/vs{{vs}}/{{strategy}}.log",
    "wildcards": dict(strategy="greedy|pred", variant=r"[A-Za-z0-9_-]+"),
    "params": dict(
        swimmers=config["swimmers"],
        variant=lambda wc: GUIDED["variants"][wc.variant],
        version=VERSION,
        code=code("guided_run.py"),
    ),
}

# the two forms of a swimmer job: see execution.swimmer_jobs in local.smk
if IN_PROCESS:

    rule guided_run:
        input:
            **GUIDED_RUN["input"],
        output:
            directory(GUIDED_RUN["output"]),
        log:
            GUIDED_RUN["log"],
        wildcard_constraints:
            **GUIDED_RUN["wildcards"],
        threads: THREADS_SWIM
        params:
            **GUIDED_RUN["params"],
        run:
            guided_job(input, output, params, wildcards, threads, log, in_process=True)

else:

    rule guided_run:
        input:
            **GUIDED_RUN["input"],
        output:
            directory(GUIDED_RUN["output"]),
        log:
            GUIDED_RUN["log"],
        wildcard_constraints:
            **GUIDED_RUN["wildcards"],
        conda:
            CONDA_ENV
        threads: THREADS_SWIM
        params:
            **GUIDED_RUN["params"],
        script:
            "../scripts/guided_run.py"


rule guided_summary:
    input:
        runs=lambda wc: guided_runs(wc.flow),
        optimum="results/local/{flow}/optimum.csv",
    output:
        report(
            "results/guided/{flow}/summary.csv",
            caption="../report/guided_summary.rst",
            category="Tables",
            subcategory="{flow}",
        ),
    log:
        f"{LOGS}/guided/{{flow}}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("guided_summary.py"),
    script:
        "../scripts/guided_summary.py"
