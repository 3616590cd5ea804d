"""The job of rule ``local_run``: one ensemble of swimmers with a local strategy
(built-in or plug-in) at one speed.

Both forms of the rule call :func:`local_job` (``execution.swimmer_jobs``; the frame is
:mod:`turbnav.pipeline.jobs`). A module of its own, so that the code digest of the local runs
reaches only the run code they execute."""

from __future__ import annotations

from turbnav.pipeline.jobs import (
    job_progress,
    read_card,
    run_swimmer_job,
    swimmer_kwargs,
    verified_store,
    verified_text,
)

__all__ = ["local_job"]


def local_job(input, output, params, wildcards, threads, log, in_process=False):
    """One ensemble with a local strategy (rule ``local_run``); ``params.replicate`` (0 when
    absent) picks the initial-position seed (the study of denser target pools runs
    replicates, config ``density_study``)."""
    from turbnav.core.units import Speed
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.swim.runs import RunSpec, run_ensemble

    def body(jl, n_threads):
        sw = params.swimmers
        card = read_card(input.card)
        spec = RunSpec(
            strategy=wildcards.strategy,
            v_s=Speed.from_token(wildcards.vs).in_u_rms(card),
            speed=wildcards.vs,
            param=float(wildcards.param),
            n_swimmers=sw["n_swimmers"],
            replicate=int(getattr(params, "replicate", 0)),
            **swimmer_kwargs(sw),
        )
        # every frame finite and equal to its write-time checksum before any swimmer moves
        check = verified_store(input.store)
        jl(verified_text("local", check))
        ds = run_ensemble(
            StoreFlow(input.store, share_frames=in_process),
            card,
            spec,
            threads=n_threads,
            progress=job_progress(jl),
        )
        ds.attrs["flow_store"] = str(input.store)
        ds.attrs["flow_checks_overridden"] = ",".join(card.get("overrides") or []) or "none"
        return ds, f"{spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f}"

    return run_swimmer_job("local", output, threads, log, in_process, body)
