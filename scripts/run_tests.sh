#!/usr/bin/env bash
# Install dependencies, build, and run the whole test suite (ctest).
# Tests that compare against third-party reference files run when MIMICPOOL_REFERENCE points at them
# (CI sets it); without it they are skipped with a message.
#
# --sanitize address,undefined: builds the torch-free libraries, their test programs and the fuzz targets'
# corpus replays with ASan + UBSan (leak checking on) into build-sanitize-address-undefined/ and runs them; any
# sanitizer report fails the run (CI runs it after the normal suite). The tests that drive the mimicpool binary (which links LibTorch, not instrumented here) are left out.
# --sanitize thread: the same with TSan, for the threaded parts (the env pool, the motion library), with the
# third-party suppressions of tests/sanitizers/tsan.supp.
# --sanitize address,undefined --torch: the whole binary too (LibTorch itself uninstrumented; about 20 minutes
# of build on 2 cores) into build-sanitize-torch/, and the test programs that drive it
# (fault_tests, cli_tests: train, resume, export, eval, every bench, full disk, damaged checkpoints).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh

if [ "${1:-}" = "--sanitize" ]; then
  SAN="${2:?--sanitize needs a list, e.g. address,undefined}"
  JOBS="${JOBS:-$(nproc)}"
  DIR="build-sanitize-${SAN//,/-}"
  TORCH=0
  [ "${3:-}" = "--torch" ] && { TORCH=1; DIR="build-sanitize-torch"; }
  FLAGS="-fsanitize=$SAN -fno-omit-frame-pointer"
  [[ "$SAN" == *undefined* ]] && FLAGS="$FLAGS -fno-sanitize-recover=undefined"
  cmake -S . -B "$DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$FLAGS" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$SAN" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=$SAN" > /dev/null
  # target/fast builds one target without its CMake dependencies (the test programs depend on the binary):
  # the libraries are built first, in dependency order.
  LIBS="mimicpool_common mimicpool_mujoco mimicpool_robot mimicpool_motion_io mimicpool_motion mimicpool_pool
        mimicpool_randomization mimicpool_amo_module mimicpool_tasks mimicpool_deploy"
  # The fuzz targets' replays over their corpus and regressions (tests/fuzz), under the same sanitizers.
  FUZZ="g1_csv config dataset policy_json bvh twist_mimic"
  TESTS="envs_tests motion_io_tests motion_tests motion_check_tests motion_synth_tests retarget_tests tracking_tests
         amo_task_tests wire_tests"
  [ "$SAN" = thread ] && TESTS="tracking_tests motion_tests"  # the programs whose code runs threads
  if [ $TORCH = 1 ]; then
    TESTS="fault_tests cli_tests" FUZZ=""
    cmake --build "$DIR" --target mimicpool $TESTS -j "$JOBS"
  else
    for t in $LIBS $TESTS; do cmake --build "$DIR" --target "$t/fast" -j "$JOBS"; done
  fi
  [ "$SAN" = thread ] && FUZZ=""  # single-threaded readers: nothing for TSan there
  for t in $FUZZ; do cmake --build "$DIR" --target "${t}_fuzz/fast" -j "$JOBS"; done
  # Tests that run the binary, and the one long soak-like test (its sanitizer run takes ~20 minutes).
  SKIP="RobotBadInput.BinaryReportsErrorsOnStderrWithNonZeroExit:G1Csv.ImportCommandReadsAFolderAndInfoAndCheckReadTheDataset"
  SKIP="$SKIP:Retarget.FolderWithABrokenFileConvertsTheRestAndExitsNonZero:EnvPool.RandomActionsNeverPutNaNInAnyBuffer"
  SKIP="$SKIP:Retarget.TestTakesAreMarkedByListOrPatternAndAListTypoIsAnError"
  # A memory budget is not the sanitizers' business: their shadow memory and red zones inflate the reading.
  SKIP="$SKIP:EnvPool.AThousandEnvPoolStaysWithinItsMemoryBudget"
  # verify_asan_link_order=0: the full-disk tests preload their ENOSPC shim in front of the ASan runtime.
  export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:verify_asan_link_order=0" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp"
  export OPENBLAS_NUM_THREADS=1
  failed=0
  for t in $TESTS; do
    log="$DIR/$t.log"
    if "$DIR/tests/$t" --gtest_filter="-$SKIP" > "$log" 2>&1; then status=ok; else status=FAILED; failed=1; fi
    reports=$(grep -c -E 'ERROR: (Address|Leak)Sanitizer|runtime error:|WARNING: ThreadSanitizer' "$log" || true)
    echo "sanitize ($SAN): $t: $status, $(grep -E '^\[  PASSED  \]' "$log" | sed 's/\[  PASSED  \] //'), $reports sanitizer reports ($log)"
  done
  for t in $FUZZ; do
    log="$DIR/${t}_fuzz.log"
    if "$DIR/tests/${t}_fuzz" "tests/fuzz/corpus/$t" "tests/fuzz/regressions/$t" > "$log" 2>&1; then status=ok; else status=FAILED; failed=1; fi
    reports=$(grep -c -E 'ERROR: (Address|Leak)Sanitizer|runtime error:' "$log" || true)
    echo "sanitize ($SAN): ${t}_fuzz replay: $status, $(tail -n1 "$log"), $reports sanitizer reports ($log)"
  done
  exit $failed
fi

bash scripts/build.sh
cd build
# Two tests at a time on 2 cores: most of a test's time is its fixture's short training runs and commands, which
# leave a core idle in their I/O and start-up (the suite: about 14 minutes against 20 one at a time).
ctest --output-on-failure --timeout 900 -j "${JOBS:-$(nproc)}"
