# Swarm navigation (paper Sec. IV): one job per (v_s, p_target, T_p), the swarm summary,
# Fig. 5 and the headline table. The guided parameters are those of one guided variant.

SWARM = config.get("swarm", {})
SWARM_LABEL = f"{SWARM.get('variant', 'paper')}-{SWARM.get('j_stay', 'horizon')}"
SWARM_DIR = f"results/swarm/{FLOW}/{SWARM_LABEL}"
SWARM_V_S = [fmt_value(v) for v in SWARM.get("v_s", [])]
SWARM_P = [fmt_value(p) for p in SWARM.get("p_target", [])]
SWARM_TP = [fmt_value(t) for t in SWARM.get("T_p_T_E", [])]
ALL_SWARM_RUNS = [
    f"{SWARM_DIR}/vs{vs}/p{p}-Tp{tp}.zarr" for vs in SWARM_V_S for p in SWARM_P for tp in SWARM_TP
]
FIG5B = SWARM.get("fig5b", {})
FIG5B_RUN = (
    f"{SWARM_DIR}/vs{fmt_value(FIG5B['v_s'])}/p{fmt_value(FIG5B['p_target'])}"
    f"-Tp{fmt_value(FIG5B['T_p_T_E'])}.zarr"
    if FIG5B
    else None
)
if ALL_SWARM_RUNS:
    FIGURES += [f"results/figures/fig5.{ext}" for ext in ("pdf", "png")]


rule swarm_run:
    input:
        store=FLOW_STORE,
        card=FLOW_CARD,
        optimum=f"{LOCAL_DIR}/vs{{vs}}/optimum.csv",
    output:
        directory(f"{SWARM_DIR}/vs{{vs}}/p{{p}}-Tp{{tp}}.zarr"),
    log:
        f"{LOGS}/swarm/{FLOW}/{SWARM_LABEL}/vs{{vs}}/p{{p}}-Tp{{tp}}.log",
    wildcard_constraints:
        vs=r"[0-9.e+-]+",
        p=r"[0-9.e+-]+",
        tp=r"[0-9.e+-]+",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant_name=SWARM.get("variant", "paper"),
        variant=GUIDED.get("variants", {}).get(SWARM.get("variant", "paper"), {}),
        j_stay=SWARM.get("j_stay", "horizon"),
        n_swimmers=SWARM.get("n_swimmers"),
        version=VERSION,
        code=code("swarm_run.py"),
    script:
        "../scripts/swarm_run.py"


rule swarm_summary:
    input:
        runs=ALL_SWARM_RUNS,
        optimum=f"{LOCAL_DIR}/optimum.csv",
    output:
        report(f"{SWARM_DIR}/summary.csv", caption="../report/swarm_summary.rst", category="Tables"),
    log:
        f"{LOGS}/swarm/{FLOW}/{SWARM_LABEL}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("swarm_summary.py"),
    script:
        "../scripts/swarm_summary.py"


rule figure5:
    input:
        summary=f"{SWARM_DIR}/summary.csv",
        guided=f"{GUIDED_DIR}/summary.csv",
        optimum=f"{LOCAL_DIR}/optimum.csv",
        fig5b=[FIG5B_RUN] if FIG5B_RUN else [],
        local=local_runs_at(fmt_value(FIG5B["v_s"])) if FIG5B else [],
    output:
        pdf="results/figures/fig5.pdf",
        png=report(
            "results/figures/fig5.png",
            caption="../report/fig5.rst",
            category="Figures",
            labels={"figure": "5", "content": "swarm navigation"},
        ),
    log:
        f"{LOGS}/figures/fig5.log",
    conda:
        CONDA_ENV
    params:
        variant=SWARM.get("variant", "paper"),
        fig5b=FIG5B,
        version=VERSION,
        code=code("figure5.py"),
    script:
        "../scripts/figure5.py"


rule headline:
    input:
        optimum=f"{LOCAL_DIR}/optimum.csv",
        guided=f"{GUIDED_DIR}/summary.csv",
        swarm=f"{SWARM_DIR}/summary.csv" if ALL_SWARM_RUNS else [],
        card=FLOW_CARD,
    output:
        csv=report(
            f"results/headline/{FLOW}/headline.csv",
            caption="../report/headline.rst",
            category="Tables",
        ),
        md=f"results/headline/{FLOW}/headline.md",
    log:
        f"{LOGS}/headline/{FLOW}.log",
    conda:
        CONDA_ENV
    params:
        variant=GFIG_VARIANT,
        swarm_label=SWARM_LABEL,
        version=VERSION,
        code=code("headline.py"),
    script:
        "../scripts/headline.py"
