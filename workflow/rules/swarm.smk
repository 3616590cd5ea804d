# Swarm navigation (paper Sec. IV): one job per (variant, size, v_s, p_target, T_p, replicate)
# and the swarm summary (Fig. 5 is in figures.smk). The guided parameters are those of one
# guided variant: swarm.variant, and each of swarm.compare_variants beside it.
# Run paths: results/swarm/<flow>/<variant>-<j_stay>/vs<v_s>/p<p>-Tp<T>[-N<N>][-r<r>].zarr;
# the main size (the first of swarm.n_swimmers) has no -N part and replicate 0 no -r part,
# so a config without replicates, sizes or compared variants has the paths of old.
from turbnav.pipeline.config import swarm_variant_params
from turbnav.pipeline.runpaths import SIZE_PATTERN
from turbnav.pipeline.swarm_job import swarm_job

# (config/config.yaml, which every config is merged over, has a swarm: block; swarm.v_s: []
# runs none)
SWARM = config["swarm"]
SWARM_J = SWARM["j_stay"]
SWARM_LABEL = f"{SWARM['variant']}-{SWARM_J}"
SWARM_V_S = RUNS.swarm_speeds
SWARM_P = RUNS.swarm_p
SWARM_TP = RUNS.swarm_tp
SWARM_VARIANTS = RUNS.swarm_variants
# guided.variants and the swarm-only swarm.variants, each resolved over its base
SWARM_VARIANT_PARAMS = swarm_variant_params(config)
SWARM_SIZES = RUNS.swarm_sizes
SWARM_FLOWS = [n for n in FLOWS if n in (SWARM["flows"] or FLOWS)]
if not (SWARM_V_S and GUIDED_VARIANTS):
    SWARM_FLOWS = []
# the run paths (RUNS: guided.smk); these supersede the functions of the same name in
# common.smk, which know no variants beside swarm.variant, sizes or replicates
swarm_run_path = RUNS.swarm_run_path
swarm_replicates = RUNS.swarm_replicates
swarm_runs = RUNS.swarm_runs


# the job runs in process or as a script (run_job, workflow/rules/common.smk)
rule swarm_run:
    input:
        store=store_input,
        card=card_input,
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    output:
        directory(
            f"results/swarm/{{flow}}/{{variant}}-{SWARM_J}/vs{{vs}}/p{{p}}-Tp{{tp}}{{size}}{{rep}}.zarr"
        ),
    log:
        f"{LOGS}/swarm/{{flow}}/{{variant}}-{SWARM_J}/vs{{vs}}/p{{p}}-Tp{{tp}}{{size}}{{rep}}.log",
    wildcard_constraints:
        variant="|".join(re.escape(v) for v in SWARM_VARIANTS),
        p=r"[0-9.e+-]+",
        tp=r"[0-9.e+-]+",
        size=SIZE_PATTERN,
        rep=REPLICATE_PATTERN,
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant_name=lambda wc: wc.variant,
        variant=lambda wc: SWARM_VARIANT_PARAMS[wc.variant],
        j_stay=SWARM_J,
        n_swimmers=lambda wc: RUNS.size_of(wc.size),
        replicate=lambda wc: replicate_of(wc.rep),
        version=VERSION,
        code=code("swarm_run.py"),
    run:
        run_job(swarm_job, "swarm_run.py", **locals())


rule swarm_summary:
    input:
        runs=lambda wc: swarm_runs(wc.flow),
        optimum="results/local/{flow}/optimum.csv",
    output:
        summary=report(
            f"results/swarm/{{flow}}/{SWARM_LABEL}/summary.csv",
            caption="../report/swarm_summary.rst",
            category="Tables",
            subcategory="{flow}",
        ),
        runs=f"results/swarm/{{flow}}/{SWARM_LABEL}/runs.csv",
    log:
        f"{LOGS}/swarm/{{flow}}/{SWARM_LABEL}/summary.log",
    conda:
        CONDA_ENV
    params:
        version=VERSION,
        code=code("swarm_summary.py"),
    script:
        "../scripts/swarm_summary.py"
