"""Compare the result files of two workflow runs byte for byte.

    python cluster/compare_results.py RUN_A RUN_B [--json OUT]

RUN_A and RUN_B are Snakemake working directories (each with a ``results/`` folder). Every
file under ``results/`` is compared by SHA-256: the Zarr chunk files and metadata of every
flow store and result dataset, the CSV, JSON and Markdown tables and cards. Left out: logs
(``results/logs/``, timings and host names), figures (``*.pdf``, ``*.png``: their metadata
carry creation dates; the tables they plot are compared) and the store-fingerprint cache
(mtimes and inodes). One allowance: a JSON file (a Zarr store's ``zarr.json``, a card) that
differs only in keys named ``wall_time*`` (the DNS records its own wall time in the flow
store's provenance) counts as identical and is listed under ``wall_time_only``. A file
present on one side only is a difference. Exit status 0 when every compared file is
identical, 1 otherwise; ``--json`` writes the counts and the names of the differing and
missing files.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

SKIP_SUFFIXES = {".pdf", ".png"}
SKIP_NAMES = {".store_fingerprint_cache.json"}
SKIP_DIRS = {"logs"}


def result_files(run: Path) -> dict[str, str]:
    """``{path relative to results/: sha256}`` of the compared files of one run."""
    root = Path(run) / "results"
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if not p.is_file() or rel.parts[0] in SKIP_DIRS:
            continue
        if p.suffix in SKIP_SUFFIXES or p.name in SKIP_NAMES or ".tmp-" in p.name:
            continue
        out[rel.as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _strip_wall_times(v):
    """``v`` with every key named wall_time* removed, JSON held in strings included."""
    if isinstance(v, dict):
        return {k: _strip_wall_times(x) for k, x in v.items() if not k.startswith("wall_time")}
    if isinstance(v, list):
        return [_strip_wall_times(x) for x in v]
    if isinstance(v, str) and v[:1] in "{[":
        try:
            return _strip_wall_times(json.loads(v))
        except ValueError:
            return v
    return v


def equal_but_wall_times(a: Path, b: Path) -> bool:
    if a.suffix != ".json":
        return False
    try:
        ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    except ValueError:
        return False
    return ja != jb and _strip_wall_times(ja) == _strip_wall_times(jb)


def compare(run_a: Path, run_b: Path) -> dict:
    """Counts and names: ``files`` (compared on both sides), ``identical``, ``differ``,
    ``only_a``, ``only_b``, ``chunks`` (Zarr chunk files among the compared), ``equal``."""
    a, b = result_files(run_a), result_files(run_b)
    both = sorted(set(a) & set(b))
    changed = [k for k in both if a[k] != b[k]]
    ra, rb = Path(run_a) / "results", Path(run_b) / "results"
    wall = [k for k in changed if equal_but_wall_times(ra / k, rb / k)]
    differ = [k for k in changed if k not in wall]
    chunks = [k for k in both if "/c/" in k or k.rsplit("/", 1)[-1][0].isdigit()]
    return {
        "files": len(both),
        "chunks": len(chunks),
        "identical": len(both) - len(differ),
        "differ": differ,
        "wall_time_only": wall,
        "only_a": sorted(set(a) - set(b)),
        "only_b": sorted(set(b) - set(a)),
        "equal": bool(both) and not differ and set(a) == set(b),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_a", type=Path)
    ap.add_argument("run_b", type=Path)
    ap.add_argument("--json", type=Path, help="write the comparison here")
    args = ap.parse_args(argv)
    r = compare(args.run_a, args.run_b)
    if args.json:
        args.json.write_text(json.dumps(r, indent=1) + "\n")
    print(
        f"{r['files']} files compared ({r['chunks']} Zarr chunks): {r['identical']} identical, "
        f"{len(r['differ'])} differ, {len(r['only_a'])} only in {args.run_a}, "
        f"{len(r['only_b'])} only in {args.run_b}; "
        f"{len(r['wall_time_only'])} of the identical differ only in recorded wall times"
    )
    for k in ("differ", "only_a", "only_b", "wall_time_only"):
        for name in r[k][:20]:
            print(f"  {k}: {name}")
    return 0 if r["equal"] else 1


if __name__ == "__main__":
    sys.exit(main())
