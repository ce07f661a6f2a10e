#!/usr/bin/env bash
# Every test of the project, as CI runs them: the Rust workspace's (unit,
# integration, generated code, trybuild, doctests, the examples and the
# replay's browser test) and then the Python package's (pytest, the
# notebook, the type stubs; they compare with the command line the first
# part builds).
set -euo pipefail
cd "$(dirname "$0")"
cargo test --workspace
python/test.sh
