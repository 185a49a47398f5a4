#!/usr/bin/env bash
# Held-out learning curve of a run: every snapshot (run.snapshot_every) exported and evaluated on a split.
#   scripts/heldout_curve.sh RUN_DIR DATASET.h5 [SPLIT] [eval options, e.g. --dr on]
# Writes RUN_DIR/heldout_<SPLIT>.csv (iteration, training minutes, success, E_mpjpe, E_g-mpjpe); an evaluated
# snapshot is not evaluated again. Plot several runs: scripts/plot_heldout.py OUT.png RUN_DIR...
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ]; then
  echo "usage: $0 RUN_DIR DATASET.h5 [SPLIT] [eval options]" >&2
  exit 2
fi
RUN="$1"
DATA="$2"
SPLIT="${3:-test}"
shift $(($# < 3 ? $# : 3))
BIN=./build/trainer/mimicpool
ls "$RUN"/snapshots/iteration_*.pt > /dev/null 2>&1 || { echo "$0: $RUN has no snapshots (run.snapshot_every)" >&2; exit 2; }
for ckpt in $(ls "$RUN"/snapshots/iteration_*.pt | grep -v _policy | sort -t_ -k2 -n); do
  stem="${ckpt%.pt}"
  [ -f "${stem}_eval_${SPLIT}/eval.json" ] && continue
  "$BIN" export "$RUN" --checkpoint "$ckpt" > /dev/null
  mkdir -p "${stem}_eval_${SPLIT}"
  "$BIN" eval --policy "${stem}_policy.pt" --motions "$DATA" --split "$SPLIT" --out "${stem}_eval_${SPLIT}" \
    --label "$(basename "$stem")" "$@" | tail -n 1
done
/usr/bin/python3 - "$RUN" "$SPLIT" <<'PY'
import csv, glob, json, os, re, sys
run, split = sys.argv[1], sys.argv[2]
minutes = {}  # iteration -> training minutes (collect + update, from metrics.csv)
total = 0.0
with open(os.path.join(run, "metrics.csv")) as f:
    for row in csv.DictReader(f):
        total += float(row["collect_s"]) + float(row["learn_s"])
        minutes[int(row["iteration"])] = total / 60
rows = []
for path in glob.glob(os.path.join(run, "snapshots", f"iteration_*_eval_{split}", "eval.json")):
    it = int(re.search(r"iteration_(\d+)_eval", path).group(1))
    a = json.load(open(path))["all"]
    rows.append((it, minutes.get(it, float("nan")), a["success_rate"], a["e_mpjpe_mm"], a["e_g_mpjpe_mm"], a["clips"]))
out = os.path.join(run, f"heldout_{split}.csv")
with open(out, "w") as f:
    f.write("iteration,train_minutes,success_rate,e_mpjpe_mm,e_g_mpjpe_mm,clips\n")
    for r in sorted(rows):
        f.write("%d,%.2f,%.4f,%.2f,%.2f,%d\n" % r)
print(f"wrote {out}: {len(rows)} snapshots")
PY
