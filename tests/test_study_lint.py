"""Every study config (config/studies/*.yaml) gives a workflow that Snakemake's linter
passes: the study's rule files, read only when its key is given, follow the same house
rules as the default workflow (tests/test_workflow.py::test_lint_clean lints that one)."""

from pathlib import Path

import pytest
from conftest import run_snakemake

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted((ROOT / "config" / "studies").glob("*.yaml"))
# the tuning studies are run over the flow ensemble (README, "Replicates and studies")
OVER_ENSEMBLE = ("swarm_tuning", "swarm_tuning_remedies")


@pytest.mark.parametrize("study", STUDIES, ids=[p.stem for p in STUDIES])
def test_study_workflow_lints_clean(tmp_path, study):
    base = [ROOT / "config" / "ensemble.yaml"] if study.stem in OVER_ENSEMBLE else []
    r = run_snakemake(tmp_path, "--lint", configs=[*base, study], check=False)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "Lints for" not in out, out[-3000:]
