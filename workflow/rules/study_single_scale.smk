# Study: a single-scale flow (issue 25, item 5; the paper's first open question: "whether
# the advantage of trajectory guidance relies on multiscale turbulence or persists in
# single-scale flows"). Config config/studies/single_scale.yaml (key single_scale_study):
# its flows: are single-scale synthetic flows (flow source single_scale,
# workflow/rules/flow_single_scale.smk) run through the ordinary chain (local sweeps,
# targets, guided, swarm); this rule lines their tables up beside the existing results of
# the DNS flows single_scale_study.reference_flows (not in flows:, so no rule here makes
# them: they must exist) and the Reynolds ladder's fitted guidance ratio
# (turbnav.study.single_scale). Included only when the key is given (Snakefile), after
# guided.smk and swarm.smk.

SS = config["single_scale_study"]
SS_DIR = "results/studies/single_scale"
SS_FLOWS = list(FLOWS)
SS_REFS = list(SS["reference_flows"])
SS_REF_GUIDED = SS.get("reference_guided") or {}
SS_REF_SWARM = list(SS.get("reference_swarm_flows") or [])
# the guided runs of each flow: every configured variant of the flows run here, the listed
# variants of the reference flows
SS_GUIDED = {n: guided_runs(n) for n in SS_FLOWS if n in GUIDED_FLOWS}
for _v, _names in SS_REF_GUIDED.items():
    for _n in _names:
        SS_GUIDED.setdefault(_n, []).extend(guided_runs(_n, variants=[_v]))
SS_SWARM = {n: f"{swarm_dir(n)}/summary.csv" for n in SS_FLOWS if n in SWARM_FLOWS}
SS_SWARM.update({n: f"{swarm_dir(n)}/summary.csv" for n in SS_REF_SWARM})
SS_OUT = [
    f"{SS_DIR}/table.csv",
    f"{SS_DIR}/ladder.csv",
    f"{SS_DIR}/table.md",
    "results/figures/studies/single_scale.pdf",
    "results/figures/studies/single_scale.png",
]


rule single_scale_study:
    input:
        cards=[card_of(n) for n in SS_FLOWS + SS_REFS],
        optimum=[f"{local_dir(n)}/optimum.csv" for n in SS_FLOWS + SS_REFS],
        guided=[p for runs in SS_GUIDED.values() for p in runs],
        swarm=list(SS_SWARM.values()),
    output:
        table=report(
            f"{SS_DIR}/table.csv",
            caption="../report/single_scale.rst",
            category="Studies",
            labels={"study": "single-scale flow", "content": "table"},
        ),
        ladder=f"{SS_DIR}/ladder.csv",
        md=f"{SS_DIR}/table.md",
        pdf="results/figures/studies/single_scale.pdf",
        png=report(
            "results/figures/studies/single_scale.png",
            caption="../report/single_scale.rst",
            category="Studies",
            labels={"study": "single-scale flow", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/single_scale.log",
    conda:
        CONDA_ENV
    params:
        kinds={
            **{n: SS.get("kind", "single_scale") for n in SS_FLOWS},
            **{n: SS.get("reference_kind", "dns") for n in SS_REFS},
        },
        guided=SS_GUIDED,
        swarm=SS_SWARM,
        swarm_variant=SWARM["variant"],
        swarm_p_targets=[p for p in SWARM["p_target"] if p < 1],
        swarm_T_ps=list(SWARM["T_p_T_E"]),
        swarm_p=SS.get("swarm_p_target", 0.5),
        swarm_T_p=SS.get("swarm_T_p_T_E", 1.0),
        ladder=SS.get("ladder"),
        version=VERSION,
        code=code("single_scale_study.py"),
    script:
        "../scripts/single_scale_study.py"


STUDY_OUTPUTS += SS_OUT
