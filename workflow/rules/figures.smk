# Figures: thin rules over turbnav.figures.

DIST_AT = [fmt_value(v) for v in LOCAL.get("distributions_at", [])]
FIGURES = ["results/figures/fig1.pdf", "results/figures/fig1.png"]


rule figure1:
    input:
        summary=f"{LOCAL_DIR}/summary.csv",
        optimum=f"{LOCAL_DIR}/optimum.csv",
        card=FLOW_CARD,
        runs=[r for vs in DIST_AT for r in local_runs_at(vs)],
        targets=[f"{TARGET_DIR}/vs{vs}.zarr" for vs in DIST_AT],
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
        code=code("figure1.py"),
    script:
        "../scripts/figure1.py"
