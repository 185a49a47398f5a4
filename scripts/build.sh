#!/usr/bin/env bash
# Configures and builds mimicpool (Release) into build/. Uses every core unless JOBS is set.
#   scripts/build.sh            everything (the binary and the test programs)
#   scripts/build.sh mimicpool  only the named targets (the jobs that run the binary build just it)
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$JOBS" ${1:+--target "$@"}
