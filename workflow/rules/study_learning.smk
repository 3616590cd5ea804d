# Study: learned navigation policies against the paper's strategies (issue 26, items 2 and
# 3). Config config/studies/learning.yaml (key learning_study): each entry of
# learning_study.policies is a policy kind trained per speed on the training flows (kind
# local_linear: CMA-ES over a linear heading of the local observation, turbnav.rl.train,
# against the better of surf and CGA; kind guided_switch: CMA-ES over when guided swimmers
# intercept, abandon or switch targets, turbnav.rl.switching, against pred), evaluated
# beside its baseline on every flow from the same swimmers, then one table and one figure.
# A further kind is one more entry of policies: and of turbnav.pipeline.learning_job.KINDS.
# The flows' local runs must exist (their summaries give the local baseline, their targets
# and optima the guided kinds'); the rules here run only swimmers of the study.
# Included only when the key is given (Snakefile), after local.smk.
from turbnav.pipeline.learning_job import check_learning, guided_inputs

LS = config["learning_study"]
check_learning(LS, FLOWS, V_S, speed_tokens, config["guided"]["variants"])
LS_DIR = "results/studies/learning"
LS_TRAIN = list(LS["train_flows"])
LS_EVAL = LS_TRAIN + list(LS["test_flows"])
LS_POLICIES = LS["policies"]
LS_SPEEDS = {
    p: dict(zip(speed_tokens(pol["v_s"], f"learning_study.policies.{p}.v_s"), pol["v_s"]))
    for p, pol in LS_POLICIES.items()
}
LS_KEYS = [(p, vs, f) for p in LS_POLICIES for vs in LS_SPEEDS[p] for f in LS_EVAL]
LS_CURVES = [(p, vs) for p in LS_POLICIES for vs in LS_SPEEDS[p]]
LS_OUT = [
    f"{LS_DIR}/table.csv",
    f"{LS_DIR}/flows.csv",
    f"{LS_DIR}/table.md",
    "results/figures/studies/learning.pdf",
    "results/figures/studies/learning.png",
]


wildcard_constraints:
    policy="|".join(re.escape(p) for p in LS_POLICIES),


# the baseline of every policy kind so far: the better of surf and CGA at the speed, each
# at its parameter, all chosen on the training flows' local summaries (a rule of its own, so
# that an edit of the table code does not rerun the training)
rule learning_baseline:
    input:
        summaries=[f"{local_dir(n)}/summary.csv" for n in LS_TRAIN],
    output:
        baseline=f"{LS_DIR}/{{policy}}/vs{{vs}}/baseline.json",
        table=f"{LS_DIR}/{{policy}}/vs{{vs}}/baseline.csv",
    log:
        f"{LOGS}/studies/learning/{{policy}}/vs{{vs}}/baseline.log",
    conda:
        CONDA_ENV
    params:
        flows=LS_TRAIN,
        version=VERSION,
        code=code("learning_baseline.py"),
    script:
        "../scripts/learning_baseline.py"


rule learning_train:
    input:
        stores=[flow_store(n) for n in LS_TRAIN],
        cards=[card_of(n) for n in LS_TRAIN],
        # guided kinds: no baseline job (theirs is pred), the flows' targets and optima
        baseline=lambda wc: guided_inputs(
            LS_POLICIES[wc.policy], LS_TRAIN, wc.vs, f"{LS_DIR}/{wc.policy}/vs{wc.vs}"
        )[0],
        targets=lambda wc: guided_inputs(LS_POLICIES[wc.policy], LS_TRAIN, wc.vs, "")[1],
        optima=lambda wc: guided_inputs(LS_POLICIES[wc.policy], LS_TRAIN, wc.vs, "")[2],
    output:
        policy=f"{LS_DIR}/{{policy}}/vs{{vs}}/policy.json",
        curve=f"{LS_DIR}/{{policy}}/vs{{vs}}/curve.csv",
    log:
        f"{LOGS}/studies/learning/{{policy}}/vs{{vs}}/train.log",
    conda:
        "../envs/turbnav-rl.yaml"
    threads: THREADS_SWIM
    params:
        study=LS,
        policy=lambda wc: LS_POLICIES[wc.policy],
        flows=LS_TRAIN,
        speed=lambda wc: LS_SPEEDS[wc.policy][wc.vs],
        swimmers=config["swimmers"],
        variants=config["guided"]["variants"],
        version=VERSION,
        code=code("learning_train.py"),
    script:
        "../scripts/learning_train.py"


rule learning_evaluate:
    input:
        store=store_input,
        card=card_input,
        policy=f"{LS_DIR}/{{policy}}/vs{{vs}}/policy.json",
        targets=lambda wc: guided_inputs(LS_POLICIES[wc.policy], [wc.flow], wc.vs, "")[1],
        optimum=lambda wc: guided_inputs(LS_POLICIES[wc.policy], [wc.flow], wc.vs, "")[2],
    output:
        chi=f"{LS_DIR}/{{policy}}/vs{{vs}}/eval/{{flow}}/chi.csv",
        info=f"{LS_DIR}/{{policy}}/vs{{vs}}/eval/{{flow}}/eval.json",
    log:
        f"{LOGS}/studies/learning/{{policy}}/vs{{vs}}/eval_{{flow}}.log",
    conda:
        "../envs/turbnav-rl.yaml"
    threads: THREADS_SWIM
    params:
        study=LS,
        policy=lambda wc: LS_POLICIES[wc.policy],
        swimmers=config["swimmers"],
        variants=config["guided"]["variants"],
        version=VERSION,
        code=code("learning_evaluate.py"),
    script:
        "../scripts/learning_evaluate.py"


rule learning_table:
    input:
        policy=[f"{LS_DIR}/{p}/vs{vs}/policy.json" for p, vs, f in LS_KEYS],
        chi=[f"{LS_DIR}/{p}/vs{vs}/eval/{f}/chi.csv" for p, vs, f in LS_KEYS],
        info=[f"{LS_DIR}/{p}/vs{vs}/eval/{f}/eval.json" for p, vs, f in LS_KEYS],
    output:
        table=report(
            f"{LS_DIR}/table.csv",
            caption="../report/learning.rst",
            category="Studies",
            labels={"study": "learning", "content": "table"},
        ),
        flows=f"{LS_DIR}/flows.csv",
        md=f"{LS_DIR}/table.md",
    log:
        f"{LOGS}/studies/learning/table.log",
    conda:
        CONDA_ENV
    params:
        evaluations=LS_KEYS,
        version=VERSION,
        code=code("learning_table.py"),
    script:
        "../scripts/learning_table.py"


rule learning_figure:
    input:
        table=f"{LS_DIR}/table.csv",
        flows=f"{LS_DIR}/flows.csv",
        curves=[f"{LS_DIR}/{p}/vs{vs}/curve.csv" for p, vs in LS_CURVES],
    output:
        pdf="results/figures/studies/learning.pdf",
        png=report(
            "results/figures/studies/learning.png",
            caption="../report/learning.rst",
            category="Studies",
            labels={"study": "learning", "content": "figure"},
        ),
    log:
        f"{LOGS}/studies/learning/figure.log",
    conda:
        CONDA_ENV
    params:
        curve_keys=LS_CURVES,
        version=VERSION,
        code=code("learning_figure.py"),
    script:
        "../scripts/learning_figure.py"


rule learning_study:
    input:
        LS_OUT,


STUDY_OUTPUTS += LS_OUT
