#!/usr/bin/env bash
# The heavy third-party check, apart from the main suite (torch is ~3 GB with its CUDA wheels):
# TorchRL's PettingZooWrapper (check_env_specs) and independent Q-learning built from TorchRL's
# parts train on the PettingZoo env for 4,000 steps against a real env_server
# (clients/python/tests/test_torchrl.py). Installs torch, torchrl and the client into
# target/marlenv by itself.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release -p env_server
PY="${PYTHON:-python3}"
VENV=target/marlenv
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check setuptools wheel "grpcio-tools>=1.60" "pytest>=7" "torch>=2.2" "torchrl>=0.8"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation ./clients/python
SOCCER_BIN_DIR="$PWD/target/release" "$VENV/bin/python" -m pytest -q -s clients/python/tests/test_torchrl.py
