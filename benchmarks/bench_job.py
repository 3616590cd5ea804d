"""Fixed cost of one swimmer job, piece by piece, on a 64^3 flow store.

Run: ``python benchmarks/bench_job.py [--store DIR] [--frames 216] [--repeat 3]``

A swimmer job (``workflow/scripts/local_run.py``) is a fresh Python process that imports
turbnav, opens the flow store, loads the numba kernels from the on-disk cache, streams the
frames window by window and integrates. This script makes a synthetic 64^3 store of
``--frames`` frames (the default workflow's store has ~216; made once, reused), then runs a
child process per repetition doing exactly what the job does, with timestamps between the
pieces, and prints for each piece the best over the repetitions (s):

- ``start``: interpreter start-up to the first line of the script (``python -c pass`` measured
  separately, since a process cannot time its own start);
- ``imports``: ``turbnav.runs``, ``turbnav.store``, ``turbnav.integrate`` and what they pull;
- ``open``: ``StoreFlow(path)`` (xarray/zarr open and checks);
- ``numba``: first call of the kernels (cache load, no compilation: run once before timing);
- ``frames``: time inside ``StoreFlow.kernel_args`` during the run (frame reads, windows);
- ``integrate``: the rest of ``run_ensemble`` (the kernels), ``write``: the output store.

Fixed cost = start + imports + open + numba + frames (+ write); the integration is the work.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

N = 64
DT_FRAME = 0.0525  # 0.15 tau_eta of the default flow (tau_eta ~ 0.35)
CARD = {
    "u_rms": 1.0,
    "eta": 0.05,
    "tau_eta": 0.35,
    "u_eta": 0.18,
    "T_E": 2.6,
    "box_size": 2 * 3.141592653589793,
    "Re_lambda": 40.0,
}


def make_store(path: Path, n_frames: int) -> None:
    """Synthetic store: u(t) = cos(wt) A + sin(wt) B from two random solenoidal fields."""
    import numpy as np

    from turbnav.analytic import random_modes, sample_on_grid
    from turbnav.store import FlowStoreWriter

    A = sample_on_grid(random_modes(24, 4, seed=1, time_dependent=False), N, [0.0])[0]
    B = sample_on_grid(random_modes(24, 4, seed=2, time_dependent=False), N, [0.0])[0]
    with FlowStoreWriter(
        path,
        n=N,
        box_size=CARD["box_size"],
        viscosity=0.012,
        source="synthetic",
        provenance={"bench": "bench_job"},
        n_frames=n_frames,
    ) as w:
        for j in range(n_frames):
            t = j * DT_FRAME
            w.write_frame(j, t, np.cos(t) * A + np.sin(t) * B)
        w.set_attrs(flow_card=CARD)


def child(store: str, out_dir: str, n_swimmers: int) -> None:
    t_first_line = time.time()
    from turbnav.integrate import simulate  # noqa: F401
    from turbnav.runs import RunSpec, run_ensemble
    from turbnav.store import StoreFlow, write_dataset_atomic

    t_imports = time.time()
    flow = StoreFlow(store)
    t_open = time.time()
    # numba: the first kernel calls load the cache (the warm-up rule compiled it)
    import numpy as np

    simulate(
        flow,
        np.zeros((3, 1)) + 0.1,
        0.1,
        2 * 0.0175,
        0.0175,
        substeps=2,
        t_start=flow.t_range[0],
        threads=1,
    )
    t_numba = time.time()
    spent = [0.0]
    reads0 = flow.frames_read
    orig = flow.kernel_args

    def timed(*a, **k):
        t0 = time.perf_counter()
        r = orig(*a, **k)
        spent[0] += time.perf_counter() - t0
        return r

    flow.kernel_args = timed
    spec = RunSpec(
        strategy="surf",
        v_s=0.5,
        param=1.0,
        n_swimmers=n_swimmers,
        seed=0,
        dt_ctrl_tau_eta=0.05,
        substeps=10,
    )
    ds = run_ensemble(flow, CARD, spec, threads=1, progress=False)
    t_run = time.time()
    write_dataset_atomic(ds, Path(out_dir) / "run.zarr")
    t_write = time.time()
    print(
        json.dumps(
            {
                "t_first_line": t_first_line,
                "imports": t_imports - t_first_line,
                "open": t_open - t_imports,
                "numba": t_numba - t_open,
                "frames": spent[0],
                "integrate": t_run - t_numba - spent[0],
                "write": t_write - t_run,
                "frames_read": flow.frames_read - reads0,
                "steps": n_swimmers * int(ds.sizes["time"] - 1) * 10,
            }
        )
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default=os.path.join(tempfile.gettempdir(), "turbnav-bench-job"))
    ap.add_argument("--frames", type=int, default=216)
    ap.add_argument("--swimmers", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--child", nargs=2, metavar=("STORE", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.child[0], args.child[1], args.swimmers)

    store = Path(args.store) / f"flow{N}-{args.frames}.zarr"
    if not store.exists():
        print(f"making {store} ({args.frames} frames of {N}^3) ...", flush=True)
        make_store(store, args.frames)
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    starts = []
    for _ in range(args.repeat):
        t0 = time.time()
        subprocess.run([sys.executable, "-c", "pass"], check=True, env=env)
        starts.append(time.time() - t0)
    best: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        # first child: warm the OS page cache and the numba cache (compiles if needed)
        for i in range(args.repeat + 1):
            t0 = time.time()
            r = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--swimmers",
                    str(args.swimmers),
                    "--child",
                    str(store),
                    tmp,
                ],
                check=True,
                env=env,
                capture_output=True,
                text=True,
            )
            res = json.loads(r.stdout.strip().splitlines()[-1])
            res["start"] = res.pop("t_first_line") - t0
            res["total"] = time.time() - t0
            if i == 0:
                continue
            for k, v in res.items():
                best[k] = min(best.get(k, float("inf")), v)
    best["python -c pass"] = min(starts)
    fixed = sum(best[k] for k in ("start", "imports", "open", "numba", "frames", "write"))
    print(f"store {store}: {best['frames_read']} frames read, {best['steps']:.3g} swimmer-steps")
    for k in (
        "python -c pass",
        "start",
        "imports",
        "open",
        "numba",
        "frames",
        "write",
        "integrate",
        "total",
    ):
        print(f"  {k:>15}: {best[k]:6.3f} s")
    print(
        f"  {'fixed cost':>15}: {fixed:6.3f} s  (start + imports + open + numba + frames + "
        f"write; best of {args.repeat} per piece)"
    )


if __name__ == "__main__":
    main()
