#!/usr/bin/env bash
# CI step (.ci/run): start the single-node SLURM cluster, run the cluster test
# (tests/test_slurm.py: the smoke workflow through SLURM equals the local run), stop it.
# If apt-get cannot install SLURM (cluster/slurm-local.sh exit 3: the Debian mirror is
# unreachable, an outage outside the project), the step is skipped with a message; any other
# failure (the plugin's install, the cluster's configuration or start, the test) fails CI.
set -euo pipefail
cd "$(dirname "$0")/.."
# CI time limit: start the step only if it can finish within CI_SLURM_BUDGET_S of CI's start
# (default 1500 s: the step takes 6-7 min, CI must stay well under 30 min)
elapsed=${CI_ELAPSED_S:-0}
budget=${CI_SLURM_BUDGET_S:-1500}
need=420
if (( elapsed + need > budget )); then
    echo "ci-slurm: SKIPPED the SLURM test: CI has run ${elapsed} s, the step needs ~${need} s of a ${budget} s budget" >&2
    exit 0
fi
python -m pip install --quiet -e ".[slurm]"
rc=0
SLURM_LOCAL_TIMEOUT=120 timeout 300 bash cluster/slurm-local.sh start || rc=$?
if [[ $rc == 3 ]]; then
    echo "ci-slurm: SKIPPED the SLURM test: apt-get could not install slurm-wlm/munge" >&2
    exit 0
fi
[[ $rc == 0 ]] || { echo "ci-slurm: the SLURM cluster did not start (exit $rc)" >&2; exit 1; }
trap 'bash cluster/slurm-local.sh stop' EXIT
# one process (-n 0): the module's one cluster test needs no workers beside it
TURBNAV_REQUIRE_SLURM=1 python -m pytest -q -n 0 -p no:cacheprovider -m slurm tests/test_slurm.py
