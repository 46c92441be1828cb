#!/usr/bin/env bash
# The cluster's heavy check, apart from the main suite (Ray is ~200 MB from PyPI and the checks
# start Ray clusters of up to three nodes and ~35 short trainer runs): cluster/tests/test_cluster.py
# on this machine, inside a network namespace that has the loopback interface alone (so Ray's
# traffic stays on 127.0.0.x), niced; then the figures of docs/cluster.md (cluster/bench.py,
# last line JSON). Installs Ray and the package into target/clusterenv; Ray's token is drawn by
# the harness (`soccer-cluster token`) into a folder of its own, never ~/.ray.
#   bash scripts/test_cluster.sh [test|bench|all] [pytest arguments, e.g. -k frozen]
# SOCCER_BIN_DIR names prebuilt binaries (default: a release build made here).
# Needs root (or CAP_SYS_ADMIN) for the network namespace and the memory cgroup of the OOM
# check: CI and the sessions run as root.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${SOCCER_BIN_DIR:-}" ]; then
    cargo build --release -p trainer -p env_server -p eval
    SOCCER_BIN_DIR="$PWD/target/release"
fi
PY="${PYTHON:-python3}"
VENV=target/clusterenv
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -e "./cluster[test]"
export SOCCER_BIN_DIR SOCCER_REPO="$PWD" RAY_USAGE_STATS_ENABLED=0
what="${1:-test}"
[ $# -gt 0 ] && shift
inside() {  # runs "$@" in a fresh network namespace with only loopback, up
    unshare --net bash -c 'ip link set lo up && exec "$@"' inside "$@"
}
if [ "$what" = test ] || [ "$what" = all ]; then
    inside nice -n 10 "$VENV/bin/python" -m pytest -q -s -p no:cacheprovider cluster/tests/test_cluster.py "$@"
fi
if [ "$what" = bench ] || [ "$what" = all ]; then
    inside nice -n 10 "$VENV/bin/python" cluster/bench.py
fi
