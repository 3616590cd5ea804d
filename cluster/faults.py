"""Faults on the local SLURM cluster: the workflow must still complete, bit-identical.

    python cluster/faults.py FAULT WORKDIR --reference RUN [--configfile F ...] [--ungrouped]

FAULT is one of
- ``scancel``: the first swimmer SLURM job seen running is cancelled (``scancel``); the
  profile's ``retries: 1`` resubmits it;
- ``drain``: once swimmer jobs run, the node is drained (``scontrol update
  nodename=<node> state=drain``): running jobs finish, nothing new starts; after
  ``--hold`` seconds (default 30) it is resumed;
- ``kill``: once swimmer jobs run, the Snakemake process is killed with SIGKILL (no clean-up
  of its own); its orphaned SLURM jobs are cancelled (``scancel --name=<run id>``, what a
  user does after losing the submit process; a job left to finish would race the rerun for
  its outputs), the result files are checked, the lock the kill left is removed
  (``--unlock``) and Snakemake is started again (the profile's ``--rerun-incomplete``).

The run starts from RUN's flow (``--reference``, a finished run of the same config, e.g.
from ``cluster/bench.py local``), through profiles/slurm-local (grouped; ``--ungrouped``:
without its groups). Checks, printed as JSON and written to WORKDIR/fault-<FAULT>.json:
Snakemake's exit status 0 (after the restart, for ``kill``); every result file
bit-identical to RUN's (cluster/compare_results.py); no temporary output (``*.tmp-*``) left;
for ``kill``, every result file present under its final name between the kill and the
restart already equal to RUN's (a partial file under a final name would differ). Exit
status 0 when all hold. Needs the cluster up (cluster/slurm-local.sh start).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench import PROFILE, seed_flow, ungrouped_profile  # noqa: E402
from compare_results import compare, result_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# The plugin's SLURM comment: rule_<rule>[_wildcards_<...>] for a job alone,
# rule_<group>_<its rules, sorted, joined by _> for a group job (Snakemake's GroupJob.name)
SWIM_RULES = ("local_run", "guided_run", "swarm_run")
SWIM_GROUPS = ("local_local_run", "guided_guided_run", "swarm_swarm_run")


def is_swimmer(comment: str) -> bool:
    name = comment.removeprefix("rule_").split("_wildcards_")[0]
    return name in SWIM_RULES or name in SWIM_GROUPS


def squeue(run_id: str, states: str = "all") -> list[tuple[str, str, str]]:
    """(job id, state, comment) of the run's SLURM jobs."""
    out = subprocess.run(
        ["squeue", "--noheader", f"--states={states}", f"--name={run_id}", "--format=%i|%T|%k"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    return [tuple(line.split("|", 2)) for line in out.splitlines()]


def wait_for(pred, timeout: float, what: str, step: float = 0.5):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise TimeoutError(f"timed out after {timeout} s waiting for {what}")


def run_id_of(log: Path):
    m = re.search(r"SLURM run ID: (\S+)", log.read_text()) if log.exists() else None
    return m.group(1) if m else None


def running_swimmer_job(run_id: str):
    for jid, _state, comment in squeue(run_id, "RUNNING"):
        if is_swimmer(comment):
            return jid
    return None


def tmp_leftovers(workdir: Path) -> list[str]:
    return sorted(str(p) for p in (workdir / "results").rglob("*.tmp-*"))


def start(cmd, log: Path, env):
    fh = open(log, "a")
    return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env), fh


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fault", choices=["scancel", "drain", "kill"])
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--reference", type=Path, required=True)
    ap.add_argument("--configfile", nargs="*", default=[])
    ap.add_argument("--ungrouped", action="store_true")
    ap.add_argument("--hold", type=float, default=30.0, help="seconds drained (drain)")
    ap.add_argument("--timeout", type=float, default=3600.0)
    args = ap.parse_args(argv)

    wd = args.workdir
    wd.mkdir(parents=True, exist_ok=True)
    seed_flow(args.reference, wd)
    log = wd / f"snakemake-fault-{args.fault}.log"
    log.unlink(missing_ok=True)
    tmp = tempfile.TemporaryDirectory()
    profile = ungrouped_profile(Path(tmp.name) / "p") if args.ungrouped else PROFILE
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(wd)]
    cmd += ["--profile", str(profile)]
    if args.configfile:
        cmd += ["--configfile", *args.configfile]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    rec = {"fault": args.fault, "grouped": not args.ungrouped, "workdir": str(wd)}
    t0 = time.monotonic()
    proc, fh = start(cmd, log, env)
    run_id = wait_for(lambda: run_id_of(log), 300, "the SLURM run ID")
    victim = wait_for(lambda: running_swimmer_job(run_id), args.timeout, "a running swimmer job")
    rec["victim"] = victim
    rec["victim_what"] = next((c for j, _, c in squeue(run_id) if j == victim), None)

    if args.fault == "scancel":
        subprocess.run(["scancel", victim], check=True)
        rec["action"] = f"scancel {victim}"
    elif args.fault == "drain":
        node = socket.gethostname().split(".")[0]
        upd = ["scontrol", "update", f"nodename={node}"]
        subprocess.run([*upd, "state=drain", "reason=turbnav-fault-test"], check=True)
        time.sleep(args.hold)
        rec["node_state_drained"] = subprocess.run(
            ["sinfo", "-h", "-n", node, "-o", "%T"], capture_output=True, text=True
        ).stdout.strip()
        subprocess.run([*upd, "state=resume"], check=True)
        rec["action"] = f"drain {node} for {args.hold:.0f} s, then resume"
    else:  # kill, once some swimmer runs are written and another one is being run

        def runs_done_and_one_running():
            done = list((wd / "results" / "local").rglob("*.zarr"))
            return len(done) >= 2 and running_swimmer_job(run_id)

        rec["victim"] = wait_for(runs_done_and_one_running, args.timeout, "finished runs")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        fh.close()
        left = [j for j, s, _ in squeue(run_id) if s in ("RUNNING", "PENDING", "COMPLETING")]
        subprocess.run(["scancel", f"--name={run_id}"], check=False)
        wait_for(
            lambda: (
                not any(s in ("RUNNING", "PENDING", "COMPLETING") for _, s, _ in squeue(run_id))
            ),
            120,
            "the orphaned jobs to end",
        )
        ref = result_files(args.reference)
        here = result_files(wd)
        rec["action"] = f"SIGKILL snakemake, scancel {len(left)} orphaned jobs, restart"
        rec["files_at_kill"] = len(here)
        rec["final_names_not_equal_at_kill"] = sorted(k for k, h in here.items() if ref.get(k) != h)
        rec["tmp_at_kill"] = tmp_leftovers(wd)
        with open(log, "a") as f:
            f.write("\n===== unlock and restart after SIGKILL =====\n")
        # a killed Snakemake leaves its lock: --unlock, as its message says, then run again
        subprocess.run([*cmd, "--unlock"], stdout=subprocess.DEVNULL, env=env, check=True)
        proc, fh = start(cmd, log, env)

    rec["rc"] = proc.wait(timeout=args.timeout)
    fh.close()
    rec["wall_s"] = round(time.monotonic() - t0, 1)
    text = log.read_text()
    rec["failed_attempts"] = len(re.findall(r"^    message: Error in |^Error in rule ", text, re.M))
    cmp = compare(args.reference, wd)
    rec["compare"] = {k: v for k, v in cmp.items() if k in ("files", "chunks", "identical")}
    rec["compare"].update({k: cmp[k][:10] for k in ("differ", "only_a", "only_b")})
    rec["equal"] = cmp["equal"]
    rec["tmp_leftovers"] = tmp_leftovers(wd)
    ok = rec["rc"] == 0 and cmp["equal"] and not rec["tmp_leftovers"]
    if args.fault == "kill":
        ok = ok and not rec["final_names_not_equal_at_kill"]
    rec["ok"] = ok
    (wd / f"fault-{args.fault}.json").write_text(json.dumps(rec, indent=1) + "\n")
    print(json.dumps(rec, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
