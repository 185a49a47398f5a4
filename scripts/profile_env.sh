#!/usr/bin/env bash
# Instruction-count profile of the env step (valgrind's callgrind: counts, not seconds, so the figures do not
# depend on what else the machine runs) on a trained policy's rollouts, printed as the table of
# docs/benchmarks.md (scripts/callgrind_table.py).
#   scripts/profile_env.sh POLICY [ENVS] [STEPS] [-- bench env options, e.g. --set physics.solver=cg]
# POLICY: a run directory or exported policy.pt; ENVS x STEPS env-steps (default 16 x 100, plus 20 warm-up
# steps each) on one thread. The raw callgrind file is kept as $OUT (default /tmp/mimicpool_callgrind.out).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { sed -n 2,8p "$0" >&2; exit 2; }
POLICY=$1; shift
ENVS=16; STEPS=100
if [ $# -ge 1 ] && [ "$1" != "--" ]; then ENVS=$1; shift; fi
if [ $# -ge 1 ] && [ "$1" != "--" ]; then STEPS=$1; shift; fi
[ "${1:-}" = "--" ] && shift
OUT=${OUT:-/tmp/mimicpool_callgrind.out}
BIN=./build/trainer/mimicpool
command -v valgrind > /dev/null || { echo "profile_env.sh: valgrind is not installed (apt-get install valgrind)" >&2; exit 1; }
[ -x "$BIN" ] || { echo "profile_env.sh: $BIN is missing: build first (scripts/build.sh)" >&2; exit 1; }
# Valgrind 3.19 cannot decode RDTSCP, which Debian's libhwy (loaded through libjxl -> libavcodec -> LibTorch's
# dependencies) runs once while it loads; a copy with RDTSCP replaced by RDTSC + NOP loads instead. The
# profiled code never calls it.
LIBS=$(mktemp -d)
trap 'rm -rf "$LIBS"' EXIT
HWY=$(ldd "$BIN" | awk '/libhwy\.so/ {print $3}')
if [ -n "$HWY" ]; then
  python3 -c "import sys; b = open(sys.argv[1], 'rb').read(); open(sys.argv[2], 'wb').write(b.replace(b'\x0f\x01\xf9', b'\x0f\x31\x90'))" \
    "$HWY" "$LIBS/$(basename "$HWY")"
fi
# OMP_WAIT_POLICY set: the binary re-executes itself without it (trainer/main.cc), which valgrind cannot follow.
OMP_WAIT_POLICY=PASSIVE LD_LIBRARY_PATH="$LIBS${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
  valgrind --tool=callgrind --callgrind-out-file="$OUT" --toggle-collect='mimicpool::EnvPool::Step*' \
  "$BIN" bench env --policy "$POLICY" --envs "$ENVS" --steps "$STEPS" --threads 1 "$@" > "$OUT.log" 2>&1 ||
  { tail -20 "$OUT.log" >&2; exit 1; }
grep -A40 "^contacts over" "$OUT.log" | head -12 || true
echo
python3 scripts/callgrind_table.py "$OUT" $((ENVS * (STEPS + 20)))
