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

__all__ = ["guided_job", "guided_run_job"]


def guided_job(input, output, params, wildcards, threads, log, in_process=False):
    """One guided ensemble, greedy or predictive, at one speed (rule ``guided_run``);
    ``params.replicate`` (0 when absent) picks the initial-position seed; the targets are
    the dataset ``input.targets``."""
    from turbnav.io.results import open_dataset

    return guided_run_job(
        input,
        output,
        params,
        wildcards,
        threads,
        log,
        in_process,
        load_targets=lambda: open_dataset(input.targets),
    )


def guided_run_job(
    input, output, params, wildcards, threads, log, in_process, load_targets, describe=None
):
    """The frame of a guided job: ``load_targets()`` returns what
    :func:`turbnav.swim.guided_runs.run_guided` takes as targets (a dataset, or segment
    populations), and ``describe(targets)`` (optional) attributes to add to the result.
    Shared by :func:`guided_job` and the segments study's job
    (:mod:`turbnav.pipeline.segments_job`), which reach different table code."""
    from turbnav.core.units import Speed
    from turbnav.flows.storeflow import StoreFlow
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
        targets = load_targets()
        ds = run_guided(
            StoreFlow(input.store, share_frames=in_process),
            card,
            spec,
            targets,
            read_table(input.optimum),
            threads=n_threads,
            progress=job_progress(jl),
        )
        if describe is not None:
            ds.attrs.update(describe(targets))
        return ds, (
            f"{spec.key()}: <chi_z> = {float(ds.chi_z.mean()):.4f} "
            f"(baseline {ds.attrs['baseline_strategy']})"
        )

    return run_swimmer_job("guided", output, threads, log, in_process, body)
