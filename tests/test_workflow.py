"""The workflow end to end on the smoke config, and its start-up validation.

Each test runs Snakemake in a temporary working directory (``--directory``), so the
repository's own ``results/`` is never touched.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "config" / "smoke.yaml"


def snakemake(workdir, *args, extra_config=(), check=True):
    configs = [str(SMOKE), *map(str, extra_config)]
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "--directory",
           str(workdir), "--cores", "2", *args, "--configfile", *configs]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1500)
    if check and r.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{r.stdout[-4000:]}\n{r.stderr[-6000:]}")
    return r


def job_counts(output: str) -> dict:
    """Parse Snakemake's 'Job stats' table of a dry run into {rule: count}."""
    counts = {}
    m = re.search(r"Job stats:\s*\n(.*?)\n\s*\n", output, re.S)
    if not m:
        return counts
    for line in m.group(1).splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[1].isdigit() and parts[0] not in ("job", "total"):
            counts[parts[0]] = int(parts[1])
    return counts


def test_bad_config_stops_before_any_job(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"local": {"v_s": [], "theta_c_deg": [30], "tau_surf_tau_eta": [1]}}))
    r = snakemake(tmp_path, "-n", extra_config=[bad], check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert "config key local.v_s" in out and "at least 1 item" in out
    assert not (tmp_path / "results").exists()


def test_unknown_source_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"flow": {"name": "x", "source": "ftp"}}))
    r = snakemake(tmp_path, "-n", extra_config=[bad], check=False)
    assert r.returncode != 0 and "config key flow.source" in (r.stdout + r.stderr)


def test_lint_clean(tmp_path):
    r = snakemake(tmp_path, "--lint", check=False)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "Lints for" not in out, out[-3000:]


@pytest.mark.slow
def test_smoke_workflow_end_to_end(tmp_path):
    dry = snakemake(tmp_path, "-n")
    counts = job_counts(dry.stdout + dry.stderr)
    n_runs = 2 * (1 + 2 + 2)
    assert counts.get("local_run") == n_runs and counts.get("flow_dns") == 1, counts

    snakemake(tmp_path)
    for f in ("results/figures/fig1.pdf", "results/figures/fig1.png",
              "results/flow/smoke24/flow_card.json", "results/local/smoke24/optimum.csv"):
        assert (tmp_path / f).stat().st_size > 0, f

    again = snakemake(tmp_path, "-n")
    assert "Nothing to be done" in again.stdout + again.stderr

    # the HTML report gathers the figures, tables and flow card with their captions
    snakemake(tmp_path, "--report", str(tmp_path / "report.html"))
    html = (tmp_path / "report.html").read_text(errors="replace")
    assert "local strategies" in html and "flow card" in html.lower()

    # one more speed: only its runs, its targets and the aggregates that read them
    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump({"local": {"v_s": [0.5, 1.0, 2.0]}}))
    dry = snakemake(tmp_path, "-n", extra_config=[extra])
    counts = job_counts(dry.stdout + dry.stderr)
    assert counts.get("local_run") == 5, counts
    assert counts.get("targets") == 1 and counts.get("local_summary") == 1, counts
    assert "flow_dns" not in counts, counts
