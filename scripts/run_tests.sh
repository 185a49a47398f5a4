#!/usr/bin/env bash
# Install dependencies, build, and run the whole test suite (ctest).
# Tests that compare against third-party reference files run when MIMICPOOL_REFERENCE points at them
# (CI sets it); without it they are skipped with a message.
#
# --sanitize address,undefined: builds the torch-free libraries and their test programs with ASan + UBSan
# (leak checking on) into build-sanitize/ and runs those programs; any sanitizer report fails the run. The
# tests that drive the mimicpool binary (which links LibTorch, not instrumented here) are left out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh

if [ "${1:-}" = "--sanitize" ]; then
  SAN="${2:?--sanitize needs a list, e.g. address,undefined}"
  JOBS="${JOBS:-$(nproc)}"
  DIR=build-sanitize
  FLAGS="-fsanitize=$SAN -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
  cmake -S . -B "$DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$FLAGS" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$SAN" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=$SAN" > /dev/null
  # target/fast builds one target without its CMake dependencies (the test programs depend on the binary):
  # the libraries are built first, in dependency order.
  LIBS="mimicpool_common mimicpool_mujoco mimicpool_robot mimicpool_motion_io mimicpool_motion mimicpool_pool
        mimicpool_randomization mimicpool_tasks"
  TESTS="envs_tests motion_io_tests motion_tests motion_check_tests motion_synth_tests retarget_tests tracking_tests"
  for t in $LIBS $TESTS; do cmake --build "$DIR" --target "$t/fast" -j "$JOBS"; done
  # Tests that run the binary, and the one long soak-like test (its sanitizer run takes ~20 minutes).
  SKIP="RobotBadInput.BinaryReportsErrorsOnStderrWithNonZeroExit:G1Csv.ImportCommandReadsAFolderAndInfoAndCheckReadTheDataset"
  SKIP="$SKIP:Retarget.FolderWithABrokenFileConvertsTheRestAndExitsNonZero:EnvPool.RandomActionsNeverPutNaNInAnyBuffer"
  export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  export OPENBLAS_NUM_THREADS=1
  failed=0
  for t in $TESTS; do
    log="$DIR/$t.log"
    if "$DIR/tests/$t" --gtest_filter="-$SKIP" > "$log" 2>&1; then status=ok; else status=FAILED; failed=1; fi
    reports=$(grep -c -E 'ERROR: (Address|Leak)Sanitizer|runtime error:' "$log" || true)
    echo "sanitize ($SAN): $t: $status, $(grep -E '^\[  PASSED  \]' "$log" | sed 's/\[  PASSED  \] //'), $reports sanitizer reports ($log)"
  done
  exit $failed
fi

bash scripts/build.sh
cd build
ctest --output-on-failure --timeout 900
