"""Snakemake script: generate a single-scale synthetic flow into the flow store, with its
flow card (turbnav.flows.single_scale)."""

from pathlib import Path

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.flows.single_scale import SingleScaleParams, make_single_scale_flow
    from turbnav.io.atomic import clean_stale_outputs

    clean_stale_outputs(snakemake.output)
    params = SingleScaleParams(**dict(snakemake.params.single_scale))
    print(f"[flow] single-scale flow {params}", flush=True)
    make_single_scale_flow(
        snakemake.output.store,
        params,
        card_json=snakemake.output.card,
        spectrum_stem=str(Path(snakemake.output.spectrum_pdf).with_suffix("")),
    )
