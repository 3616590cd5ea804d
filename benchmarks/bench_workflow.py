"""Wall time of the whole workflow (smoke config by default, or the default config).

    python benchmarks/bench_workflow.py            # smoke config, fresh temporary directory
    python benchmarks/bench_workflow.py --default  # default config (~10-20 min on 2 cores)

Printed, not asserted. The numba cache is kept (a warm cache is the normal case after the
first run; pass --cold to point NUMBA_CACHE_DIR at an empty directory).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--default", action="store_true", help="run the default config")
    ap.add_argument("--cold", action="store_true", help="empty numba cache")
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        if args.cold:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
        cmd = [
            sys.executable,
            "-m",
            "snakemake",
            "-s",
            str(ROOT / "Snakefile"),
            "--directory",
            tmp,
            "--cores",
            str(args.cores),
            "--quiet",
            "rules",
        ]
        if not args.default:
            cmd += ["--configfile", str(ROOT / "config" / "smoke.yaml")]
        t0 = time.perf_counter()
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode:
            print(r.stdout[-3000:], r.stderr[-3000:])
            raise SystemExit(r.returncode)
        size = sum(f.stat().st_size for f in Path(tmp, "results").rglob("*") if f.is_file())
        print(
            f"workflow ({'default' if args.default else 'smoke'} config, --cores {args.cores}, "
            f"{'cold' if args.cold else 'warm'} numba cache): {wall:.1f} s wall, "
            f"results {size / 1e6:.1f} MB"
        )


if __name__ == "__main__":
    main()
