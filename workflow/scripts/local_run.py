"""Snakemake script: one ensemble of swimmers with a local strategy."""

import json

from turbnav._numba import set_threads
from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.config import Speed
    from turbnav.runs import RunSpec, run_ensemble
    from turbnav.store import (
        StoreFlow,
        clean_stale_outputs,
        verify_flow_store,
        write_dataset_atomic,
    )

    clean_stale_outputs(snakemake.output)
    threads = set_threads(snakemake.threads)
    sw = snakemake.params.swimmers
    wc = snakemake.wildcards
    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    spec = RunSpec(
        strategy=wc.strategy,
        v_s=Speed.from_token(wc.vs).in_u_rms(card),
        speed=wc.vs,
        param=float(wc.param),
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
        f"[local] store verified: {check['frames']} frames in {check['seconds']:.2f} s", flush=True
    )
    flow = StoreFlow(snakemake.input.store)
    ds = run_ensemble(flow, card, spec, threads=threads)
    ds.attrs["flow_store"] = str(snakemake.input.store)
    ds.attrs["flow_checks_overridden"] = ",".join(card.get("overrides") or []) or "none"
    write_dataset_atomic(ds, snakemake.output[0])
    print(f"[local] {spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f}", flush=True)
