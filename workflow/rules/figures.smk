# Figures: thin rules over the study layer, every figure of the paper drawn for one flow
# (results/figures/fig*.pdf); an ensemble draws Figs. 1, 3 and 5 per group from the
# ensemble tables instead (workflow/rules/ensemble.smk). Included after the stages whose
# globals it reads (local, guided, swarm).

DIST_AT = speed_tokens(LOCAL["distributions_at"], "local.distributions_at")
FIGURES = [] if ENSEMBLE else ["results/figures/fig1.pdf", "results/figures/fig1.png"]


rule figure1:
    input:
        summary=f"{local_dir(FLOW)}/summary.csv",
        optimum=f"{local_dir(FLOW)}/optimum.csv",
        card=FLOW_CARD,
        runs=[r for vs in DIST_AT for r in local_runs_at(FLOW, vs)],
        targets=[f"{target_dir(FLOW)}/vs{vs}.zarr" for vs in DIST_AT],
    output:
        pdf="results/figures/fig1.pdf",
        png=report(
            "results/figures/fig1.png",
            caption="../report/fig1.rst",
            category="Figures",
            labels={"figure": "1", "content": "local strategies"},
        ),
    log:
        f"{LOGS}/figures/fig1.log",
    conda:
        CONDA_ENV
    params:
        dist_at=DIST_AT,
        version=VERSION,
        code=code("figure1.py", plugins=True),
    script:
        "../scripts/figure1.py"


# Figs. 2-4: guided navigation. Speeds asked for in guided.figures but not simulated are
# named in the figure, never replaced by a neighbouring speed.
GFIG = GUIDED["figures"]
GFIG_VARIANT = GFIG["variant"] or (GUIDED_VARIANTS[0] if GUIDED_VARIANTS else "")


FIG3_VZ, FIG3_VZ_MISSING = speeds_present(GFIG["vz_at"], "guided.figures.vz_at", GUIDED_V_S)
FIG3_P, FIG3_P_MISSING = speeds_present(
    [GFIG["p_chi_at"]] if "p_chi_at" in GFIG else [], "guided.figures.p_chi_at", GUIDED_V_S
)
FIG4_AT, FIG4_MISSING = speeds_present(
    [GFIG["stats_at"]] if "stats_at" in GFIG else [], "guided.figures.stats_at", GUIDED_V_S
)
FIG3_SPEEDS = [v for v in GUIDED_V_S if v in FIG3_VZ + FIG3_P]
if GUIDED_STRATEGIES:
    FIGURES += ["results/figures/fig2.pdf", "results/figures/fig2.png"]
if FLOW in GUIDED_FLOWS and not ENSEMBLE:
    FIGURES += ["results/figures/fig3.pdf", "results/figures/fig3.png"]
if (
    FLOW in GUIDED_FLOWS
    and not ENSEMBLE
    and set(GUIDED_STRATEGIES) == set(GUIDED_NAMES)
    and FIG4_AT
):
    FIGURES += [f"results/figures/fig4.{ext}" for ext in ("pdf", "png")]


rule figure2:
    output:
        pdf="results/figures/fig2.pdf",
        png=report(
            "results/figures/fig2.png",
            caption="../report/fig2.rst",
            category="Figures",
            labels={"figure": "2", "content": "predictive modes (schematic)"},
        ),
    log:
        f"{LOGS}/figures/fig2.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("figure2.py"),
    script:
        "../scripts/figure2.py"


rule figure3:
    input:
        summary=f"{guided_dir(FLOW)}/summary.csv",
        optimum=f"{local_dir(FLOW)}/optimum.csv",
        card=FLOW_CARD,
        # every replicate: (b) pools their swimmers, (c, d) average their series
        guided=guided_runs(FLOW, [GFIG_VARIANT], FIG3_SPEEDS, GUIDED_STRATEGIES),
        local=[r for vs in FIG3_SPEEDS for r in local_runs_at(FLOW, vs)],
        targets=[f"{target_dir(FLOW)}/vs{vs}.zarr" for vs in FIG3_VZ],
    output:
        pdf="results/figures/fig3.pdf",
        png=report(
            "results/figures/fig3.png",
            caption="../report/fig3.rst",
            category="Figures",
            labels={"figure": "3", "content": "guided strategies"},
        ),
    log:
        f"{LOGS}/figures/fig3.log",
    conda:
        CONDA_ENV
    params:
        variant=GFIG_VARIANT,
        vz_at=FIG3_VZ,
        p_chi_at=FIG3_P,
        missing=FIG3_VZ_MISSING + FIG3_P_MISSING,
        version=VERSION,
        code=code("figure3.py"),
    script:
        "../scripts/figure3.py"


rule figure4:
    input:
        card=FLOW_CARD,
        # every replicate: the series are averaged over them
        guided=guided_runs(FLOW, [GFIG_VARIANT], FIG4_AT, GUIDED_NAMES),
    output:
        pdf="results/figures/fig4.pdf",
        png=report(
            "results/figures/fig4.png",
            caption="../report/fig4.rst",
            category="Figures",
            labels={"figure": "4", "content": "interception and tracking"},
        ),
    log:
        f"{LOGS}/figures/fig4.log",
    conda:
        CONDA_ENV
    params:
        variant=GFIG_VARIANT,
        stats_at=FIG4_AT,
        version=VERSION,
        code=code("figure4.py"),
    script:
        "../scripts/figure4.py"


# Fig. 5: swarm navigation, of swarm.variant at the main swarm size; (a) the mean over
# replicates, (b) the series of every replicate of the Fig. 5b configuration averaged.
FIG5B = SWARM.get("fig5b") or {}
FIG5B_VS = speed_token(FIG5B["v_s"], "swarm.fig5b.v_s") if FIG5B else None
FIG5B_RUNS = (
    swarm_replicates(FLOW, FIG5B_VS, fmt_value(FIG5B["p_target"]), fmt_value(FIG5B["T_p_T_E"]))
    if FIG5B
    else []
)
if FLOW in SWARM_FLOWS and not ENSEMBLE:
    FIGURES += [f"results/figures/fig5.{ext}" for ext in ("pdf", "png")]


rule figure5:
    input:
        summary=f"{swarm_dir(FLOW)}/summary.csv",
        guided=f"{guided_dir(FLOW)}/summary.csv",
        optimum=f"{local_dir(FLOW)}/optimum.csv",
        fig5b=FIG5B_RUNS,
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
        variant=SWARM["variant"],
        n_swimmers=SWARM_SIZES[0],
        fig5b=FIG5B,
        fig5b_speed=FIG5B_VS,
        version=VERSION,
        code=code("figure5.py"),
    script:
        "../scripts/figure5.py"
