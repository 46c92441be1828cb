#!/usr/bin/env bash
# The whole test suite: every Rust crate's unit, crate and end-to-end tests, then the Python
# client's tests against the real server and evaluator, and the replication pipeline at smoke size.
# Formatting and clippy warnings fail it first (ruff's for the Python client before its tests).
# Installs what the tests need by itself (cargo-nextest too, when missing); nothing but Rust and Python is
# assumed:
# - Debian's chromium (the replay page is tested in a headless browser), when missing;
# - a virtual environment in target/pyenv with the Python client and its test dependencies.
# At its end (also when a stage fails) it prints the time of each stage, of each Rust test
# binary and the ten slowest tests (scripts/suite_times.py).
# Arguments go to `cargo nextest run` (e.g. a test name filter).
set -euo pipefail
cd "$(dirname "$0")/.."

PY="${PYTHON:-python3}"
TIMES=target/suite
mkdir -p "$TIMES"
: > "$TIMES/stages.tsv"
rm -f target/nextest/ci/junit.xml "$TIMES/pytest.xml"
report() {
    "$PY" scripts/suite_times.py "$TIMES/stages.tsv" target/nextest/ci/junit.xml "$TIMES/pytest.xml" || true
}
trap report EXIT
# stage NAME CMD...: runs CMD and records its wall time (and whether it failed)
stage() {
    local name="$1"; shift
    local t0; t0=$(date +%s%N)
    local rc=0
    "$@" || rc=$?  # (set -e does not stop a function called here: they return on failure)
    local ms=$((($(date +%s%N) - t0) / 1000000))
    printf '%s\t%d.%03d\t%s\n' "$name" $((ms / 1000)) $((ms % 1000)) \
        "$([ $rc = 0 ] && echo ok || echo "failed ($rc)")" >> "$TIMES/stages.tsv"
    return $rc
}

install_chromium() {
    if [ -z "${CHROMIUM:-}" ] && ! command -v chromium >/dev/null 2>&1; then
        echo "installing Debian's chromium for the replay page test"
        if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
        $SUDO apt-get update -qq || return
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
    fi
}
stage "chromium (installed when missing)" install_chromium

# formatting first: a difference fails the suite
stage "cargo fmt --check" cargo fmt --all -- --check
# no module cycles in any crate (ARCHITECTURE.md says there are none)
stage "module cycles" "$PY" scripts/module_cycles.py

# One compilation for clippy, the tests and the binaries: clippy-driver is the workspace's
# compiler (what `cargo clippy` runs, here with code generation), so every crate of the
# workspace is linted with `-D warnings` in the build the tests use (dependencies are compiled
# once, not checked apart). One `cargo build --all-targets` builds the libraries, the binaries
# (env_server, eval and trainer for the Python tests and the replication smoke), the tests
# (with and without cfg(test)) and the examples in one profile and one feature resolution:
# built apart, `cargo build --bins` resolves features without the dev-dependencies and compiled
# candle, the trainer and a few more again (9.6 min on the 2-core AMD EPYC); nextest then
# finds every test binary built.
CLIPPY_DRIVER="$(command -v clippy-driver || true)"
if [ -z "$CLIPPY_DRIVER" ]; then
    echo "clippy-driver not found: rustup component add clippy" >&2
    exit 1
fi
export RUSTC_WORKSPACE_WRAPPER="$CLIPPY_DRIVER"
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"  # cargo clippy -- -D warnings
stage "clippy + build (--all-targets, one profile)" cargo build --workspace --all-targets

# cargo-nextest from crates.io where the machine lacks it (a few minutes, once)
if ! cargo nextest --version >/dev/null 2>&1; then
    stage "cargo-nextest (installed when missing)" \
        env -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS cargo install --locked cargo-nextest
fi

# every test in its own process, two at a time (.config/nextest.toml); no doctests exist
stage "Rust tests (cargo nextest, 2 at a time)" \
    cargo nextest run --profile ci --workspace --all-targets "$@"

# the paper's experiment end to end at smoke size (a few hundred windows a run, one game a
# pairing), from scratch: every stage of scripts/replicate.sh must leave its files; with the
# binaries just built (nothing is built again)
rm -rf target/replication_smoke
stage "replication smoke" env TRAINER=target/debug/trainer EVAL=target/debug/eval SEEDS="0 1" \
    bash scripts/replicate.sh --smoke
# a run directory lost after its run was published comes back from the results (its snapshots
# are published with it): nothing is trained or played again, no stage is timed again
replication_restore() {
    local out=target/replication_smoke/seed1
    local before; before=$(md5sum < "$out/timings.tsv")
    local before_n; before_n=$(wc -l < "$out/timings.tsv")
    rm -rf target/replication_smoke/runs/seed1
    local log; log=$(env TRAINER=target/debug/trainer EVAL=target/debug/eval SEEDS="1" \
        bash scripts/replicate.sh --smoke) || return
    local restored; restored=$(grep -c ': trained (restored from' <<< "$log" || true)
    if [ "$restored" -ne 5 ]; then echo "restore: $restored of 5 runs restored" >&2; return 1; fi
    if [ "$(md5sum < "$out/timings.tsv")" != "$before" ]; then
        echo "restore: timings.tsv changed on a rerun that had nothing to do" >&2; return 1
    fi
    # a tables stage resumed after its first matches were done is timed when it plays one
    rm -rf "$out/tables/table2/dueling_full_vs_drqn_full"
    env TRAINER=target/debug/trainer EVAL=target/debug/eval SEEDS="1" STAGES=tables \
        bash scripts/replicate.sh --smoke > /dev/null || return
    [ -s "$out/tables/table2/dueling_full_vs_drqn_full/match.json" ] || { echo "restore: the match was not played again" >&2; return 1; }
    local added; added=$(tail -n +"$(( before_n + 1 ))" "$out/timings.tsv" | cut -f1)
    if [ "$added" != "tables" ]; then echo "restore: the resumed tables stage added '$added' to timings.tsv, want one 'tables' row" >&2; return 1; fi
}
stage "replication smoke: a lost run directory restored" replication_restore

VENV=target/pyenv
python_env() {
    if [ ! -x "$VENV/bin/python" ]; then
        "$PY" -m venv "$VENV" || return
    fi
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check setuptools wheel "grpcio-tools>=1.60" "grpcio-reflection>=1.60" "supersuit>=3.9" "pytest>=7" "ruff>=0.5" "dm-env-rpc>=1.1" "dm-env>=1.6" "dm-tree" "absl-py" "pyyaml>=6" "psutil>=5" "jsonschema>=4" "fmpy>=0.3.32" "fmugym>=0.2"
}
stage "Python venv (pip)" python_env
# the Python client's lints (its pyproject.toml says which)
stage "ruff" "$VENV/bin/ruff" check clients/python cluster
# the stubs are generated from proto/ by the package's build (grpcio-tools, above)
stage "Python client install" "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation ./clients/python
# the cluster package without Ray (its command line, and deploy/kubernetes/ checked against the
# binaries); the multi-node Ray checks are scripts/test_cluster.sh's
stage "cluster package install (no Ray)" "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e ./cluster
stage "Python tests (pytest)" env SOCCER_BIN_DIR="$PWD/target/debug" \
    "$VENV/bin/python" -m pytest -q clients/python/tests cluster/tests/test_cli.py cluster/tests/test_manifests.py \
    --junitxml="$TIMES/pytest.xml"
