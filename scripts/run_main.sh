#!/usr/bin/env bash
# The main job on the embedded defaults: install, build, generate the default motion dataset, train the
# privileged teacher with the quick-start config (2 processes on 2 cores, at most 30 minutes), export it for deployment,
# and evaluate it on the held-out clips (H2O's metrics, printed as a table).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh mimicpool
BIN=./build/trainer/mimicpool
RUN="${RUN:-teacher_quickstart}"
# ITERATIONS=N changes the training's length (e.g. 5 to try the whole pipeline in a minute); MAX_MINUTES=M
# caps its wall-clock time (default 30, the main job's budget), which only a machine slower than ours reaches.
EXTRA="run.iterations=${ITERATIONS:-1300} run.max_minutes=${MAX_MINUTES:-30}"
DATA=runs/data/g1_default.h5
mkdir -p runs/data
[ -f "$DATA" ] || "$BIN" motion synth --no-infeasible --out "$DATA"
"$BIN" motion check "$DATA" > runs/data/g1_default_check.txt
# Two processes x 1 thread train faster than one process x 2 threads on 2 cores (docs/benchmarks.md).
# ppo.num_envs is per process: 256 / PROCESSES gives 6144 samples per iteration, twice the quick-start config's
# 3072: the ranks synchronise half as often per sample, and at equal wall-clock time 2 x 128 envs trained more
# samples than 2 x 64 and tracked more held-out clips
# (docs/experiments/notebook.md, "The main job at 2 processes x 128 envs").
PROCESSES="${PROCESSES:-2}"
if [ -f "runs/$RUN/checkpoint.pt" ]; then
  "$BIN" train --processes "$PROCESSES" --resume "runs/$RUN" $EXTRA
else
  "$BIN" train --processes "$PROCESSES" --config configs/tasks/teacher_quickstart.toml --run "$RUN" \
    ppo.num_envs=$((256 / PROCESSES)) $EXTRA
fi
"$BIN" export "runs/$RUN"
"$BIN" eval --policy "runs/$RUN/policy.pt" --motions "$DATA" --split test --label "$RUN"
