# Guided navigation (paper Sec. III), per flow: one job per (variant, v_s, strategy) against
# the target population of that speed, and the guided summary table. A variant is a named
# set of guided parameters (config guided.variants); adding a speed, strategy or variant
# runs only the new jobs and the summary. guided.flows picks the flows that run it.
# guided.replicates: each run from that many initial-position seeds; replicate 0 is at
# results/guided/<flow>/<variant>/vs<v_s>/<strategy>.zarr (the path of old), replicate
# r >= 1 at <strategy>-r<r>.zarr.

from turbnav.pipeline.guided_job import guided_job
from turbnav.pipeline.runpaths import REPLICATE_PATTERN, RunPaths, replicate_of
from turbnav.swim.modes import GUIDED_NAMES

# (config/config.yaml, which every config is merged over, has a guided: block;
# guided.strategies: [] runs none)
GUIDED = config["guided"]
# every guided and swarm run path (turbnav.pipeline.runpaths); guided_runs supersedes the
# function of that name in common.smk, which knows no replicates
RUNS = RunPaths(config)
GUIDED_V_S = RUNS.guided_speeds
GUIDED_STRATEGIES = RUNS.guided_strategies
GUIDED_VARIANTS = RUNS.guided_variants
GUIDED_FLOWS = [n for n in FLOWS if n in (GUIDED["flows"] or FLOWS)]
if not (GUIDED_STRATEGIES and GUIDED_VARIANTS):
    GUIDED_FLOWS = []
guided_runs = RUNS.guided_runs


# the job runs in process or as a script (run_job, workflow/rules/common.smk)
rule guided_run:
    input:
        store=store_input,
        card=card_input,
        targets="results/targets/{flow}/vs{vs}.zarr",
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    output:
        directory("results/guided/{flow}/{variant}/vs{vs}/{strategy}{rep}.zarr"),
    log:
        f"{LOGS}/guided/{{flow}}/{{variant}}/vs{{vs}}/{{strategy}}{{rep}}.log",
    wildcard_constraints:
        strategy="|".join(GUIDED_NAMES),
        variant=r"[A-Za-z0-9_-]+",
        rep=REPLICATE_PATTERN,
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant=lambda wc: GUIDED["variants"][wc.variant],
        replicate=lambda wc: replicate_of(wc.rep),
        version=VERSION,
        code=code("guided_run.py"),
    run:
        run_job(guided_job, "guided_run.py", **locals())


rule guided_summary:
    input:
        runs=lambda wc: guided_runs(wc.flow),
        optimum="results/local/{flow}/optimum.csv",
    output:
        summary=report(
            "results/guided/{flow}/summary.csv",
            caption="../report/guided_summary.rst",
            category="Tables",
            subcategory="{flow}",
        ),
        runs="results/guided/{flow}/runs.csv",
    log:
        f"{LOGS}/guided/{{flow}}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("guided_summary.py"),
    script:
        "../scripts/guided_summary.py"
