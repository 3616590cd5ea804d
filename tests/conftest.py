"""Shared test helpers: the one Snakemake runner of the workflow tests.

Every workflow test runs ``python -m snakemake`` on the repository's ``Snakefile`` in a
temporary working directory (``--directory``), so the repository's own ``results/`` is never
touched. Use the ``snakemake_runner`` fixture in a test, or import the function where a module-level
helper needs it (``from conftest import run_snakemake``; pytest puts ``tests/`` on the path).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SNAKEFILE = ROOT / "Snakefile"

#: bounds of the worker count of ``-n auto`` (pyproject addopts): the suite waits more than
#: it computes (Snakemake starts, the emulator's retry delays; docs/results.md, "Test
#: suite"), so at least two workers; past a few the largest files (the rehearsal's workflow
#: runs) set the wall time, and each worker's Snakemake runs take 2 cores
XDIST_WORKERS = (2, 8)


def pytest_xdist_auto_num_workers(config):
    """Workers for ``-n auto``: the CPUs this process may use, within :data:`XDIST_WORKERS`
    (``PYTEST_XDIST_AUTO_NUM_WORKERS`` overrides it)."""
    env = os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS")
    if env:
        return int(env)
    lo, hi = XDIST_WORKERS
    usable = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None  # not macOS
    cpus = len(usable) if usable else (os.cpu_count() or 1)
    return max(lo, min(hi, cpus))


def run_snakemake(
    workdir,
    *args,
    configs=(),
    cores=2,
    env_extra=None,
    env_drop=(),
    timeout=1500,
    check=True,
) -> subprocess.CompletedProcess:
    """Run Snakemake on the repository's workflow in ``workdir``; return the finished process.

    ``args`` go between ``--cores`` and ``--configfile`` (flags, targets); ``configs`` are the
    config files, in order (later ones override earlier ones). The child gets this process's
    environment less ``env_drop``, with ``PYTHONUNBUFFERED=1`` and ``env_extra`` on top.
    ``timeout`` is in seconds. With ``check``, a non-zero exit raises ``AssertionError`` with
    the tails of stdout and stderr.
    """
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(SNAKEFILE),
        "--directory",
        str(workdir),
        "--cores",
        str(cores),
        *map(str, args),
    ]
    if configs:
        cmd += ["--configfile", *map(str, configs)]
    env = {k: v for k, v in os.environ.items() if k not in env_drop}
    env["PYTHONUNBUFFERED"] = "1"
    env.update(env_extra or {})
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(map(str, args))} failed (exit {r.returncode}):\n"
            f"{r.stdout[-4000:]}\n{r.stderr[-6000:]}"
        )
    return r


def job_counts(output: str) -> dict:
    """``{rule: count}`` from the 'Job stats' table that Snakemake prints (dry runs too)."""
    counts = {}
    m = re.search(r"Job stats:\s*\n(.*?)\n\s*\n", output, re.S)
    if not m:
        return counts
    for line in m.group(1).splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[1].isdigit() and parts[0] not in ("job", "total"):
            counts[parts[0]] = int(parts[1])
    return counts


@pytest.fixture
def snakemake_runner():
    """The runner, :func:`run_snakemake`, as a fixture."""
    return run_snakemake
