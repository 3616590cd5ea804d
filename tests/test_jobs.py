"""Swimmer jobs (turbnav.pipeline.jobs and the job modules): the in-process form (threads
of one process) gives the same outputs as running the jobs one after another, keeps each
job's messages in its own log, fails without leaving an output, and checks a store once
while its files are unchanged; the script form gets the same arguments through its job
file (turbnav.pipeline.jobform)."""

import json
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from turbnav.pipeline import jobs
from turbnav.pipeline import table_jobs
from turbnav.pipeline.local_job import local_job
from turbnav.flows.analytic import random_modes, sample_on_grid
from turbnav.core.errors import FlowStoreError
from turbnav.flows.store import FlowStoreWriter
from turbnav.io.results import open_dataset

L = 2 * np.pi
CARD = dict(u_rms=1.0, eta=0.05, tau_eta=0.1, u_eta=0.5, T_E=0.5, box_size=L, Re_lambda=1.0)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    d = tmp_path_factory.mktemp("jobs")
    path = d / "store.zarr"
    modes = random_modes(12, 3, seed=7, amplitude=1.0)
    times = np.arange(10) * 0.1
    frames = sample_on_grid(modes, 16, times, L)
    with FlowStoreWriter(
        path, n=16, box_size=L, viscosity=0.01, source="synthetic", provenance={}, n_frames=10
    ) as w:
        for j, t in enumerate(times):
            w.write_frame(j, float(t), frames[j])
        w.set_attrs(flow_card=CARD)
    card = d / "card.json"
    card.write_text(json.dumps(CARD))
    return path, card


def job_args(store, out_dir, strategy, param, vs="0.5"):
    path, card = store
    tag = f"{strategy}-{param}-{vs}"
    return dict(
        input=SimpleNamespace(store=str(path), card=str(card)),
        output=[str(out_dir / f"{tag}.zarr")],
        params=SimpleNamespace(
            swimmers=dict(
                n_swimmers=30,
                seed=3,
                dt_ctrl_tau_eta=0.5,
                substeps=4,
                sampling="every_step",
                duration_tau_eta=None,
            )
        ),
        wildcards=SimpleNamespace(strategy=strategy, vs=vs, param=str(param)),
        threads=1,
        log=[str(out_dir / "logs" / f"{tag}.log")],
    )


RUNS = [("surf", 2), ("cga", 30), ("up", 0), ("surf", 0.5)]


def test_threads_equal_serial_and_logs_stay_apart(store, tmp_path, capsys):
    serial, threaded = tmp_path / "serial", tmp_path / "threads"
    for s, p in RUNS:
        local_job(**job_args(store, serial, s, p), in_process=True)
    stdout = sys.stdout
    errors = []

    def run(s, p):
        try:
            local_job(**job_args(store, threaded, s, p), in_process=True)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    th = [threading.Thread(target=run, args=sp) for sp in RUNS]
    for t in th:
        t.start()
    for t in th:
        t.join()
    assert not errors, errors
    assert sys.stdout is stdout
    assert capsys.readouterr().out == ""  # in process: nothing on the shared stdout
    for s, p in RUNS:
        tag = f"{s}-{p}-0.5"
        a = open_dataset(serial / f"{tag}.zarr")
        b = open_dataset(threaded / f"{tag}.zarr")
        for v in ("x", "y", "z", "v_z", "chi_z"):
            np.testing.assert_array_equal(a[v].values, b[v].values)
        assert a.attrs["run_key"] == f"vs0.5/{s}-{p if s != 'up' else 0}"
        log = (threaded / "logs" / f"{tag}.log").read_text()
        # each log holds its own run's summary line and no other run's
        assert f"vs0.5/{s}-" in log.splitlines()[-1]
        others = [f"{o}-{q}" for o, q in RUNS if (o, q) != (s, p)]
        assert not any(f"vs0.5/{o}:" in log for o in others), log
        # the cost line: every stage reported, integration and writing charged (the test
        # flow's kernels may take under the line's 0.1 ms resolution), and (tallies being per
        # thread) no job's stages add up to more than its own wall time
        split = jobs.read_cost_split(threaded / "logs" / f"{tag}.log")
        assert split is not None, log
        assert min(split[k] for k in jobs.COST_STAGES) >= 0, split
        assert split["kernels"] + split["frames"] > 0 and split["write"] > 0, split
        assert split["other"] >= 0 and sum(split[k] for k in jobs.COST_STAGES) <= split["wall"]


def test_table_jobs_in_threads_equal_the_library_and_log_apart(store, tmp_path, capsys):
    """The per-speed tables between local and guided runs (speed optimum, targets) as
    in-process jobs in two threads: the same tables as the library functions called
    directly, each message in its own log, nothing on the shared stdout."""
    import pandas as pd

    from turbnav.study.stats import optimum_table, summarize_runs
    from turbnav.study.targets import build_target_population
    from turbnav.io.tables import read_table

    runs_dir = tmp_path / "runs"
    for s, p in RUNS:
        local_job(**job_args(store, runs_dir, s, p), in_process=True)
    capsys.readouterr()
    runs = [str(runs_dir / f"{s}-{p}-0.5.zarr") for s, p in RUNS]

    def args(name, out, **params):
        return dict(
            input=SimpleNamespace(runs=runs),
            output=[str(tmp_path / out)],
            params=SimpleNamespace(**params),
            wildcards=SimpleNamespace(vs="0.5"),
            threads=1,
            log=[str(tmp_path / "logs" / f"{name}.log")],
        )

    errors = []

    def run(fn, a):
        try:
            fn(**a, in_process=True)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    th = [
        threading.Thread(
            target=run, args=(table_jobs.speed_optimum_job, args("optimum", "optimum.csv"))
        ),
        threading.Thread(
            target=run, args=(table_jobs.targets_job, args("targets", "targets.zarr", n_target=12))
        ),
    ]
    for t in th:
        t.start()
    for t in th:
        t.join()
    assert not errors, errors
    assert capsys.readouterr().out == ""

    datasets = [open_dataset(r) for r in runs]
    want = optimum_table(summarize_runs(datasets))
    pd.testing.assert_frame_equal(
        read_table(tmp_path / "optimum.csv"), want, rtol=1e-7, check_dtype=False
    )
    ref = build_target_population(datasets, 12)
    got = open_dataset(tmp_path / "targets.zarr")
    assert got.sizes["target"] == ref.sizes["target"] == 12
    for v in ref.data_vars:
        np.testing.assert_array_equal(got[v].values, ref[v].values)
    log_opt = (tmp_path / "logs" / "optimum.log").read_text()
    log_tgt = (tmp_path / "logs" / "targets.log").read_text()
    assert "[targets]" in log_tgt and "[targets]" not in log_opt
    assert "cga" in log_opt and "cga" not in log_tgt

    # the script form echoes its message
    table_jobs.targets_job(**args("targets2", "targets2.zarr", n_target=12))
    assert "[targets] v_s=" in capsys.readouterr().out


def test_in_process_job_waits_for_the_background_warmup(store, tmp_path, monkeypatch):
    """A job started while the swimmer kernels still compile in the background waits for
    them (its cost line charges the wait to "warmup"); a failed warm-up fails the job with
    its cause and leaves no output."""
    from turbnav.pipeline import warmup, warmup_wait

    monkeypatch.setitem(warmup_wait.BACKGROUND, "thread", None)
    monkeypatch.setattr(warmup, "compile_dns", lambda: None)
    monkeypatch.setattr(warmup, "compile_swimmers", lambda **kw: time.sleep(0.6))
    assert warmup.wait_ready() == 0.0  # none started: nothing to wait for
    warmup.start_background(verbose=False)
    local_job(**job_args(store, tmp_path, "surf", 2), in_process=True)
    log = tmp_path / "logs" / "surf-2-0.5.log"
    split = jobs.read_cost_split(log)
    assert 0.3 < split["warmup"] < split["wall"], split
    assert "waited" in log.read_text() and "background numba warm-up" in log.read_text()
    assert warmup.wait_ready() < 0.05  # finished: later jobs do not wait

    def broken(**kw):
        raise ValueError("no compiler")

    monkeypatch.setattr(warmup, "compile_swimmers", broken)
    warmup.start_background(verbose=False)
    args = job_args(store, tmp_path, "cga", 30)
    with pytest.raises(RuntimeError, match="numba warm-up") as err:
        local_job(**args, in_process=True)
    assert isinstance(err.value.__cause__, ValueError)
    assert not (tmp_path / "cga-30-0.5.zarr").exists()
    assert "no compiler" in (tmp_path / "logs" / "cga-30-0.5.log").read_text()
    # an older cost line without the stage reads as 0 s of it
    old = tmp_path / "old.log"
    old.write_text(
        "[local] cost split: wall 2.0 s = kernels 1.5 s, frames 0.1 s, write 0.2 s, other 0.2 s\n"
    )
    assert jobs.read_cost_split(old)["warmup"] == 0.0


def test_script_form_echoes_and_equals_in_process(store, tmp_path, capsys):
    local_job(**job_args(store, tmp_path / "a", "surf", 2))
    assert "<chi_z> =" in capsys.readouterr().out
    local_job(**job_args(store, tmp_path / "b", "surf", 2), in_process=True)
    a = open_dataset(tmp_path / "a" / "surf-2-0.5.zarr")
    b = open_dataset(tmp_path / "b" / "surf-2-0.5.zarr")
    np.testing.assert_array_equal(a.z.values, b.z.values)


def test_failing_job_leaves_no_output_and_logs_why(store, tmp_path):
    args = job_args(store, tmp_path, "cga", 120)  # theta_c outside 0..90
    with pytest.raises(ValueError, match="theta_c"):
        local_job(**args, in_process=True)
    out = tmp_path / "cga-120-0.5.zarr"
    assert not out.exists()
    assert not list(tmp_path.glob("cga-120-0.5.zarr.tmp*"))
    log = (tmp_path / "logs" / "cga-120-0.5.log").read_text()
    assert "Traceback" in log and "theta_c = 120" in log


def test_store_checked_once_while_unchanged(store, tmp_path):
    path, _ = store
    copy = tmp_path / "store.zarr"
    import shutil

    shutil.copytree(path, copy)
    a = jobs.verified_store(copy)
    b = jobs.verified_store(copy)
    assert not a["cached"] and b["cached"] and a["frames"] == b["frames"] == 10
    # rewrite one frame's chunk with other bytes: the next check reads it and fails
    chunk = copy / "velocity" / "c" / "3" / "0" / "0" / "0" / "0"
    raw = bytearray(chunk.read_bytes())
    raw[100:104] = np.float32(123.0).tobytes()
    chunk.write_bytes(bytes(raw))
    with pytest.raises(FlowStoreError, match="checksum"):
        jobs.verified_store(copy)


def test_integration_kernel_releases_the_gil():
    """While one thread is inside ``advance_local`` another thread keeps running Python
    (with the GIL held for the whole kernel call the main loop below would stall)."""
    from turbnav.flows.fields import GridFlow
    from turbnav.swim.integrate import simulate

    modes = random_modes(8, 2, seed=1, amplitude=1.0)
    times = np.arange(4) * 0.5
    flow = GridFlow(sample_on_grid(modes, 16, times, L), times, 0.5, L)
    pos0 = np.random.default_rng(0).uniform(0, L, (3, 4000))

    def run():
        # one kernel call (one chunk) of ~0.2-1 s
        simulate(flow, pos0, 0.5, 1.0, 0.05, substeps=20, threads=1, t_start=0.0, record=False)

    run()  # cache load
    spent = []
    th = threading.Thread(target=lambda: spent.append(_timed(run)))
    gap, last = 0.0, time.perf_counter()
    th.start()
    while th.is_alive():
        now = time.perf_counter()
        gap, last = max(gap, now - last), now
    th.join()
    # GIL held: the main loop stalls for the whole kernel call (gap ~ spent); released: only
    # for scheduler slices (measured 8 ms against a 0.55 s call of a GIL-holding kernel)
    assert gap < 0.5 * spent[0], (gap, spent)


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def test_job_file_carries_snakemakes_arguments_to_the_script_form(store, tmp_path, capsys):
    """The script form (execution.swimmer_jobs: script): the job arguments as Snakemake
    passes them go through the JSON job file to workflow/scripts/local_run.py's
    script_job, which gives the dataset of the in-process call."""
    try:  # Snakemake's argument lists (in snakemake.io before 9.x)
        from snakemake.iocontainers import Namedlist
    except ImportError:
        from snakemake.io import Namedlist

    from turbnav.pipeline.jobform import job_file, load_job, script_command, script_job

    plain = job_args(store, tmp_path / "a", "surf", 2)
    sm = dict(
        input=Namedlist(fromdict={"store": plain["input"].store, "card": plain["input"].card}),
        output=Namedlist([str(tmp_path / "b" / "surf-2-0.5.zarr")]),
        params=Namedlist(fromdict={"swimmers": plain["params"].swimmers, "code": "x"}),
        wildcards=Namedlist(fromdict={"strategy": "surf", "vs": "0.5", "param": "2"}),
        threads=1,
        log=Namedlist([str(tmp_path / "b" / "logs" / "surf.log")]),
    )
    with job_file(sm, plugins=[]) as path:
        args, plugins = load_job(path)
        assert plugins == [] and args["input"].card == plain["input"].card
        assert list(args["output"]) == list(sm["output"]) and args["threads"] == 1
        assert args["params"].swimmers == plain["params"].swimmers
        assert args["wildcards"].param == "2" and args["log"][0].endswith("surf.log")
        script_job(local_job, [path])
    assert not Path(path).exists()
    assert "<chi_z> =" in capsys.readouterr().out  # the script form echoes
    local_job(**plain, in_process=True)
    a = open_dataset(tmp_path / "a" / "surf-2-0.5.zarr")
    b = open_dataset(tmp_path / "b" / "surf-2-0.5.zarr")
    for v in ("x", "y", "z", "chi_z"):
        np.testing.assert_array_equal(a[v].values, b[v].values)
    # the command: this interpreter, or the environment's python; braces survive shell()
    cmd = script_command("/w/s {x}.py", "/tmp/j.json", {"conda_env": None})
    assert cmd.startswith(sys.executable) and "{{x}}" in cmd
    assert script_command("s.py", "j.json", {"conda_env": "/envs/e"}).startswith("python ")
