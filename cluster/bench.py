"""Run the workflow locally or through the local SLURM cluster and record what it cost.

    python cluster/bench.py MODE WORKDIR [--configfile F ...] [--seed-from RUN] [--out J]

MODE: ``local`` (``--cores 2``, the workflow profile: in-process swimmer jobs), ``slurm``
(profiles/slurm-local without its groups: one SLURM job per job), ``slurm-grouped``
(profiles/slurm-local as it is) or ``slurm-array`` (without its groups, the swimmer rules
as job arrays, as profiles/slurm does). ``--seed-from RUN`` first copies RUN's flow
(``results/flow/``) and Snakemake's metadata of it into WORKDIR, so a run starts from the
same flow store without the DNS. Records (JSON, ``--out``, default WORKDIR/bench.json): the
wall time of the Snakemake process, its exit status, the jobs Snakemake ran, the SLURM jobs
it submitted and, from ``squeue --states=all`` (MinJobAge keeps finished jobs), each SLURM
job's wait in the queue (start - submit) and run time (end - start). Needs the cluster up
(cluster/slurm-local.sh start) for the SLURM modes.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "profiles" / "slurm-local"


def ungrouped_profile(dest: Path, arrays: bool = False) -> Path:
    """profiles/slurm-local less its groups (``arrays``: swimmer rules as job arrays),
    written into ``dest``."""
    cfg = yaml.safe_load((PROFILE / "config.yaml").read_text())
    cfg.pop("groups", None)
    cfg.pop("group-components", None)
    if arrays:
        cfg["slurm-array-jobs"] = "local_run,guided_run,swarm_run"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    return dest


def seed_flow(src: Path, dest: Path) -> None:
    """Copy the flow of run ``src`` (results/flow and the metadata of its files) to ``dest``."""
    shutil.copytree(src / "results" / "flow", dest / "results" / "flow", dirs_exist_ok=True)
    meta = src / ".snakemake" / "metadata"
    if meta.is_dir():
        out = dest / ".snakemake" / "metadata"
        out.mkdir(parents=True, exist_ok=True)
        for f in meta.iterdir():  # file names are base64 of the output path
            shutil.copy2(f, out / f.name)


def snakemake_cmd(mode: str, workdir: Path, configs, extra, profile_dir: Path) -> list[str]:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(workdir)]
    if mode == "local":
        cmd += ["--cores", "2"]
    elif mode == "slurm":
        cmd += ["--profile", str(ungrouped_profile(profile_dir))]
    elif mode == "slurm-array":
        cmd += ["--profile", str(ungrouped_profile(profile_dir, arrays=True))]
    elif mode == "slurm-grouped":
        cmd += ["--profile", str(PROFILE)]
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    if configs:
        cmd += ["--configfile", *map(str, configs)]
    return cmd + list(extra)


def _time(s: str):
    try:
        return datetime.fromisoformat(s).timestamp()
    except ValueError:
        return None


def slurm_jobs(run_id: str) -> list[dict]:
    """The SLURM jobs of one Snakemake run (job name = its SLURM run ID)."""
    fmt = "%i|%T|%V|%S|%e|%k"  # id, state, submit, start, end, comment (rule or group)
    out = subprocess.run(
        ["squeue", "--states=all", "--noheader", f"--name={run_id}", f"--format={fmt}"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    jobs = []
    for line in out.splitlines():
        jid, state, sub, start, end, comment = line.split("|", 5)
        t_sub, t_start, t_end = _time(sub), _time(start), _time(end)
        jobs.append(
            {
                "id": jid,
                "state": state,
                "what": comment,
                "wait_s": t_start - t_sub if t_sub and t_start else None,
                "run_s": t_end - t_start if t_start and t_end else None,
            }
        )
    return jobs


def summarise(jobs: list[dict]) -> dict:
    waits = [j["wait_s"] for j in jobs if j["wait_s"] is not None]
    runs = [j["run_s"] for j in jobs if j["run_s"] is not None]
    return {
        "slurm_jobs": len(jobs),
        "slurm_states": {s: sum(j["state"] == s for j in jobs) for s in {j["state"] for j in jobs}},
        "queue_wait_s": {
            "sum": sum(waits),
            "mean": sum(waits) / len(waits) if waits else None,
            "max": max(waits, default=None),
        },
        "slurm_run_s_sum": sum(runs),
    }


def run(mode, workdir: Path, configs=(), extra=(), seed_from=None, log=None) -> dict:
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    if seed_from:
        seed_flow(Path(seed_from), workdir)
    log = Path(log or workdir / f"snakemake-{mode}.log")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = snakemake_cmd(mode, workdir, configs, extra, Path(tmp) / "profile")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        t0 = time.perf_counter()
        with open(log, "w") as fh:
            rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env).returncode
        wall = time.perf_counter() - t0
    text = log.read_text()
    m = re.search(r"SLURM run ID: (\S+)", text)
    done = re.findall(r"(\d+) of (\d+) steps \(100%\) done", text)
    rec = {
        "mode": mode,
        "workdir": str(workdir),
        "configs": [str(c) for c in configs],
        "seeded_flow": bool(seed_from),
        "rc": rc,
        "wall_s": round(wall, 1),
        "snakemake_jobs": int(done[-1][0]) if done else None,
        "submissions_logged": len(re.findall(r"submitted with SLURM jobid", text)),
        "load_avg_1min_end": os.getloadavg()[0],
    }
    if m:
        jobs = slurm_jobs(m.group(1))
        rec.update(summarise(jobs), run_id=m.group(1), jobs=jobs)
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=["local", "slurm", "slurm-grouped", "slurm-array"])
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--configfile", nargs="*", default=[])
    ap.add_argument("--seed-from", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("extra", nargs="*", help="further Snakemake arguments (after --)")
    args = ap.parse_args(argv)
    rec = run(args.mode, args.workdir, args.configfile, args.extra, args.seed_from)
    out = args.out or args.workdir / "bench.json"
    out.write_text(json.dumps(rec, indent=1) + "\n")
    brief = {k: v for k, v in rec.items() if k != "jobs"}
    print(json.dumps(brief, indent=1))
    return rec["rc"]


if __name__ == "__main__":
    sys.exit(main())
