# Study: segments and switching (issue 25, item 2). Per flow, speed, strategy and number of
# segments n: the guided run against populations of trajectory segments ranked over each
# of n windows of T/n, switched at the window boundaries (turbnav.pipeline.segments_job, in
# the frame of the guided job), paired with the ordinary guided run (n = 1) from the same
# positions. Config key segments_study (config/studies/segments.yaml).

from turbnav.pipeline.segments_job import segments_job

SEG = config["segments_study"]
SEG_V_S = speed_tokens(SEG["v_s"], "segments_study.v_s") if SEG["v_s"] else GUIDED_V_S
SEG_VARIANT = SEG["variant"]
SEG_DIR = "results/studies/segments"
SEG_PAIRS = [
    {
        "flow": f,
        "v_s": vs,
        "strategy": s,
        "n_segments": n,
        "alt": f"{SEG_DIR}/{f}/nseg{n}/{SEG_VARIANT}/vs{vs}/{s}.zarr",
        "ref": f"{guided_dir(f)}/{SEG_VARIANT}/vs{vs}/{s}.zarr",
    }
    for f in GUIDED_FLOWS
    for vs in SEG_V_S
    for s in SEG["strategies"]
    for n in SEG["n_segments"]
]


# the job runs in process or as a script (run_job, workflow/rules/common.smk)
rule segments_guided_run:
    input:
        store=store_input,
        card=card_input,
        runs=lambda wc: pool_runs_at(wc.flow, wc.vs),
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    output:
        directory(f"{SEG_DIR}/{{flow}}/nseg{{n}}/{{variant}}/vs{{vs}}/{{strategy}}.zarr"),
    log:
        f"{LOGS}/studies/segments/{{flow}}/nseg{{n}}/{{variant}}/vs{{vs}}/{{strategy}}.log",
    wildcard_constraints:
        n=r"[0-9]+",
        strategy="|".join(GUIDED_NAMES),
        variant=r"[A-Za-z0-9_-]+",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant=lambda wc: GUIDED["variants"][wc.variant],
        n_segments=lambda wc: int(wc.n),
        n_target=config["targets"]["n_target"],
        version=VERSION,
        code=code("segments_guided_run.py"),
    run:
        run_job(segments_job, "segments_guided_run.py", **locals())


rule segments_table:
    input:
        alt=[p["alt"] for p in SEG_PAIRS],
        ref=[p["ref"] for p in SEG_PAIRS],
        cards=[card_of(f) for f in GUIDED_FLOWS],
    output:
        runs=f"{SEG_DIR}/runs.csv",
        table=report(
            f"{SEG_DIR}/table.csv",
            caption="../report/segments.rst",
            category="Studies",
            labels={"study": "segments", "content": "table"},
        ),
        pdf="results/figures/studies/segments.pdf",
        png=report(
            "results/figures/studies/segments.png",
            caption="../report/segments.rst",
            category="Studies",
            labels={"study": "segments", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/segments/table.log",
    conda:
        CONDA_ENV
    params:
        pairs=SEG_PAIRS,
        flows=GUIDED_FLOWS,
        version=VERSION,
        code=code("segments_table.py"),
    script:
        "../scripts/segments_table.py"


STUDY_OUTPUTS += [f"{SEG_DIR}/table.csv", "results/figures/studies/segments.pdf"]
