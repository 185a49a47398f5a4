#!/usr/bin/env bash
# Install dependencies, build, and run the whole test suite (ctest).
# Tests that compare against third-party reference files run when MIMICPOOL_REFERENCE points at them
# (CI sets it); without it they are skipped with a message.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
cd build
ctest --output-on-failure --timeout 900
