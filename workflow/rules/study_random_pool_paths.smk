# Study: random-direction trajectories in the target pool (issue 25, item 3; the paper's
# Discussion: "including trajectories with fixed random swimming directions could broaden
# the target population"). Config config/studies/random_pool.yaml (key random_pool_study).
# Per flow and speed: n_random_runs runs of swimmers with fixed isotropic random headings
# (strategy random_dir, turbnav.swim.random_direction; the job of rule local_run in a fresh
# process, so the strategy never enters this process's registry and joins no local sweep,
# Fig. 1 or table), the target population from the ordinary pool plus those runs (the
# paper's rule), guided runs against it (rule study_guided_run, study_common.smk), and the
# tables and figure against the paper's population (turbnav.study.random_pool).
# Included only when the key is given (Snakefile), after guided.smk and study_common.smk.

RP = config["random_pool_study"]
RP_V_S = speed_tokens(RP["v_s"], "random_pool_study.v_s") if RP.get("v_s") else V_S
RP_N_RUNS = int(RP.get("n_random_runs", 1))
RP_VARIANT = RP.get("variant", "paper")
RP_STRATEGIES = list(RP.get("strategies", ["greedy", "pred"]))
RP_DIR = "results/studies/random_pool"
RP_FLOWS = list(FLOWS)
RP_OUT = [
    f"{RP_DIR}/table.csv",
    "results/figures/studies/random_pool.pdf",
    "results/figures/studies/random_pool.png",
]


def random_pool_run_path(flow, vs, replicate=0):
    """The random-direction run ``replicate`` of a flow at speed token ``vs``."""
    rep = f"-r{int(replicate)}" if replicate else ""
    return f"{RP_DIR}/{flow}/pool/vs{vs}/random_dir{rep}.zarr"
