#!/usr/bin/env bash
# The Python package's tests (docs/guide/python.md#tests): builds the
# `dsmpc` wheel and the template's with pip into a fresh virtual
# environment, then runs pytest, the stubs' check (mypy's stubtest) and
# mypy on the tests. Compares with the command line at $DSMPC_BIN (default
# target/debug/dsmpc, built by `cargo test --workspace`).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install -q --upgrade pip
# The dev profile reuses what `cargo test --workspace` compiled (the
# workspace's target directory); a user's `pip install ./python` builds
# the release profile.
export MATURIN_PEP517_ARGS="${MATURIN_PEP517_ARGS:---profile dev}"
"$venv/bin/pip" install -q "./python[test,examples]" ./python/template
export DSMPC_BIN="${DSMPC_BIN:-$PWD/target/debug/dsmpc}"
"$venv/bin/python" -m pytest -q python/tests python/template/tests
"$venv/bin/python" -m mypy.stubtest dsmpc --allowlist python/stubtest-allowlist.txt
"$venv/bin/python" -m mypy --strict python/tests
