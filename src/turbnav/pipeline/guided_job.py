"""The job of rule ``guided_run``: one guided ensemble (greedy or predictive) at one
speed.

Both forms of the rule call :func:`guided_job` (``execution.swimmer_jobs``; the frame is
:mod:`turbnav.pipeline.jobs`). A module of its own, so that the code digest of the guided runs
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

__all__ = ["guided_job"]


def guided_job(input, output, params, wildcards, threads, log, in_process=False):
    """One guided ensemble, greedy or predictive, at one speed (rule ``guided_run``);
    ``params.replicate`` (0 when absent) picks the initial-position seed.

    The targets are ``input.targets`` (a targets dataset), or, with ``params.n_segments``
    (rule ``segments_guided_run``, config/studies/segments.yaml), populations of
    ``params.n_target`` trajectory segments ranked over each of ``n_segments`` windows from
    the baseline runs ``input.runs`` (:func:`turbnav.study.targets.segment_populations`)."""
    from turbnav.core.units import Speed
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table
    from turbnav.swim.guided_runs import GuidedRunSpec, run_guided

    def body(jl, n_threads):
        sw = params.swimmers
        card = read_card(input.card)
        spec = GuidedRunSpec(
            strategy=wildcards.strategy,
            v_s=Speed.from_token(wildcards.vs).in_u_rms(card),
            speed=wildcards.vs,
            variant=wildcards.variant,
            variant_params=dict(params.variant),
            n_swimmers=sw["n_swimmers"],
            replicate=int(getattr(params, "replicate", 0)),
            **swimmer_kwargs(sw),
        )
        check = verified_store(input.store)
        jl(verified_text("guided", check))
        n_segments = getattr(params, "n_segments", None)
        if n_segments:
            from turbnav.study.targets import segment_populations

            pool = [open_dataset(p) for p in input.runs]
            targets = segment_populations(pool, int(params.n_target), int(n_segments))
        else:
            targets = open_dataset(input.targets)
        ds = run_guided(
            StoreFlow(input.store, share_frames=in_process),
            card,
            spec,
            targets,
            read_table(input.optimum),
            threads=n_threads,
            progress=job_progress(jl),
        )
        if n_segments:
            ds.attrs["segment_thresholds_chi_z"] = [
                float(d.attrs["threshold_chi_z"]) for _, _, d in targets
            ]
        return ds, (
            f"{spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f} "
            f"(baseline {ds.attrs['baseline_strategy']})"
        )

    return run_swimmer_job("guided", output, threads, log, in_process, body)
