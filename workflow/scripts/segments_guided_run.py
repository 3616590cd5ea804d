"""Rule segments_guided_run in a fresh process: one guided ensemble against populations of
trajectory segments (config/studies/segments.yaml).

The script form of the rule (config execution.swimmer_jobs: script); in process the rule
calls the same function (workflow/rules/common.smk, run_job; turbnav.pipeline.jobform)."""

from turbnav.pipeline.jobform import script_job
from turbnav.pipeline.segments_job import segments_job

script_job(segments_job)
