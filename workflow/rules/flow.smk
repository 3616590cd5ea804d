# Flow stage: the flow store, its flow card and the energy-spectrum figure.


if config["flow"]["source"] == "dns":

    rule flow_dns:
        output:
            store=directory(f"{FLOW_DIR}/store.zarr"),
            card=FLOW_CARD,
            spectrum=multiext(f"{FLOW_DIR}/spectrum", ".pdf", ".png"),
        log:
            f"{LOGS}/flow_dns_{FLOW}.log",
        params:
            dns=config["flow"]["dns"],
            version=VERSION,
        threads: THREADS_FLOW
        conda:
            CONDA_ENV
        script:
            "../scripts/flow_dns.py"

else:

    rule flow_card:
        input:
            store=FLOW_STORE,
        output:
            card=FLOW_CARD,
            spectrum=multiext(f"{FLOW_DIR}/spectrum", ".pdf", ".png"),
        log:
            f"{LOGS}/flow_card_{FLOW}.log",
        params:
            version=VERSION,
        threads: THREADS_FLOW
        conda:
            CONDA_ENV
        script:
            "../scripts/flow_card.py"
