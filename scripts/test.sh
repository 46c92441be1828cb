#!/usr/bin/env bash
# The whole test suite: every Rust crate's unit, crate and end-to-end tests, then the Python
# client's tests against the real server and evaluator, and the replication pipeline at smoke size.
# Formatting and clippy warnings fail it first (ruff's for the Python client before its tests).
# Installs what the tests need by itself; nothing but Rust and Python is assumed:
# - Debian's chromium (the replay page is tested in a headless browser), when missing;
# - a virtual environment in target/pyenv with the Python client and its test dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${CHROMIUM:-}" ] && ! command -v chromium >/dev/null 2>&1; then
    echo "installing Debian's chromium for the replay page test"
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi

# formatting and lints first: a warning fails the suite
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings

# the binaries the Python tests start (env_server, eval, trainer)
cargo build --workspace --bins
cargo test --workspace --all-targets "$@"

# the paper's experiment end to end at smoke size (a few hundred windows a run, one game a
# pairing), from scratch: every stage of scripts/replicate.sh must leave its files
rm -rf target/replication_smoke
bash scripts/replicate.sh --smoke

PY="${PYTHON:-python3}"
VENV=target/pyenv
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check setuptools wheel "grpcio-tools>=1.60" "grpcio-reflection>=1.60" "supersuit>=3.9" "pytest>=7" "ruff>=0.5" "dm-env-rpc>=1.1" "dm-env>=1.6" "dm-tree" "absl-py"
# the Python client's lints (its pyproject.toml says which)
"$VENV/bin/ruff" check clients/python
# the stubs are generated from proto/ by the package's build (grpcio-tools, above)
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation ./clients/python
SOCCER_BIN_DIR="$PWD/target/debug" "$VENV/bin/python" -m pytest -q clients/python/tests
