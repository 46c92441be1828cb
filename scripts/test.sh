#!/usr/bin/env bash
# The whole test suite: every Rust crate's unit, crate and end-to-end tests.
# Installs what the tests need by itself; nothing but Rust and Python is assumed.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-targets "$@"
