"""Snakemake script: one guided ensemble (greedy or predictive) at one speed."""

import json

from turbnav._numba import set_threads
from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.tables import read_table

    from turbnav.config import Speed
    from turbnav.runs import GuidedRunSpec, run_guided
    from turbnav.store import (
        StoreFlow,
        clean_stale_outputs,
        open_dataset,
        verify_flow_store,
        write_dataset_atomic,
    )

    clean_stale_outputs(snakemake.output)
    threads = set_threads(snakemake.threads)
    sw = snakemake.params.swimmers
    wc = snakemake.wildcards
    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    spec = GuidedRunSpec(
        strategy=wc.strategy,
        v_s=Speed.from_token(wc.vs).in_u_rms(card),
        speed=wc.vs,
        variant=wc.variant,
        variant_params=dict(snakemake.params.variant),
        n_swimmers=sw["n_swimmers"],
        seed=sw["seed"],
        dt_ctrl_tau_eta=sw["dt_ctrl_tau_eta"],
        substeps=sw["substeps"],
        sampling=sw["sampling"],
        duration_tau_eta=sw.get("duration_tau_eta"),
    )
    # every frame finite and equal to its write-time checksum before any swimmer moves
    check = verify_flow_store(snakemake.input.store)
    print(
        f"[guided] store verified: {check['frames']} frames in {check['seconds']:.2f} s", flush=True
    )
    ds = run_guided(
        StoreFlow(snakemake.input.store),
        card,
        spec,
        open_dataset(snakemake.input.targets),
        read_table(snakemake.input.optimum),
        threads=threads,
    )
    write_dataset_atomic(ds, snakemake.output[0])
    print(
        f"[guided] {spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f} "
        f"(baseline {ds.attrs['baseline_strategy']})",
        flush=True,
    )
