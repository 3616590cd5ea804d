# Flow stage of the synthetic single-scale flows (flow source single_scale,
# turbnav.flows.single_scale): the store, its flow card and the spectrum figure, as rule
# flow_dns makes them for the DNS; rule flow_check (flow.smk) then writes the card every
# later stage reads. Included after flow.smk.

SINGLE_SCALE_FLOWS = [n for n, f in FLOWS.items() if f["source"] == "single_scale"]


if SINGLE_SCALE_FLOWS:

    rule flow_single_scale:
        output:
            store=directory("results/flow/{flow}/store.zarr"),
            card="results/flow/{flow}/flow_card.measured.json",
            spectrum_pdf="results/flow/{flow}/spectrum.pdf",
            spectrum_png=report(
                "results/flow/{flow}/spectrum.png",
                caption="../report/spectrum.rst",
                category="Flow",
                subcategory="{flow}",
            ),
        log:
            f"{LOGS}/flow_single_scale_{{flow}}.log",
        wildcard_constraints:
            flow="|".join(re.escape(n) for n in SINGLE_SCALE_FLOWS),
        conda:
            CONDA_ENV
        threads: 1
        params:
            single_scale=lambda wc: FLOWS[wc.flow]["single_scale"],
            version=VERSION,
            code=code("flow_single_scale.py"),
        script:
            "../scripts/flow_single_scale.py"
