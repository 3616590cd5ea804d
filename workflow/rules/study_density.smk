# The rules of the denser-populations study; its config, globals and path functions are in
# study_density_paths.smk (included before this file: the Snakefile).

# every (flow, v_s, design, N_target, strategy) of the table, the reference N included
DN_ROWS = [
    (f, vs, d, int(n), s)
    for f in DN_FLOWS
    for d in DN["designs"]
    for vs in DN_SPEEDS[d]
    for n in sorted(set(DN["n_target"]) | {DN_REF})
    for s in DN_STRATEGIES
]


rule density_local_run:
    input:
        store=store_input,
        card=card_input,
    output:
        directory(f"{DN_DIR}/{{flow}}/pool/vs{{vs}}/{{strategy}}-{{param}}-r{{rep}}.zarr"),
    log:
        f"{LOGS}/studies/density/{{flow}}/vs{{vs}}/{{strategy}}-{{param}}-r{{rep}}.log",
    wildcard_constraints:
        strategy="|".join(re.escape(s) for s in POOL_STRATEGIES),
        param=r"[0-9.e+-]+",
        rep=r"[1-9][0-9]*",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        replicate=lambda wc: int(wc.rep),
        version=VERSION,
        code=LOCAL_RUN_CODE[False],
    run:
        run_job(local_job, "local_run.py", **locals())


rule density_targets:
    input:
        runs=lambda wc: density_pool_runs(wc.flow, wc.vs, *parse_population(wc.population)),
    output:
        directory(f"{DN_DIR}/{{flow}}/{{population}}/targets/vs{{vs}}.zarr"),
    log:
        f"{LOGS}/studies/density/{{flow}}/{{population}}/targets_vs{{vs}}.log",
    wildcard_constraints:
        population=r"(top|frac)[1-9][0-9]*",
    conda:
        CONDA_ENV
    params:
        n_runs=lambda wc: len(pool_runs_at(wc.flow, wc.vs)),
        n_reference=DN_REF,
        version=VERSION,
        code=code("density_targets.py"),
    script:
        "../scripts/density_targets.py"


rule density_table:
    input:
        cards=[card_of(f) for f in DN_FLOWS],
        targets=[density_targets_path(f, d, n, vs) for f, vs, d, n, s in DN_ROWS],
        guided=[density_guided_path(f, d, n, vs, s) for f, vs, d, n, s in DN_ROWS],
        reference=[density_guided_path(f, d, DN_REF, vs, s) for f, vs, d, n, s in DN_ROWS],
        # the ordinary population and its pool, to check that it is the N = n_reference
        # point of both designs
        ordinary=[f"{target_dir(f)}/vs{vs}.zarr" for f in DN_FLOWS for vs in DN_V_S],
        pool=[r for f in DN_FLOWS for vs in DN_V_S for r in pool_runs_at(f, vs)],
    output:
        table=report(
            f"{DN_DIR}/table.csv",
            caption="../report/density.rst",
            category="Studies",
            labels={"study": "density", "content": "table"},
        ),
        spread=f"{DN_DIR}/spread.csv",
        check=f"{DN_DIR}/reference_check.csv",
        pdf="results/figures/studies/density.pdf",
        png=report(
            "results/figures/studies/density.png",
            caption="../report/density.rst",
            category="Studies",
            labels={"study": "density", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/density/table.log",
    conda:
        CONDA_ENV
    params:
        flows=DN_FLOWS,
        rows=DN_ROWS,
        speeds=[(f, vs) for f in DN_FLOWS for vs in DN_V_S],
        n_pool_runs=[len(pool_runs_at(f, vs)) for f in DN_FLOWS for vs in DN_V_S],
        n_reference=DN_REF,
        version=VERSION,
        code=code("density_table.py"),
    script:
        "../scripts/density_table.py"


STUDY_OUTPUTS += DN_OUT
