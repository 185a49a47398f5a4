#!/usr/bin/env bash
# Mutation check: can the test suite fail? Applies deliberate faults, one at a time, to a scratch copy of
# the source tree, rebuilds it and runs the tests; every fault must make at least one test fail. Prints
# which tests caught which fault and exits 1 if a fault went unnoticed.
#
#   bash scripts/mutation_check.sh [--all] [--only NAME] [--dir DIR]
#
# --all runs every test for each fault; the default leaves out the three long learning runs (several minutes
# each; the faults below are all caught without them). Uses $JOBS cores (default: all). Needs the build
# dependencies (scripts/install_deps.sh); the scratch copy lives in DIR (default /tmp/mimicpool_mutants).
set -euo pipefail
cd "$(dirname "$0")/.."
SRC="$(pwd)"
DIR=/tmp/mimicpool_mutants
ALL=0
ONLY=""
while [ $# -gt 0 ]; do
  case "$1" in
    --all) ALL=1 ;;
    --only) ONLY="$2"; shift ;;
    --dir) DIR="$2"; shift ;;
    *) echo "mutation_check: unknown argument '$1' (expected --all, --only NAME, --dir DIR)" >&2; exit 2 ;;
  esac
  shift
done
JOBS="${JOBS:-$(nproc)}"
SLOW='EnvPool.RandomActionsNeverPutNaNInAnyBuffer|DistributedLearning.TwoRanksLearnAsOneProcessDoes|LearningSmoke\.'

# name | file | exact text | replacement. Each fault is a plausible one-line bug in code the published
# figures depend on.
MUTANTS=(
  "no-optimiser-step|trainer/torch/ppo.cc|      optimizer_.step();|      // optimizer_.step();"
  "mpjpe-from-global|envs/tasks/h2o_metrics.cc|    l += Norm3(p[3 * b] - p[r] - (q[3 * b] - q[r]),|    l += e; (void)Norm3(p[3 * b] - p[r] - (q[3 * b] - q[r]),"
  "key-body-reward-sign|envs/tasks/tracking/rewards.cc|  return std::exp(-in.p.key_body_scale * dp);|  return -std::exp(-in.p.key_body_scale * dp);"
  "rl-kl-without-kl|trainer/torch/runner_distill.cc|: l * kl;|: 0.0 * kl;"
  "resume-skips-rng|trainer/torch/runner_checkpoint.cc|    gen.set_state(get(local, \"generator\"));|    (void)get(local, \"generator\");"
)

echo "mutation_check: copying the source tree to $DIR/src"
mkdir -p "$DIR/src"
find "$DIR/src" -mindepth 1 -maxdepth 1 -exec rm -rf {} +
git ls-files -co --exclude-standard -z | tar --null -T - -cf - | tar -xf - -C "$DIR/src"
cmake -S "$DIR/src" -B "$DIR/build" -DCMAKE_BUILD_TYPE=Release > "$DIR/cmake.log"
echo "mutation_check: building the unmutated copy (the first build takes as long as scripts/build.sh)"
cmake --build "$DIR/build" -j "$JOBS" > "$DIR/build.log" 2>&1 || { echo "mutation_check: the unmutated copy does not build (see $DIR/build.log)" >&2; exit 1; }

failed_to_catch=0
summary=""
for entry in "${MUTANTS[@]}"; do
  IFS='|' read -r name file text replacement <<< "$entry"
  if [ -n "$ONLY" ] && [ "$ONLY" != "$name" ]; then continue; fi
  target="$DIR/src/$file"
  cp "$target" "$target.orig"
  # Exact, single-occurrence replacement (a fault that no longer applies is reported, not skipped silently).
  if ! python3 - "$target" "$text" "$replacement" <<'EOF'
import sys
path, old, new = sys.argv[1:4]
s = open(path).read()
if s.count(old) != 1:
    sys.exit(f"{path}: expected exactly one '{old}', found {s.count(old)}")
open(path, "w").write(s.replace(old, new))
EOF
  then
    echo "mutation_check: $name: the fault no longer applies to $file (update this script)" >&2
    mv "$target.orig" "$target"
    exit 1
  fi
  echo "mutation_check: $name: $file: '$text' -> '$replacement'; building"
  log="$DIR/$name.log"
  if ! cmake --build "$DIR/build" -j "$JOBS" > "$log" 2>&1; then
    echo "mutation_check: $name does not compile (see $log)" >&2
    mv "$target.orig" "$target"
    exit 1
  fi
  exclude=()
  [ "$ALL" = 1 ] || exclude=(-E "$SLOW")
  start=$(date +%s)
  (cd "$DIR/build" && ctest -j "$JOBS" --timeout 900 "${exclude[@]}" >> "$log" 2>&1) || true
  caught=$(grep -E '^\s+[0-9]+ - .* \((Failed|Timeout|SEGFAULT|Subprocess aborted|Exception)\)' "$log" | sed -E 's/^\s+[0-9]+ - ([^ ]+) .*/\1/' | sort -u | tr '\n' ' ')
  n=$(echo "$caught" | wc -w)
  secs=$(( $(date +%s) - start ))
  if [ "$n" -eq 0 ]; then
    line="$name: NOT CAUGHT (${secs} s of tests)"
    failed_to_catch=1
  else
    line="$name: caught by $n test(s) in ${secs} s: $caught"
  fi
  echo "mutation_check: $line"
  summary+="$line"$'\n'
  mv "$target.orig" "$target"
  touch "$target"
done
# Leave the copy built as it was.
cmake --build "$DIR/build" -j "$JOBS" > "$DIR/build.log" 2>&1 || true
echo
echo "mutation check summary ($( [ "$ALL" = 1 ] && echo "every test" || echo "every test but the three long learning runs" )):"
printf "%s" "$summary"
exit $failed_to_catch
