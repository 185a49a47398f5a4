#!/usr/bin/env bash
# A folder of motion capture to one teacher and one deployable student, judged on held-out takes:
#   scripts/run_mocap.sh BVH_FOLDER SKELETON_MAP
# e.g. scripts/run_mocap.sh ../shared/reference/motions/bandai2_420 configs/retarget/bandai.toml
#
# 1. retarget the folder into one dataset, the test takes marked (TEST_LIST, TEST_PATTERN, or by default the
#    highest take number of each name: "walk_normal_006" of walk_normal_001..006);
# 2. the imitator: the teacher's config on the whole training split for IMITATOR_MINUTES (also the "without
#    clean" teacher), then `clean --split train` with it (H2O's filter);
# 3. the teacher: the imitator's networks trained on what clean kept, for TEACHER_MINUTES in all (the
#    imitator's minutes included: 1 h + 1 h by default); 4. the student from it (STUDENT_MINUTES, by
#    STUDENT_METHOD: dagger by default, the better of the two on the Bandai takes; rlkl is TWIST's RL + KL);
# 5. export both, eval both on the test split (DR off and on; the student also on REFERENCE_ROBOT), and print
#    the per-content tables (GROUP: a regex whose first group is a clip's content).
# Every step is skipped when its output exists and every training resumes where it stopped (the budgets count
# over resumes): run it again after an interruption, or in the next session.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -ne 2 ]; then
  echo "usage: $0 BVH_FOLDER SKELETON_MAP (e.g. configs/retarget/bandai.toml)" >&2
  exit 2
fi
BVH="$1"
SKELETON="$2"
[ -d "$BVH" ] || { echo "$0: $BVH: not a folder" >&2; exit 2; }
[ -f "$SKELETON" ] || { echo "$0: $SKELETON: no such skeleton map" >&2; exit 2; }
WORK="${WORK:-runs/mocap}"
PROCESSES="${PROCESSES:-2}"
ENVS=$((256 / PROCESSES))     # per process: 256 envs in all, as the main job
SEED="${SEED:-1}"
IMITATOR_MINUTES="${IMITATOR_MINUTES:-60}"
TEACHER_MINUTES="${TEACHER_MINUTES:-120}"
STUDENT_MINUTES="${STUDENT_MINUTES:-60}"
# docs/experiments/notebook.md, "DAgger against RL + KL for this teacher": 87.1% against 75.7% held out at 60 min.
STUDENT_METHOD="${STUDENT_METHOD:-dagger}"
REFERENCE_ROBOT="${REFERENCE_ROBOT:-configs/robots/g1_reference.toml}"
GROUP="${GROUP:-^dataset-[0-9]+_([a-z-]+)_}"
BIN=./build/trainer/mimicpool
[ -x "$BIN" ] || bash scripts/build.sh mimicpool
mkdir -p "$WORK/data"
ABS_WORK="$(cd "$WORK" && pwd)"
DATA="$WORK/data/all.h5"
CLEAN="$WORK/data/train_clean.h5"

step() { printf '\n== %s (%s)\n' "$1" "$(date +%H:%M:%S)"; }

step "1. retarget $BVH"
if [ ! -f "$DATA" ]; then
  SPLIT_ARGS=()
  if [ -n "${TEST_LIST:-}" ]; then
    SPLIT_ARGS=(--test-list "$TEST_LIST")
  elif [ -n "${TEST_PATTERN:-}" ]; then
    SPLIT_ARGS=(--test "$TEST_PATTERN")
  else
    # The highest take of each name (NAME_NNN): the held-out convention of ../shared/reference/motions/bandai2_420.
    find "$BVH" -name '*.bvh' -printf '%f\n' | sed 's/\.bvh$//' | sort |
      awk '{p = $0; if (!sub(/_[0-9]+$/, "", p)) next; last[p] = $0} END {for (p in last) print last[p]}' |
      sort > "$WORK/data/test_list.txt"
    [ -s "$WORK/data/test_list.txt" ] || { echo "$0: no file name ends in _NNN: give TEST_LIST or TEST_PATTERN" >&2; exit 2; }
    SPLIT_ARGS=(--test-list "$WORK/data/test_list.txt")
  fi
  # A file that cannot be retargeted is named and the rest go on (exit 1 after writing the others).
  "$BIN" motion retarget --skeleton "$SKELETON" "$BVH" "${SPLIT_ARGS[@]}" --out "$DATA" \
    > "$WORK/data/retarget.txt" || echo "warning: some files failed (see above and $WORK/data/retarget.txt)" >&2
  tail -n 12 "$WORK/data/retarget.txt"
fi
"$BIN" motion check "$DATA" > "$WORK/data/check.txt" || true
sed -n '/^total:/,/^[^ c]/p' "$WORK/data/check.txt" | head -n 12

# train|distill NAME CONFIG MINUTES DATASET [extra args]: a new run, or the resume of an unfinished one.
train() {
  local cmd="$1" name="$2" config="$3" minutes="$4" dataset="$5"
  shift 5
  local run="$ABS_WORK/$name"
  if [ -f "$run/checkpoint.pt" ]; then
    "$BIN" "$cmd" --processes "$PROCESSES" --resume "$run" run.max_minutes="$minutes"
  else
    "$BIN" "$cmd" --processes "$PROCESSES" --config "$config" --run "$run" "$@" ppo.num_envs="$ENVS" \
      run.seed="$SEED" run.max_minutes="$minutes" "motion.datasets=[\"$dataset\"]" 'motion.splits=["train"]'
  fi
  "$BIN" export "$run"
}

step "2. the imitator (${IMITATOR_MINUTES} min) and clean --split train"
train train imitator configs/tasks/teacher_mocap.toml "$IMITATOR_MINUTES" "$DATA" > "$WORK/imitator.log"
tail -n 2 "$WORK/imitator.log"
if [ ! -f "$CLEAN" ]; then
  "$BIN" clean --motions "$DATA" --split train --policy "$WORK/imitator" --out "$CLEAN" --report "$WORK/clean_report"
fi

step "3. the teacher on the cleaned training split ($((TEACHER_MINUTES - IMITATOR_MINUTES)) of its ${TEACHER_MINUTES} min)"
[ "$TEACHER_MINUTES" -gt "$IMITATOR_MINUTES" ] || { echo "$0: TEACHER_MINUTES must exceed IMITATOR_MINUTES" >&2; exit 2; }
train train teacher configs/tasks/teacher_mocap.toml $((TEACHER_MINUTES - IMITATOR_MINUTES)) "$CLEAN" \
  "run.init_from=\"$ABS_WORK/imitator\"" > "$WORK/teacher.log"
tail -n 2 "$WORK/teacher.log"

step "4. the student, ${STUDENT_METHOD} (${STUDENT_MINUTES} min)"
train distill student configs/tasks/student_mocap.toml "$STUDENT_MINUTES" "$CLEAN" \
  --teacher "$ABS_WORK/teacher" --method "$STUDENT_METHOD" > "$WORK/student.log"
tail -n 2 "$WORK/student.log"

step "5. eval on the test split"
evaluate() {  # NAME OUT [eval args]
  local name="$1" out="$2"
  shift 2
  mkdir -p "$WORK/eval/$out"
  "$BIN" eval --policy "$WORK/$name/policy.pt" --motions "$DATA" --split test --out "$WORK/eval/$out" --label "$out" "$@"
}
evaluate imitator imitator
evaluate teacher teacher
evaluate teacher teacher_dr --dr on
evaluate student student
evaluate student student_dr --dr on
evaluate student student_reference_robot --robot "$REFERENCE_ROBOT"
/usr/bin/python3 scripts/mocap_tables.py --group "$GROUP" --clean "$WORK/clean_report/report.csv" \
  "$WORK"/eval/{imitator,teacher,teacher_dr,student,student_dr,student_reference_robot}/eval.csv
