# Flow stage: the flow store, its flow card and the energy-spectrum figure.


if config["flow"]["source"] == "dns":

    rule flow_dns:
        output:
            store=directory(f"{FLOW_DIR}/store.zarr"),
            card=report(FLOW_CARD, caption="../report/flow_card.rst", category="Flow"),
            spectrum_pdf=f"{FLOW_DIR}/spectrum.pdf",
            spectrum_png=report(f"{FLOW_DIR}/spectrum.png", caption="../report/spectrum.rst",
                                category="Flow"),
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
            card=report(FLOW_CARD, caption="../report/flow_card.rst", category="Flow"),
            spectrum_pdf=f"{FLOW_DIR}/spectrum.pdf",
            spectrum_png=report(f"{FLOW_DIR}/spectrum.png", caption="../report/spectrum.rst",
                                category="Flow"),
        log:
            f"{LOGS}/flow_card_{FLOW}.log",
        params:
            version=VERSION,
        threads: THREADS_FLOW
        conda:
            CONDA_ENV
        script:
            "../scripts/flow_card.py"
