#!/usr/bin/env bash
# Sets up APPL (scripts/setup.sh) and runs the test suite: every test except those
# labelled `slow` (run those with: ctest --test-dir build -L slow).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
BUILD_DIR="${APPL_BUILD_DIR:-build}"
ctest --test-dir "$BUILD_DIR" -LE slow --output-on-failure -j "$(nproc)" "$@"
