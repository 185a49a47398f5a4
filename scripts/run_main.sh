#!/usr/bin/env bash
# The main job on the embedded defaults: install dependencies, build, then run it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
./build/trainer/mimicpool robot info
./build/trainer/mimicpool robot hold
