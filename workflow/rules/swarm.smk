# Swarm navigation (paper Sec. IV): one job per (variant, size, v_s, p_target, T_p, replicate)
# and the swarm summary (Fig. 5 is in figures.smk). The guided parameters are those of one
# guided variant: swarm.variant, and each of swarm.compare_variants beside it.
# Run paths: results/swarm/<flow>/<variant>-<j_stay>/vs<v_s>/p<p>-Tp<T>[-N<N>][-r<r>].zarr;
# the main size (the first of swarm.n_swimmers) has no -N part and replicate 0 no -r part,
# so a config without replicates, sizes or compared variants has the paths of old.
from turbnav.pipeline.config import swarm_sizes, swarm_variants
from turbnav.pipeline.swarm_job import swarm_job

# (config/config.yaml, which every config is merged over, has a swarm: block; swarm.v_s: []
# runs none)
SWARM = config["swarm"]
SWARM_J = SWARM["j_stay"]
SWARM_LABEL = f"{SWARM['variant']}-{SWARM_J}"
SWARM_V_S = speed_tokens(SWARM["v_s"], "swarm.v_s")
SWARM_P = [fmt_value(p) for p in SWARM["p_target"]]
SWARM_TP = [fmt_value(t) for t in SWARM["T_p_T_E"]]
SWARM_VARIANTS = swarm_variants(config)
SWARM_SIZES = swarm_sizes(config)
SWARM_REPLICATES = int(SWARM["replicates"])
SWARM_FLOWS = [n for n in FLOWS if n in (SWARM["flows"] or FLOWS)]
if not (SWARM_V_S and GUIDED_VARIANTS):
    SWARM_FLOWS = []


def size_part(n):
    """The size part of a swarm run's file name: none for the main size."""
    return "" if int(n) == SWARM_SIZES[0] else f"-N{int(n)}"


# (these supersede the definitions of the same name in common.smk, which know no variants
# beside swarm.variant, sizes or replicates)
def swarm_run_path(flow, vs, p, tp, variant=None, n=None, replicate=0):
    """One swarm run; ``variant`` (default swarm.variant), size ``n`` (default the main one)."""
    d = f"results/swarm/{flow}/{variant or SWARM['variant']}-{SWARM_J}/vs{vs}"
    tail = size_part(n or SWARM_SIZES[0]) + replicate_part(replicate)
    return f"{d}/p{p}-Tp{tp}{tail}.zarr"


def swarm_replicates(flow, vs, p, tp, variant=None, n=None):
    """Every replicate of one swarm configuration."""
    return [swarm_run_path(flow, vs, p, tp, variant, n, r) for r in range(SWARM_REPLICATES)]


def swarm_runs(flow):
    """Every swarm run of a flow: each variant, size, speed, p_target, T_p and replicate."""
    return [
        r
        for var in SWARM_VARIANTS
        for n in SWARM_SIZES
        for vs in SWARM_V_S
        for p in SWARM_P
        for tp in SWARM_TP
        for r in swarm_replicates(flow, vs, p, tp, var, n)
    ]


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
        size=r"(-N[0-9]+)?",
        rep=r"(-r[1-9][0-9]*)?",
    conda:
        CONDA_ENV
    threads: THREADS_SWIM
    params:
        swimmers=config["swimmers"],
        variant_name=lambda wc: wc.variant,
        variant=lambda wc: GUIDED["variants"][wc.variant],
        j_stay=SWARM_J,
        n_swimmers=lambda wc: int(wc.size[2:]) if wc.size else SWARM_SIZES[0],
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
