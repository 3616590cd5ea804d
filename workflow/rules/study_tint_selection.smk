# Study: targets chosen by their exploitable performance (issue 25, item 1; the paper's
# Discussion: "target selection could instead be based on the typical interception time
# T_int, favoring trajectories that remain high-performing when they are likely to be closely
# tracked"). Per flow, speed and guided strategy: T_int (median time to first tracking) of the
# ordinary guided run, the population ranked by chi_z over [T_int, T], and the guided run
# against it (rule study_guided_run) from the same initial positions. Config key
# tint_selection_study (config/studies/tint_selection.yaml).

TINT = config["tint_selection_study"]
TINT_V_S = speed_tokens(TINT["v_s"], "tint_selection_study.v_s") if TINT["v_s"] else GUIDED_V_S
TINT_VARIANT = TINT["variant"]
TINT_STRATEGIES = TINT["strategies"]
TINT_DIR = "results/studies/tint_selection"
# one pair per flow, speed and strategy: the run against the T_int population, the
# ordinary run
TINT_PAIRS = [
    {
        "flow": f,
        "v_s": vs,
        "strategy": s,
        "alt": study_guided_path(
            "tint_selection", f, f"tint-{TINT_VARIANT}-{s}", TINT_VARIANT, vs, s
        ),
        "ref": f"{guided_dir(f)}/{TINT_VARIANT}/vs{vs}/{s}.zarr",
        "alt_targets": f"{TINT_DIR}/{f}/tint-{TINT_VARIANT}-{s}/targets/vs{vs}.zarr",
        "ref_targets": f"{target_dir(f)}/vs{vs}.zarr",
    }
    for f in GUIDED_FLOWS
    for vs in TINT_V_S
    for s in TINT_STRATEGIES
]


rule tint_targets:
    input:
        runs=lambda wc: pool_runs_at(wc.flow, wc.vs),
        guided=lambda wc: f"{guided_dir(wc.flow)}/{wc.variant}/vs{wc.vs}/{wc.strategy}.zarr",
    output:
        directory(f"{TINT_DIR}/{{flow}}/tint-{{variant}}-{{strategy}}/targets/vs{{vs}}.zarr"),
    log:
        f"{LOGS}/studies/tint_selection/{{flow}}/targets-{{variant}}-{{strategy}}-vs{{vs}}.log",
    wildcard_constraints:
        strategy="|".join(GUIDED_NAMES),
        variant=r"[A-Za-z0-9_]+",
    conda:
        CONDA_ENV
    params:
        n_target=config["targets"]["n_target"],
        statistic=TINT["statistic"],
        version=VERSION,
        code=code("tint_targets.py"),
    script:
        "../scripts/tint_targets.py"


rule tint_selection_table:
    input:
        alt=[p["alt"] for p in TINT_PAIRS],
        ref=[p["ref"] for p in TINT_PAIRS],
        targets=[p[k] for p in TINT_PAIRS for k in ("alt_targets", "ref_targets")],
        cards=[card_of(f) for f in GUIDED_FLOWS],
    output:
        runs=f"{TINT_DIR}/runs.csv",
        table=report(
            f"{TINT_DIR}/table.csv",
            caption="../report/tint_selection.rst",
            category="Studies",
            labels={"study": "T_int selection", "content": "table"},
        ),
        pdf="results/figures/studies/tint_selection.pdf",
        png=report(
            "results/figures/studies/tint_selection.png",
            caption="../report/tint_selection.rst",
            category="Studies",
            labels={"study": "T_int selection", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/tint_selection/table.log",
    conda:
        CONDA_ENV
    params:
        pairs=TINT_PAIRS,
        flows=GUIDED_FLOWS,
        version=VERSION,
        code=code("tint_selection_table.py"),
    script:
        "../scripts/tint_selection_table.py"


STUDY_OUTPUTS += [f"{TINT_DIR}/table.csv", "results/figures/studies/tint_selection.pdf"]
