# Swarm studies (issue 24): the compared swarm variants (remedies, swarm.compare_variants)
# against the paper's rule, and swarms of several sizes (config swarm_size_study:). Each has
# a table and a figure; the runs are those of rule swarm_run (one code path), the tables
# paired differences over initial-position replicates (turbnav.study.swarm_studies).
# Included after swarm.smk, whose globals and path helpers it reads.

STUDY_OUTPUTS = []

if len(SWARM_VARIANTS) > 1 and FLOW in SWARM_FLOWS:

    rule swarm_variants_study:
        input:
            runs=f"{swarm_dir(FLOW)}/runs.csv",
        output:
            table=report(
                f"{swarm_dir(FLOW)}/variants.csv",
                caption="../report/swarm_variants.rst",
                category="Studies",
                labels={"study": "swarm variants", "content": "table"},
            ),
            pdf="results/figures/swarm_variants.pdf",
            png=report(
                "results/figures/swarm_variants.png",
                caption="../report/swarm_variants.rst",
                category="Studies",
                labels={"study": "swarm variants", "content": "figure"},
            ),
        log:
            f"{LOGS}/studies/swarm_variants.log",
        conda:
            CONDA_ENV
        params:
            reference=SWARM["variant"],
            version=VERSION,
            code=code("swarm_variants_study.py"),
        script:
            "../scripts/swarm_variants_study.py"

    STUDY_OUTPUTS += [f"{swarm_dir(FLOW)}/variants.csv", "results/figures/swarm_variants.pdf"]


SIZE_STUDY = config.get("swarm_size_study")
if SIZE_STUDY and FLOW in SWARM_FLOWS:
    SIZE_V_S = speed_tokens(SIZE_STUDY["v_s"], "swarm_size_study.v_s")
    # the baseline from the same positions (p_target 1) is always run
    SIZE_P = [fmt_value(p) for p in sorted(set(SIZE_STUDY["p_target"]) | {1.0})]
    SIZE_TP = fmt_value(SIZE_STUDY["T_p_T_E"])
    SIZE_RUNS = [
        swarm_run_path(FLOW, vs, p, SIZE_TP, None, n, r)
        for n in SIZE_STUDY["n_swimmers"]
        for vs in SIZE_V_S
        for p in SIZE_P
        for r in range(SIZE_STUDY["replicates"])
    ]

    rule swarm_size_study:
        input:
            runs=SIZE_RUNS,
            optimum=f"{local_dir(FLOW)}/optimum.csv",
        output:
            table=report(
                f"results/studies/swarm_sizes/{FLOW}/table.csv",
                caption="../report/swarm_sizes.rst",
                category="Studies",
                labels={"study": "swarm sizes", "content": "table"},
            ),
            runs=f"results/studies/swarm_sizes/{FLOW}/runs.csv",
            pdf="results/figures/swarm_sizes.pdf",
            png=report(
                "results/figures/swarm_sizes.png",
                caption="../report/swarm_sizes.rst",
                category="Studies",
                labels={"study": "swarm sizes", "content": "figure"},
            ),
        log:
            f"{LOGS}/studies/swarm_sizes.log",
        conda:
            CONDA_ENV
        params:
            reference=SWARM["variant"],
            version=VERSION,
            code=code("swarm_size_study.py"),
        script:
            "../scripts/swarm_size_study.py"

    STUDY_OUTPUTS += [f"results/studies/swarm_sizes/{FLOW}/table.csv"]
