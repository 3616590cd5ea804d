"""The smoke workflow through a real SLURM cluster equals the local run, file for file.

Needs a running SLURM cluster (``cluster/slurm-local.sh start``: one node on localhost, the
partition ``local`` of ``profiles/slurm-local``) and the executor plugin (``pip install -e
".[slurm]"``); skipped otherwise. ``.ci/run`` starts the cluster and runs this module
(``cluster/ci-slurm.sh``). Run by hand: ``python -m pytest -m slurm tests/test_slurm.py``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT, job_counts, run_snakemake

sys.path.insert(0, str(ROOT / "cluster"))
from compare_results import compare  # noqa: E402

PROFILE = ROOT / "profiles" / "slurm-local"
SMOKE = ROOT / "config" / "smoke.yaml"
# the swimmer rules, each grouped by the profile (groups: / group-components:)
SWIMMER_RULES = ("local_run", "guided_run", "swarm_run", "speed_optimum", "targets")


def _cluster_up() -> str | None:
    """None when a SLURM controller answers and the profile's partition has a usable node;
    else why not."""
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return "snakemake-executor-plugin-slurm is not installed (pip install -e '.[slurm]')"
    if shutil.which("sinfo") is None:
        return "SLURM is not installed (cluster/slurm-local.sh start)"
    try:
        r = subprocess.run(
            ["sinfo", "-h", "-p", "local", "-o", "%T"], capture_output=True, text=True, timeout=30
        )
    except subprocess.TimeoutExpired:
        return "sinfo did not answer in 30 s"
    states = r.stdout.split()
    if r.returncode != 0 or not any(s in ("idle", "mixed", "allocated") for s in states):
        return f"no SLURM node up in partition 'local' ({r.stderr.strip() or states})"
    return None


_WHY = _cluster_up()
# set by cluster/ci-slurm.sh, which has started the cluster: a missing one fails, not skips
_REQUIRED = os.environ.get("TURBNAV_REQUIRE_SLURM") == "1"
needs_cluster = pytest.mark.skipif(_WHY is not None and not _REQUIRED, reason=_WHY or "")


def _slurm_jobs(run_id: str) -> list[tuple[str, str]]:
    out = subprocess.run(
        ["squeue", "--states=all", "--noheader", f"--name={run_id}", "--format=%T|%k"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return [tuple(line.split("|", 1)) for line in out.splitlines()]


@pytest.mark.slurm
@pytest.mark.slow
@needs_cluster
def test_smoke_through_slurm_equals_local(tmp_path):
    assert _WHY is None, _WHY
    local, cluster = tmp_path / "local", tmp_path / "slurm"
    run_snakemake(local, configs=[SMOKE])
    # cores=1 as in the profile (the CPUs of a group job; --cores on the command line wins)
    r = run_snakemake(cluster, "--profile", PROFILE, cores=1, configs=[SMOKE], timeout=1800)
    out = r.stdout + r.stderr

    # bit-identical result datasets and tables (figures and logs left out)
    cmp = compare(local, cluster)
    assert cmp["equal"], cmp
    assert cmp["chunks"] > 100, cmp  # the Zarr chunks of the flow store and every run

    # every job ran on the cluster: none through the local executor, each SLURM job done
    run_id = re.search(r"SLURM run ID: (\S+)", out).group(1)
    jobs = _slurm_jobs(run_id)
    assert jobs and all(state == "COMPLETED" for state, _ in jobs), jobs
    local = set(re.findall(r"^localrule (\w+):", out, re.M)) - {"all"}  # `all` runs nothing
    assert not local, f"jobs ran on the submit host: {local}"
    # swimmer jobs in groups: one SLURM job per group, none per swimmer job
    names = [c.removeprefix("rule_").split("_wildcards_")[0] for _, c in jobs]
    assert not set(names) & set(SWIMMER_RULES), names
    planned = job_counts(out)
    n_swimmer = sum(planned.get(rule, 0) for rule in SWIMMER_RULES)
    # a group job's name: <group>_<its rules, sorted> (Snakemake's GroupJob.name)
    groups = {"local_local_run", "tables_speed_optimum_targets", "guided_guided_run"}
    groups.add("swarm_swarm_run")
    n_groups = sum(n in groups for n in names)
    assert 0 < n_groups < n_swimmer / 3, (n_groups, n_swimmer)


def test_jhtdb_rules_stay_on_the_submit_host(tmp_path, monkeypatch):
    """With config/paper.yaml, the JHTDB jobs are local rules under both SLURM profiles: in
    the workflow's localrules and in none of the profiles' groups (a grouped rule is never
    local). No network: the workflow is only parsed."""
    yaml = pytest.importorskip("yaml")
    pytest.importorskip("givernylocal")
    from snakemake.api import SnakemakeApi
    from snakemake.settings.types import ConfigSettings, OutputSettings, ResourceSettings

    monkeypatch.setenv("JHTDB_AUTH_TOKEN", "not-a-token")  # parsed, never sent
    monkeypatch.chdir(tmp_path)
    with SnakemakeApi(OutputSettings(quiet={"all"})) as api:
        wf = api.workflow(
            resource_settings=ResourceSettings(cores=2),
            config_settings=ConfigSettings(configfiles=[ROOT / "config" / "paper.yaml"]),
            snakefile=ROOT / "Snakefile",
            workdir=tmp_path,
        )._workflow
        jhtdb = sorted(r.name for r in wf.rules if r.name.startswith("jhtdb_"))
        local = set(wf._localrules)
    assert {"jhtdb_check", "jhtdb_card", "jhtdb_speed"} <= set(jhtdb), jhtdb
    assert set(jhtdb) <= local, (jhtdb, local)
    for profile in ("slurm", "slurm-local"):
        cfg = yaml.safe_load((ROOT / "profiles" / profile / "config.yaml").read_text())
        grouped = {g.split("=")[0] for g in cfg.get("groups", [])}
        assert not grouped & set(jhtdb), (profile, grouped)
        assert "jhtdb=1" in cfg["resources"], profile  # and they run one at a time
