# Swarm navigation (paper Sec. IV): one job per (v_s, p_target, T_p), the swarm summary,
# Fig. 5 and the headline table. The guided parameters are those of one guided variant.

SWARM = config.get("swarm", {})
SWARM_LABEL = f"{SWARM.get('variant', 'paper')}-{SWARM.get('j_stay', 'horizon')}"
SWARM_V_S = speed_tokens(SWARM.get("v_s", []), "swarm.v_s")
SWARM_P = [fmt_value(p) for p in SWARM.get("p_target", [])]
SWARM_TP = [fmt_value(t) for t in SWARM.get("T_p_T_E", [])]
SWARM_FLOWS = [n for n in FLOWS if n in (SWARM.get("flows") or FLOWS)]
if not (SWARM_V_S and GUIDED_VARIANTS):
    SWARM_FLOWS = []


FIG5B = SWARM.get("fig5b", {})
FIG5B_VS = speed_token(FIG5B["v_s"], "swarm.fig5b.v_s") if FIG5B else None
FIG5B_RUN = (
    f"{swarm_dir(FLOW)}/vs{FIG5B_VS}/p{fmt_value(FIG5B['p_target'])}"
    f"-Tp{fmt_value(FIG5B['T_p_T_E'])}.zarr"
    if FIG5B
    else None
)
if FLOW in SWARM_FLOWS and not ENSEMBLE:
    FIGURES += [f"results/figures/fig5.{ext}" for ext in ("pdf", "png")]


rule swarm_run:
    input:
        store=store_input,
        card=card_input,
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    output:
        directory(f"results/swarm/{{flow}}/{SWARM_LABEL}/vs{{vs}}/p{{p}}-Tp{{tp}}.zarr"),
    log:
        f"{LOGS}/swarm/{{flow}}/{SWARM_LABEL}/vs{{vs}}/p{{p}}-Tp{{tp}}.log",
    wildcard_constraints:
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
        runs=lambda wc: swarm_runs(wc.flow),
        optimum="results/local/{flow}/optimum.csv",
    output:
        report(
            f"results/swarm/{{flow}}/{SWARM_LABEL}/summary.csv",
            caption="../report/swarm_summary.rst",
            category="Tables",
            subcategory="{flow}",
        ),
    log:
        f"{LOGS}/swarm/{{flow}}/{SWARM_LABEL}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("swarm_summary.py"),
    script:
        "../scripts/swarm_summary.py"


rule figure5:
    input:
        summary=f"{swarm_dir(FLOW)}/summary.csv",
        guided=f"{guided_dir(FLOW)}/summary.csv",
        optimum=f"{local_dir(FLOW)}/optimum.csv",
        fig5b=[FIG5B_RUN] if FIG5B_RUN else [],
        local=local_runs_at(FLOW, FIG5B_VS) if FIG5B else [],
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
        fig5b_speed=FIG5B_VS,
        version=VERSION,
        code=code("figure5.py"),
    script:
        "../scripts/figure5.py"


rule headline:
    input:
        optimum="results/local/{flow}/optimum.csv",
        guided="results/guided/{flow}/summary.csv",
        swarm=lambda wc: [f"{swarm_dir(wc.flow)}/summary.csv"] if wc.flow in SWARM_FLOWS else [],
        card=card_input,
    output:
        csv=report(
            "results/headline/{flow}/headline.csv",
            caption="../report/headline.rst",
            category="Tables",
            subcategory="{flow}",
        ),
        md="results/headline/{flow}/headline.md",
    log:
        f"{LOGS}/headline/{{flow}}.log",
    conda:
        CONDA_ENV
    params:
        variant=GFIG_VARIANT,
        swarm_label=SWARM_LABEL,
        version=VERSION,
        code=code("headline.py"),
    script:
        "../scripts/headline.py"
