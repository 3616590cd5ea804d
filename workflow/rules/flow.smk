# Flow stage: the flow store, its flow card and the energy-spectrum figure; then the flow
# checks, which write the card every later stage reads.


if config["flow"]["source"] == "dns":

    rule flow_dns:
        output:
            store=directory(f"{FLOW_DIR}/store.zarr"),
            card=FLOW_CARD_MEASURED,
            spectrum_pdf=f"{FLOW_DIR}/spectrum.pdf",
            spectrum_png=report(
                f"{FLOW_DIR}/spectrum.png",
                caption="../report/spectrum.rst",
                category="Flow",
            ),
        log:
            f"{LOGS}/flow_dns_{FLOW}.log",
        conda:
            CONDA_ENV
        threads: THREADS_FLOW
        params:
            dns=config["flow"]["dns"],
            version=VERSION,
            code=code("flow_dns.py"),
        script:
            "../scripts/flow_dns.py"

else:

    rule flow_card:
        input:
            store=FLOW_STORE,
        output:
            card=FLOW_CARD_MEASURED,
            spectrum_pdf=f"{FLOW_DIR}/spectrum.pdf",
            spectrum_png=report(
                f"{FLOW_DIR}/spectrum.png",
                caption="../report/spectrum.rst",
                category="Flow",
            ),
        log:
            f"{LOGS}/flow_card_{FLOW}.log",
        conda:
            CONDA_ENV
        threads: THREADS_FLOW
        params:
            version=VERSION,
            code=code("flow_card.py"),
            store_fingerprint=STORE_FINGERPRINT,
            fingerprint_cache=f"{FLOW_DIR}/.store_fingerprint_cache.json",
        script:
            "../scripts/flow_card.py"


rule flow_check:
    input:
        card=FLOW_CARD_MEASURED,
    output:
        card=report(FLOW_CARD, caption="../report/flow_card.rst", category="Flow"),
    log:
        f"{LOGS}/flow_check_{FLOW}.log",
    conda:
        CONDA_ENV
    params:
        checks=FLOW_CHECKS,
        duration_tau_eta=config["swimmers"].get("duration_tau_eta"),
        version=VERSION,
        code=code("flow_check.py"),
    script:
        "../scripts/flow_check.py"
