# What the target-population studies of issue 25 share (config/studies/*.yaml): guided runs
# against an alternative target population. A study writes its population to
#   results/studies/<study>/<flow>/<population>/targets/vs<v_s>.zarr
# (the format of turbnav.study.targets.build_target_population) and this rule runs the one
# guided job (turbnav.pipeline.guided_job, the job of rule guided_run) against it, from the
# initial positions of the ordinary guided run of that speed and replicate: the difference
# to results/guided/<flow>/<variant>/vs<v_s>/<strategy>.zarr is paired per swimmer
# (turbnav.study.population_studies). Included after guided.smk, whose globals it reads;
# the path of a run is study_guided_path (workflow/rules/common.smk).


rule study_guided_run:
    input:
        store=store_input,
        card=card_input,
        targets="results/studies/{study}/{flow}/{population}/targets/vs{vs}.zarr",
        optimum="results/local/{flow}/vs{vs}/optimum.csv",
    output:
        directory(
            "results/studies/{study}/{flow}/{population}/guided/{variant}/vs{vs}/{strategy}{rep}.zarr"
        ),
    log:
        f"{LOGS}/studies/{{study}}/{{flow}}/{{population}}/{{variant}}/vs{{vs}}/{{strategy}}{{rep}}.log",
    wildcard_constraints:
        study=r"[A-Za-z0-9_]+",
        population=r"[A-Za-z0-9_.+-]+",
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
