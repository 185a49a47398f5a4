#!/usr/bin/env bash
# Crash consistency under kill -9 (docs/reliability.md). Usage: kill9.sh MIMICPOOL_BINARY [KILLS]
# Kills `motion synth`, `motion import`, `train` (checkpointing every iteration, and its --resume) and `clean`
# (journal, resumed by rerunning) at random moments, KILLS times in all (default 50), and after every kill
# checks that each promised file is either the previous complete version or the new complete version (byte
# for byte, and loadable), never a partial one. The killed train run is resumed after every kill (and killed
# again), then finished: its metrics.csv must equal an uninterrupted run's and its checkpoint export; the killed clean
# job is rerun until done: its output must equal an uninterrupted job's. At the end no temporary file
# (*.tmp.<pid>) is left. Deterministic for a seed ($KILL9_SEED, default 1); prints what it did.
set -euo pipefail
BIN="${1:?usage: kill9.sh MIMICPOOL_BINARY [KILLS]}"
KILLS="${2:-50}"
RANDOM="${KILL9_SEED:-1}"
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
W="$(mktemp -d /tmp/mimicpool_kill9.XXXXXX)"
trap 'rm -rf "$W"' EXIT
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
fail() { echo "kill9: FAILED: $*" >&2; exit 1; }
kills=0

# Runs "$@" in the background, kills it with SIGKILL after a random delay in [0, max_ms) (or lets it finish
# first), waits for it. Sets `killed` to 1 when the signal landed while it ran.
run_and_kill() {
  local max_ms=$1; shift
  "$@" > "$W/last.log" 2>&1 &
  local pid=$!
  local ms=$((RANDOM % max_ms))
  ms_slept=$ms
  sleep "$(printf '%d.%03d' $((ms / 1000)) $((ms % 1000)))"
  killed=0
  if kill -9 "$pid" 2> /dev/null; then killed=1; kills=$((kills + 1)); fi
  wait "$pid" 2> /dev/null || true
}

# Milliseconds a command takes to finish (the range kill moments are drawn from).
duration_ms() {
  local t0; t0=$(date +%s%N)
  "$@" > "$W/last.log" 2>&1 || { cat "$W/last.log" >&2; fail "reference run of '$*' failed"; }
  echo $(( ($(date +%s%N) - t0) / 1000000 + 1 ))
}

# --- motion synth: two complete versions A and B of one file, rewritten alternately, killed at random.
SYNTH=(motion synth --clips-per-kind 1 --infeasible-per-kind 0 --kinds stand wave squat walk_forward)
ms=$(duration_ms "$BIN" -j1 "${SYNTH[@]}" --seed 1 --out "$W/synth_A.h5")
"$BIN" -j1 "${SYNTH[@]}" --seed 2 --out "$W/synth_B.h5" > /dev/null 2>&1
cp "$W/synth_A.h5" "$W/synth.h5"
current=A
for i in $(seq 1 12); do
  [ $current = A ] && target=B seed=2 || { target=A; seed=1; }
  run_and_kill $((ms * 12 / 10)) "$BIN" -j1 "${SYNTH[@]}" --seed $seed --out "$W/synth.h5"
  if cmp -s "$W/synth.h5" "$W/synth_$target.h5"; then current=$target
  elif ! cmp -s "$W/synth.h5" "$W/synth_$current.h5"; then fail "synth.h5 after a kill is neither version"; fi
  "$BIN" -j1 motion info "$W/synth.h5" > /dev/null 2>&1 || fail "synth.h5 after a kill does not load"
done
# A complete run after the kills: it succeeds, and it removes what the killed ones left.
"$BIN" -j1 "${SYNTH[@]}" --seed 1 --out "$W/synth.h5" > /dev/null 2>&1 || fail "synth after the kills failed"
cmp -s "$W/synth.h5" "$W/synth_A.h5" || fail "synth.h5 after the kills and a complete run differs"
echo "kill9: motion synth: $kills kills so far (a complete run takes ${ms} ms)"

# --- motion import: a folder of CSVs into one dataset, alternating between two folders.
mkdir -p "$W/csv_A" "$W/csv_B"
for n in 1 2 3; do cp "$ROOT/tests/fuzz/corpus/g1_csv/three_frames.csv" "$W/csv_A/clip$n.csv"; done
for n in 1 2 3 4 5 6; do cp "$ROOT/tests/fuzz/corpus/g1_csv/three_frames.csv" "$W/csv_B/clip$n.csv"; done
ms=$(duration_ms "$BIN" -j1 motion import "$W/csv_A" --fps 30 --out "$W/import_A.h5")
"$BIN" -j1 motion import "$W/csv_B" --fps 30 --out "$W/import_B.h5" > /dev/null 2>&1
cp "$W/import_A.h5" "$W/import.h5"
current=A
for i in $(seq 1 8); do
  [ $current = A ] && target=B || target=A
  run_and_kill $((ms * 15 / 10 + 5)) "$BIN" -j1 motion import "$W/csv_$target" --fps 30 --out "$W/import.h5"
  if cmp -s "$W/import.h5" "$W/import_$target.h5"; then current=$target
  elif ! cmp -s "$W/import.h5" "$W/import_$current.h5"; then fail "import.h5 after a kill is neither version"; fi
done
"$BIN" -j1 motion import "$W/csv_A" --fps 30 --out "$W/import.h5" > /dev/null 2>&1 || fail "import after the kills failed"
cmp -s "$W/import.h5" "$W/import_A.h5" || fail "import.h5 after the kills and a complete run differs"
echo "kill9: motion import: $kills kills so far"

# --- train: checkpoint every iteration; killed, resumed, killed again..., then finished; compared with an
# uninterrupted run (exact resume).
TRAIN=(train --config "$ROOT/tests/testdata/teacher_smoke.toml" --runs-root "$W/runs"
       ppo.num_envs=8 ppo.steps_per_env=8 run.iterations=12 run.checkpoint_every=1 run.deterministic=true
       "motion.datasets=[\"$W/synth_A.h5\"]")
ms=$(duration_ms "$BIN" -j1 "${TRAIN[@]}" --run ref)
train_kills=0
# Each chain starts a fresh run and resumes it after every kill until it finishes; chains go on until 12 kills
# have landed. Kill moments are drawn from the first 90% of a fresh run's time.
for i in $(seq 1 60); do
  if [ -f "$W/runs/killed/checkpoint.pt" ] && ! grep -q "^12," "$W/runs/killed/metrics.csv"; then
    run_and_kill $((ms * 9 / 10)) "$BIN" -j1 train --resume "$W/runs/killed"
  else
    [ $train_kills -ge 12 ] && [ -f "$W/runs/killed/checkpoint.pt" ] && break
    rm -rf "$W/runs/killed"
    run_and_kill $((ms * 9 / 10)) "$BIN" -j1 "${TRAIN[@]}" --run killed
  fi
  [ $killed = 1 ] && train_kills=$((train_kills + 1))
done
if ! grep -q "^12," "$W/runs/killed/metrics.csv" 2> /dev/null; then
  if [ -f "$W/runs/killed/checkpoint.pt" ]; then
    "$BIN" -j1 train --resume "$W/runs/killed" > "$W/last.log" 2>&1 || { cat "$W/last.log" >&2; fail "train --resume after $train_kills kills failed"; }
  else  # the last chain was killed before its first checkpoint: nothing to resume, so run it whole
    rm -rf "$W/runs/killed"
    "$BIN" -j1 "${TRAIN[@]}" --run killed > "$W/last.log" 2>&1 || { cat "$W/last.log" >&2; fail "train after $train_kills kills failed"; }
  fi
fi
# Every column but the timing ones (3-5: samples_per_s, collect_s, learn_s).
untimed() { cut -d, -f1-2,6- "$1"; }
cmp -s <(untimed "$W/runs/ref/metrics.csv") <(untimed "$W/runs/killed/metrics.csv") ||
  { diff <(untimed "$W/runs/ref/metrics.csv") <(untimed "$W/runs/killed/metrics.csv") | head -5 >&2
    fail "metrics.csv of the killed-and-resumed run differs from the uninterrupted run's"; }
"$BIN" -j1 export "$W/runs/killed" > "$W/last.log" 2>&1 || { cat "$W/last.log" >&2; fail "the final checkpoint of the killed run does not export"; }
echo "kill9: train: $train_kills kills of train/--resume, resumed to the end: metrics.csv equals the uninterrupted run's (losses, rewards, KL of every iteration), its checkpoint exports"

# --- clean: the journal makes a rerun continue; killed until done, then compared with an uninterrupted job.
CLEAN=(clean --policy "$W/runs/ref" --motions "$W/synth_A.h5" --envs 2)
ms=$(duration_ms "$BIN" -j1 "${CLEAN[@]}" --out "$W/clean_ref.h5")
for i in $(seq 1 40); do
  [ $kills -ge "$KILLS" ] && [ -f "$W/clean_killed.h5" ] && break
  run_and_kill $((ms * 12 / 10)) "$BIN" -j1 "${CLEAN[@]}" --out "$W/clean_killed.h5"
  [ $killed = 0 ] && [ -f "$W/clean_killed.h5" ] && [ $kills -ge "$KILLS" ] && break
done
if [ $killed = 1 ] || [ ! -f "$W/clean_killed.h5" ]; then
  "$BIN" -j1 "${CLEAN[@]}" --out "$W/clean_killed.h5" > "$W/last.log" 2>&1 || { cat "$W/last.log" >&2; fail "clean rerun after kills failed"; }
fi
cmp -s "$W/clean_ref.h5" "$W/clean_killed.h5" || fail "clean output after kills differs from the uninterrupted job's"
cmp -s "$W/clean_ref_report/report.csv" "$W/clean_killed_report/report.csv" || fail "clean report after kills differs"
echo "kill9: clean: done after kills, output and report equal the uninterrupted job's"

stray=$(find "$W" -name '*.tmp.*' | wc -l)
[ "$stray" -eq 0 ] || { find "$W" -name '*.tmp.*' >&2; fail "$stray temporary files left behind"; }
[ $kills -ge "$KILLS" ] || fail "only $kills kills landed (wanted $KILLS): the commands finished before the signal"
echo "kill9: $kills kills survived, every file old-or-new, no temporary file left"
