# The rules of the random-pool study; its config, globals and path functions are in
# study_random_pool_paths.smk (included before this file: the Snakefile).


rule random_pool_run:
    input:
        store=store_input,
        card=card_input,
    output:
        directory(f"{RP_DIR}/{{flow}}/pool/vs{{vs}}/random_dir{{rep}}.zarr"),
    log:
        f"{LOGS}/studies/random_pool/{{flow}}/vs{{vs}}/random_dir{{rep}}.log",
    wildcard_constraints:
        rep=REPLICATE_PATTERN,
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        replicate=lambda wc: replicate_of(wc.rep),
        version=VERSION,
        code=code("random_pool_run.py"),
    script:
        "../scripts/random_pool_run.py"


rule random_pool_targets:
    input:
        pool=lambda wc: pool_runs_at(wc.flow, wc.vs),
        random=lambda wc: [random_pool_run_path(wc.flow, wc.vs, r) for r in range(RP_N_RUNS)],
    output:
        directory(f"{RP_DIR}/{{flow}}/random/targets/vs{{vs}}.zarr"),
    log:
        f"{LOGS}/studies/random_pool/{{flow}}/targets_vs{{vs}}.log",
    conda:
        CONDA_ENV
    params:
        n_target=config["targets"]["n_target"],
        version=VERSION,
        code=code("random_pool_targets.py"),
    script:
        "../scripts/random_pool_targets.py"


rule random_pool_table:
    input:
        cards=[card_of(f) for f in RP_FLOWS],
        paper_targets=[f"{target_dir(f)}/vs{vs}.zarr" for f in RP_FLOWS for vs in RP_V_S],
        random_targets=[
            f"{RP_DIR}/{f}/random/targets/vs{vs}.zarr" for f in RP_FLOWS for vs in RP_V_S
        ],
        guided_random=[
            study_guided_path("random_pool", f, "random", RP_VARIANT, vs, s)
            for f in RP_FLOWS
            for vs in RP_V_S
            for s in RP_STRATEGIES
        ],
        guided_paper=[
            f"{guided_dir(f)}/{RP_VARIANT}/vs{vs}/{s}.zarr"
            for f in RP_FLOWS
            for vs in RP_V_S
            for s in RP_STRATEGIES
        ],
    output:
        populations=f"{RP_DIR}/populations.csv",
        guided=f"{RP_DIR}/guided.csv",
        table=report(
            f"{RP_DIR}/table.csv",
            caption="../report/random_pool.rst",
            category="Studies",
            labels={"study": "random pool", "content": "table"},
        ),
        pdf="results/figures/studies/random_pool.pdf",
        png=report(
            "results/figures/studies/random_pool.png",
            caption="../report/random_pool.rst",
            category="Studies",
            labels={"study": "random pool", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/random_pool/table.log",
    conda:
        CONDA_ENV
    params:
        flows=RP_FLOWS,
        speeds=[(f, vs) for f in RP_FLOWS for vs in RP_V_S],
        guided=[(f, vs, s) for f in RP_FLOWS for vs in RP_V_S for s in RP_STRATEGIES],
        version=VERSION,
        code=code("random_pool_table.py"),
    script:
        "../scripts/random_pool_table.py"


STUDY_OUTPUTS += RP_OUT
