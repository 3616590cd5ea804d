# Tuning study (config tuning:, e.g. config/studies/swarm_tuning.yaml): an Optuna study per
# speed over the swarm's guided parameters on the training flows, the best values checked on
# held-out flows against the paper's variant and the baseline, and one figure. The flows are
# those of the config's flows: list (merge the study config over config/ensemble.yaml).
from turbnav.pipeline.tuning_job import check_tuning

TUNING = config.get("tuning")
TUNING_OUTPUTS = []
if TUNING:
    TUNING_V_S = speed_tokens(TUNING["v_s"], "tuning.v_s")
    check_tuning(TUNING, list(FLOWS), list(SWARM_VARIANT_PARAMS), TUNING_V_S, V_S)
    TUNING_DIR = f"results/tuning/{TUNING['name']}"
    TUNING_TRAIN = list(TUNING["train_flows"])
    TUNING_ALL = TUNING_TRAIN + list(TUNING["test_flows"])
    TUNING_VARIANT = SWARM_VARIANT_PARAMS[TUNING["variant"]]
    TUNING_N = TUNING["n_swimmers"] or config["swimmers"]["n_swimmers"]
    TUNING_SPEED = dict(zip(TUNING_V_S, TUNING["v_s"]))

    rule tune_swarm:
        input:
            stores=[flow_store(n) for n in TUNING_TRAIN],
            cards=[card_of(n) for n in TUNING_TRAIN],
            optima=lambda wc: [f"{local_dir(n)}/vs{wc.vs}/optimum.csv" for n in TUNING_TRAIN],
        output:
            trials=f"{TUNING_DIR}/vs{{vs}}/trials.csv",
            importance=f"{TUNING_DIR}/vs{{vs}}/importance.csv",
            best=f"{TUNING_DIR}/vs{{vs}}/best.json",
        log:
            f"{LOGS}/tuning/{TUNING['name']}/vs{{vs}}/tune.log",
        conda:
            "../envs/turbnav-tune.yaml"
        threads: THREADS_SWIM
        params:
            tuning=TUNING,
            flows=TUNING_TRAIN,
            variant=TUNING_VARIANT,
            swimmers=config["swimmers"],
            n_swimmers=TUNING_N,
            speed=lambda wc: TUNING_SPEED[wc.vs],
            version=VERSION,
            code=code("tune_swarm.py"),
        script:
            "../scripts/tune_swarm.py"

    rule tune_holdout:
        input:
            stores=[flow_store(n) for n in TUNING_ALL],
            cards=[card_of(n) for n in TUNING_ALL],
            optima=lambda wc: [f"{local_dir(n)}/vs{wc.vs}/optimum.csv" for n in TUNING_ALL],
            best=f"{TUNING_DIR}/vs{{vs}}/best.json",
        output:
            rows=f"{TUNING_DIR}/vs{{vs}}/holdout_runs.csv",
            summary=f"{TUNING_DIR}/vs{{vs}}/holdout.csv",
        log:
            f"{LOGS}/tuning/{TUNING['name']}/vs{{vs}}/holdout.log",
        conda:
            "../envs/turbnav-tune.yaml"
        threads: THREADS_SWIM
        params:
            tuning=TUNING,
            flows=TUNING_ALL,
            variant=TUNING_VARIANT,
            swimmers=config["swimmers"],
            n_swimmers=TUNING_N,
            speed=lambda wc: TUNING_SPEED[wc.vs],
            version=VERSION,
            code=code("tune_holdout.py"),
        script:
            "../scripts/tune_holdout.py"

    rule tuning_figure:
        input:
            trials=expand(f"{TUNING_DIR}/vs{{vs}}/trials.csv", vs=TUNING_V_S),
            importance=expand(f"{TUNING_DIR}/vs{{vs}}/importance.csv", vs=TUNING_V_S),
            holdout=expand(f"{TUNING_DIR}/vs{{vs}}/holdout.csv", vs=TUNING_V_S),
            rows=expand(f"{TUNING_DIR}/vs{{vs}}/holdout_runs.csv", vs=TUNING_V_S),
        output:
            pdf=f"results/figures/tuning-{TUNING['name']}.pdf",
            png=report(
                f"results/figures/tuning-{TUNING['name']}.png",
                caption="../report/tuning.rst",
                category="Studies",
                labels={"study": "tuning", "content": TUNING["name"]},
            ),
            table=report(
                f"{TUNING_DIR}/summary.csv",
                caption="../report/tuning_table.rst",
                category="Studies",
                labels={"study": "tuning", "content": "table"},
            ),
        log:
            f"{LOGS}/tuning/{TUNING['name']}/figure.log",
        conda:
            "../envs/turbnav-tune.yaml"
        params:
            speeds=TUNING_V_S,
            version=VERSION,
            code=code("tuning_figure.py"),
        script:
            "../scripts/tuning_figure.py"

    TUNING_OUTPUTS = rules.tuning_figure.output

    rule tuning:
        input:
            TUNING_OUTPUTS,
