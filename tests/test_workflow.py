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
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "Snakefile"),
        "--directory",
        str(workdir),
        "--cores",
        "2",
        *args,
        "--configfile",
        *configs,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1500)
    if check and r.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed:\n{r.stdout[-4000:]}\n{r.stderr[-6000:]}"
        )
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
    bad.write_text(
        yaml.safe_dump({"local": {"v_s": [], "theta_c_deg": [30], "tau_surf_tau_eta": [1]}})
    )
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
    # guided: 2 speeds x 2 strategies x 2 variants; swarm: 1 speed x 2 p_target x 1 T_p
    assert counts.get("guided_run") == 8 and counts.get("swarm_run") == 2, counts

    snakemake(tmp_path)
    figures = [f"results/figures/fig{k}.{ext}" for k in range(1, 6) for ext in ("pdf", "png")]
    tables = [
        "results/local/smoke24/optimum.csv",
        "results/guided/smoke24/summary.csv",
        "results/swarm/smoke24/paper-horizon/summary.csv",
        "results/headline/smoke24/headline.csv",
        "results/headline/smoke24/headline.md",
    ]
    for f in figures + tables + ["results/flow/smoke24/flow_card.json"]:
        assert (tmp_path / f).stat().st_size > 0, f
    headline = (tmp_path / "results/headline/smoke24/headline.md").read_text()
    assert "best guided" in headline and "Re_lambda" in headline

    again = snakemake(tmp_path, "-n")
    assert "Nothing to be done" in again.stdout + again.stderr

    # the HTML report gathers every figure and table with its caption, and the flow card
    snakemake(tmp_path, "--report", str(tmp_path / "report.html"))
    html = (tmp_path / "report.html").read_text(errors="replace")
    assert "flow card" in html.lower()
    for label in (
        "local strategies",
        "predictive modes (schematic)",
        "guided strategies",
        "interception and tracking",
        "swarm navigation",
    ):
        assert label in html, label
    for caption in (
        "Guided navigation (paper Sec. III)",
        "Swarm navigation (paper Sec. IV)",
        "headline numbers",
    ):
        assert caption in html, caption

    # one more speed: only its runs, its targets, its guided runs and the aggregates
    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump({"local": {"v_s": [0.5, 1.0, 2.0]}}))
    dry = snakemake(tmp_path, "-n", extra_config=[extra])
    counts = job_counts(dry.stdout + dry.stderr)
    assert counts.get("local_run") == 5, counts
    assert counts.get("targets") == 1 and counts.get("local_summary") == 1, counts
    assert counts.get("speed_optimum") == 1 and counts.get("guided_run") == 4, counts
    assert "flow_dns" not in counts and "swarm_run" not in counts, counts
