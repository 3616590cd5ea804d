# Flow stage: the flow store, its flow card and the energy-spectrum figure.


rule numba_warmup:
    # Compile every numba kernel once into the cache before parallel jobs start, so that
    # concurrent first compilations never race on one cache (numba #4807, #10128).
    output:
        touch(WARMUP),
    log:
        f"{LOGS}/numba_warmup.log",
    params:
        version=VERSION,
    threads: 1
    conda:
        CONDA_ENV
    script:
        "../scripts/numba_warmup.py"


if config["flow"]["source"] == "dns":

    rule flow_dns:
        input:
            warmup=WARMUP,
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
