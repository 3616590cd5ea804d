"""The job of rule ``swarm_run``: one swarm at one speed, fraction of targets and
horizon.

Both forms of the rule call :func:`swarm_job` (``execution.swimmer_jobs``; the frame is
:mod:`turbnav.pipeline.jobs`). A module of its own, so that the code digest of the swarms
reaches only the run code they execute."""

from __future__ import annotations

from turbnav.pipeline.jobs import job_progress, read_card, run_swimmer_job, swimmer_kwargs

__all__ = ["swarm_job"]


def swarm_job(input, output, params, wildcards, threads, log, in_process=False):
    """One swarm: targets elected every control time, pursuers (rule ``swarm_run``).

    ``params``: ``swimmers`` (config block), ``variant_name`` and ``variant`` (its guided
    parameters), ``j_stay``, ``n_swimmers`` (swarm size; null: ``swimmers.n_swimmers``) and
    ``replicate`` (the initial-position seed, 0 when absent)."""
    from turbnav.core.units import Speed
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.io.tables import read_table
    from turbnav.swim.swarm_runs import SwarmRunSpec, run_swarm

    def body(jl, n_threads):
        sw = params.swimmers
        card = read_card(input.card)
        spec = SwarmRunSpec(
            v_s=Speed.from_token(wildcards.vs).in_u_rms(card),
            speed=wildcards.vs,
            p_target=float(wildcards.p),
            T_p_T_E=float(wildcards.tp),
            variant=params.variant_name,
            variant_params=dict(params.variant),
            j_stay=params.j_stay,
            n_swimmers=params.n_swimmers or sw["n_swimmers"],
            replicate=int(getattr(params, "replicate", 0)),
            **swimmer_kwargs(sw),
        )
        ds = run_swarm(
            StoreFlow(input.store, share_frames=in_process),
            card,
            spec,
            read_table(input.optimum),
            threads=n_threads,
            progress=job_progress(jl),
        )
        return ds, f"{spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f}"

    return run_swimmer_job("swarm", output, threads, log, in_process, body)
