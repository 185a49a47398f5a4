#!/bin/bash
# The motion library's reference queries per env step, this tree against another revision, on one machine in one
# run (docs/benchmarks.md, "The compact library"): builds the motion libraries of REV in a worktree
# (build-ab/REV), compiles scripts/bench/query_ab.cc against both trees, and runs the two in turn ROUNDS times.
#   scripts/bench_query_ab.sh REV DATASET.h5 [REPEATS]
# Run it on an idle machine (no training): the figures are microseconds.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 REV DATASET.h5 [REPEATS]" >&2; exit 2; }
REV=$1 DATA=$(realpath "$2") REPEATS=${3:-3}
JOBS=${JOBS:-2}
[ -f "$DATA" ] || { echo "$0: $DATA: file not found" >&2; exit 2; }
OLD=build-ab/$(git rev-parse --short "$REV")
if [ ! -d "$OLD/src" ]; then
  mkdir -p "$OLD"
  git worktree add --detach "$OLD/src" "$REV" >/dev/null
fi
cmake -S "$OLD/src" -B "$OLD/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$OLD/build" -j "$JOBS" --target mimicpool_motion mimicpool_robot >/dev/null
cmake --build build -j "$JOBS" --target mimicpool_motion mimicpool_robot >/dev/null
harness() {  # SRC_TREE BUILD_DIR OUT
  g++ -O2 -std=c++17 -I"$1" -I/usr/include/hdf5/serial scripts/bench/query_ab.cc -o "$3" \
    "$2"/motion_data/libmimicpool_motion.a "$2"/motion_data/libmimicpool_motion_io.a "$2"/envs/libmimicpool_robot.a \
    "$2"/envs/libmimicpool_mujoco.a "$2"/envs/libmimicpool_common.a -L/usr/lib/x86_64-linux-gnu/hdf5/serial \
    -lhdf5 -lmujoco -ltbb -ltomlplusplus -lpthread
}
harness "$OLD/src" "$OLD/build" "$OLD/query_ab"
harness . build build-ab/query_ab_head
echo "| run | tree | current frame (us) | 6 future frames (us) | next root + joints (us) | one env step (us) | bytes per frame |"
echo "|---|---|---|---|---|---|---|"
for r in $(seq "$REPEATS"); do
  for tree in "$REV" HEAD; do
    if [ "$tree" = HEAD ]; then out=$(build-ab/query_ab_head configs/robots/g1.toml "$DATA")
    else out=$(cd "$OLD/src" && "../query_ab" configs/robots/g1.toml "$DATA"); fi
    echo "$out" | awk -F'\t' -v r="$r" -v t="$tree" '{v[NR]=$2} END {printf "| %s | %s | %s | %s | %s | %s | %s |\n", r, t, v[1], v[2], v[3], v[4], v[5]}'
  done
done
