"""The job of rule ``segments_guided_run`` (config/studies/segments.yaml): one guided
ensemble against populations of trajectory segments, ranked over each of
``params.n_segments`` windows from the baseline runs ``input.runs``
(:func:`turbnav.study.targets.segment_populations`), switched at the window boundaries.

The frame is the guided job's (:func:`turbnav.pipeline.guided_job.guided_run_job`); a
module of its own so that the ordinary guided runs' code digest does not reach the table
code that selects the segments."""

from __future__ import annotations

from turbnav.pipeline.guided_job import guided_run_job

__all__ = ["segments_job"]


def segments_job(input, output, params, wildcards, threads, log, in_process=False):
    """One guided ensemble against ``params.n_segments`` segment populations of
    ``params.n_target`` targets each; the result's attributes ``target_segments`` (the
    windows' control indices) and ``segment_thresholds_chi_z`` (each window's)."""
    from turbnav.io.results import open_dataset
    from turbnav.study.targets import segment_populations

    def load():
        pool = [open_dataset(p) for p in input.runs]
        return segment_populations(pool, int(params.n_target), int(params.n_segments))

    def describe(targets):
        return {
            "segment_thresholds_chi_z": [float(d.attrs["threshold_chi_z"]) for _, _, d in targets]
        }

    return guided_run_job(
        input, output, params, wildcards, threads, log, in_process, load, describe
    )
