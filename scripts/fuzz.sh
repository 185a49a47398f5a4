#!/usr/bin/env bash
# Coverage-guided fuzzing of mimicpool's readers of outside input (docs/reliability.md).
#   scripts/fuzz.sh TARGET SECONDS [libFuzzer flags...]     TARGET: g1_csv config dataset policy_json bvh twist_mimic, or all
# Builds the target with clang for libFuzzer + ASan + UBSan into build-fuzz/, fuzzes it on one core for SECONDS
# starting from tests/fuzz/corpus/TARGET (inputs it learns go to build-fuzz/corpus/TARGET, so the committed
# seed corpus stays small) and prints executions, coverage and findings. A finding's input is saved under
# build-fuzz/findings/TARGET/; once fixed, copy it into tests/fuzz/regressions/TARGET/, which every normal
# test run replays (ctest -R Fuzz). Exits 1 if any target had a finding.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${1:?usage: scripts/fuzz.sh TARGET SECONDS (TARGET: g1_csv config dataset policy_json bvh twist_mimic all)}"
SECONDS_EACH="${2:?usage: scripts/fuzz.sh TARGET SECONDS}"
shift 2
ALL="g1_csv config dataset policy_json bvh twist_mimic"
[ "$TARGET" = all ] && TARGETS="$ALL" || TARGETS="$TARGET"
for t in $TARGETS; do
  [[ " $ALL " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (expected one of: $ALL, all)" >&2; exit 2; }
done
command -v clang++ > /dev/null || { echo "fuzz.sh: clang++ not found (scripts/install_deps.sh installs clang)" >&2; exit 2; }

DIR=build-fuzz
FLAGS="-g -O1 -fno-omit-frame-pointer -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined"
cmake -S . -B "$DIR" -DCMAKE_BUILD_TYPE=None -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DMIMICPOOL_LIBFUZZER=ON -DCMAKE_CXX_FLAGS="$FLAGS" -DCMAKE_C_FLAGS="$FLAGS" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" > "$DIR.cmake.log" 2>&1 ||
  { cat "$DIR.cmake.log" >&2; exit 2; }
for t in $TARGETS; do cmake --build "$DIR" --target "${t}_fuzz" -j "${JOBS:-$(nproc)}" > /dev/null; done

export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=0" UBSAN_OPTIONS="print_stacktrace=1"
found=0
for t in $TARGETS; do
  mkdir -p "$DIR/corpus/$t" "$DIR/findings/$t"
  log="$DIR/fuzz_$t.log"
  # -rss_limit_mb / -malloc_limit_mb: an input that makes a reader allocate gigabytes is a finding too.
  set +e
  "$DIR/tests/${t}_fuzz" "$DIR/corpus/$t" "tests/fuzz/corpus/$t" -max_total_time="$SECONDS_EACH" \
    -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=10 -max_len=65536 -print_final_stats=1 \
    -artifact_prefix="$DIR/findings/$t/" "$@" > "$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  cov=$(grep -oE 'cov: [0-9]+ ft: [0-9]+' "$log" | tail -1 || true)
  corp=$(find "$DIR/corpus/$t" -type f | wc -l)
  artifacts=$(find "$DIR/findings/$t" -type f | wc -l)
  echo "fuzz $t: ${SECONDS_EACH}s, $execs executions, ${cov:-cov: ?}, corpus $corp, findings $artifacts, exit $rc ($log)"
  if [ "$rc" -ne 0 ] || [ "$artifacts" -ne 0 ]; then
    found=1
    grep -m3 -E 'FUZZ FINDING|ERROR: |runtime error|SUMMARY' "$log" >&2 || true
  fi
done
exit $found
