#!/usr/bin/env bash
# Configures and builds mimicpool (Release) into build/. Uses every core unless JOBS is set.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$JOBS"
