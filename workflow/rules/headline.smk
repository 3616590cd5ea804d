# The headline table of each guided flow: the paper's headline numbers beside this run's
# (best local, best guided and best swarm against the baseline, with the flow card), CSV and
# Markdown under results/headline/<flow>/. Guided and swarm numbers are means over their
# replicates, with the SE over replicates and the within-run SE beside it; the swarm rows are
# of swarm.variant at the main swarm size.


rule headline:
    input:
        optimum="results/local/{flow}/optimum.csv",
        guided="results/guided/{flow}/summary.csv",
        swarm=lambda wc: [f"{swarm_dir(wc.flow)}/summary.csv"] if wc.flow in SWARM_FLOWS else [],
        card=card_input,
    output:
        csv=report(
            "results/headline/{flow}/headline.csv",
            caption="../report/headline.rst",
            category="Tables",
            subcategory="{flow}",
        ),
        md="results/headline/{flow}/headline.md",
    log:
        f"{LOGS}/headline/{{flow}}.log",
    conda:
        CONDA_ENV
    params:
        variant=GFIG_VARIANT,
        swarm_label=SWARM_LABEL,
        swarm_n_swimmers=SWARM_SIZES[0],
        version=VERSION,
        code=code("headline.py"),
    script:
        "../scripts/headline.py"
