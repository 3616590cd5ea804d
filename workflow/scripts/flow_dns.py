"""Snakemake script: run the embedded DNS into the flow store, with its flow card."""
from pathlib import Path

from turbnav._numba import set_threads
from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.dns import DNSParams
    from turbnav.flowstage import make_dns_flow

    threads = set_threads(snakemake.threads)
    params = DNSParams(**snakemake.params.dns, threads=threads)
    print(f"[flow] DNS {params}", flush=True)
    make_dns_flow(snakemake.output.store, params, card_json=snakemake.output.card,
                  spectrum_stem=str(Path(snakemake.output.spectrum[0]).with_suffix("")))
