# Study: denser target populations (issue 25, item 4; the paper's Discussion: "a denser
# target population would reduce typical interception distances"). Config
# config/studies/density.yaml (key density_study). Per flow, speed and N_target two
# populations (turbnav.study.density): top<N>, the N best of the ordinary pool (fixed pool),
# and frac<N>, the N best of a pool that grows with N at the paper's selected fraction
# (n_target / 13 pool runs x n_swimmers), from initial-position replicates of the pool runs
# (rule density_local_run, the job of rule local_run, turbnav.pipeline.local_job, with
# params.replicate). N = targets.n_target is the ordinary population in both designs: its
# point is the ordinary guided run (the table checks the selection). Guided runs against
# each population are rule study_guided_run (study_common.smk); the table compares them
# with the ordinary guided run from the same positions.
# Included only when the key is given (Snakefile), after guided.smk and study_common.smk.
from turbnav.study.density import parse_population, population_name, replicates_needed

DN = config["density_study"]
DN_DIR = "results/studies/density"
DN_V_S = speed_tokens(DN["v_s"], "density_study.v_s")
# the fixed-fraction design needs replicates of every pool run: it may run at fewer speeds
DN_FRAC_V_S = (
    speed_tokens(DN["frac_v_s"], "density_study.frac_v_s") if DN.get("frac_v_s") else DN_V_S
)
DN_REF = int(config["targets"]["n_target"])
DN_N_SWIMMERS = int(config["swimmers"]["n_swimmers"])
DN_VARIANT = DN["variant"]
DN_STRATEGIES = list(DN["strategies"])
DN_FLOWS = list(FLOWS)
DN_SPEEDS = {"top": DN_V_S, "frac": DN_FRAC_V_S}
for _vs in DN_FRAC_V_S:
    if _vs not in DN_V_S:
        raise ValueError(f"density_study.frac_v_s: {_vs} is not in density_study.v_s")
for _vs in DN_V_S:
    if _vs not in V_S:
        raise ValueError(f"density_study.v_s: {_vs} is not a local speed (local.v_s)")
DN_OUT = [
    f"{DN_DIR}/table.csv",
    f"{DN_DIR}/spread.csv",
    "results/figures/studies/density.pdf",
    "results/figures/studies/density.png",
]


def density_pool_path(flow, vs, run, replicate):
    """Replicate ``replicate`` of pool run ``run`` (an ordinary pool run's path): the
    ordinary run for replicate 0, the study's run for r >= 1."""
    if replicate == 0:
        return run
    name = Path(run).name[: -len(".zarr")]
    return f"{DN_DIR}/{flow}/pool/vs{vs}/{name}-r{int(replicate)}.zarr"


def density_pool_runs(flow, vs, design, n_target):
    """The pool runs a population reads, replicate after replicate (each in the order of
    pool_runs_at, the order of the ordinary population)."""
    n_rep = 1 if design == "top" else replicates_needed(n_target, DN_N_SWIMMERS, DN_REF)
    return [
        density_pool_path(flow, vs, run, r) for r in range(n_rep) for run in pool_runs_at(flow, vs)
    ]


def density_targets_path(flow, design, n_target, vs):
    if int(n_target) == DN_REF:
        return f"{target_dir(flow)}/vs{vs}.zarr"
    return f"{DN_DIR}/{flow}/{population_name(design, n_target)}/targets/vs{vs}.zarr"


def density_guided_path(flow, design, n_target, vs, strategy):
    if int(n_target) == DN_REF:
        return f"{guided_dir(flow)}/{DN_VARIANT}/vs{vs}/{strategy}.zarr"
    pop = population_name(design, n_target)
    return study_guided_path("density", flow, pop, DN_VARIANT, vs, strategy)
