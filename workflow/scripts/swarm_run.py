"""Snakemake script: one swarm (targets elected every control time, pursuers)."""

import json

from turbnav._numba import set_threads
from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.tables import read_table

    from turbnav.config import Speed
    from turbnav.runs import SwarmRunSpec, run_swarm
    from turbnav.store import StoreFlow, write_dataset_atomic

    threads = set_threads(snakemake.threads)
    sw = snakemake.params.swimmers
    wc = snakemake.wildcards
    with open(snakemake.input.card) as fh:
        card = json.load(fh)
    spec = SwarmRunSpec(
        v_s=Speed.from_token(wc.vs).in_u_rms(card),
        speed=wc.vs,
        p_target=float(wc.p),
        T_p_T_E=float(wc.tp),
        variant=snakemake.params.variant_name,
        variant_params=dict(snakemake.params.variant),
        j_stay=snakemake.params.j_stay,
        n_swimmers=snakemake.params.n_swimmers or sw["n_swimmers"],
        seed=sw["seed"],
        dt_ctrl_tau_eta=sw["dt_ctrl_tau_eta"],
        substeps=sw["substeps"],
        sampling=sw["sampling"],
        duration_tau_eta=sw.get("duration_tau_eta"),
    )
    ds = run_swarm(
        StoreFlow(snakemake.input.store),
        card,
        spec,
        read_table(snakemake.input.optimum),
        threads=threads,
    )
    write_dataset_atomic(ds, snakemake.output[0])
    print(f"[swarm] {spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f}", flush=True)
