# Guided navigation (paper Sec. III): one job per (variant, v_s, strategy) against the
# target population of that speed, and the guided summary table. A variant is a named set
# of guided parameters (config guided.variants); adding a speed, strategy or variant runs
# only the new jobs and the summary.

GUIDED = config.get("guided", {})
GUIDED_DIR = f"results/guided/{FLOW}"
GUIDED_V_S = [fmt_value(v) for v in (GUIDED.get("v_s") or LOCAL["v_s"])]
GUIDED_STRATEGIES = GUIDED.get("strategies", [])
GUIDED_VARIANTS = list(GUIDED.get("variants", {}))
ALL_GUIDED_RUNS = [
    f"{GUIDED_DIR}/{var}/vs{vs}/{s}.zarr"
    for var in GUIDED_VARIANTS
    for vs in GUIDED_V_S
    for s in GUIDED_STRATEGIES
]


rule guided_run:
    input:
        store=FLOW_STORE,
        card=FLOW_CARD,
        targets=f"{TARGET_DIR}/vs{{vs}}.zarr",
        optimum=f"{LOCAL_DIR}/vs{{vs}}/optimum.csv",
    output:
        directory(f"{GUIDED_DIR}/{{variant}}/vs{{vs}}/{{strategy}}.zarr"),
    log:
        f"{LOGS}/guided/{FLOW}/{{variant}}/vs{{vs}}/{{strategy}}.log",
    wildcard_constraints:
        strategy="greedy|pred",
        vs=r"[0-9.e+-]+",
        variant=r"[A-Za-z0-9_-]+",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant=lambda wc: GUIDED["variants"][wc.variant],
        version=VERSION,
        code=code("guided_run.py"),
    script:
        "../scripts/guided_run.py"


rule guided_summary:
    input:
        runs=ALL_GUIDED_RUNS,
        optimum=f"{LOCAL_DIR}/optimum.csv",
    output:
        report(
            f"{GUIDED_DIR}/summary.csv", caption="../report/guided_summary.rst", category="Tables"
        ),
    log:
        f"{LOGS}/guided/{FLOW}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("guided_summary.py"),
    script:
        "../scripts/guided_summary.py"
