#!/usr/bin/env bash
# A teleoperation session, not a clip: a dataset's takes played back to back as one stream (blends of BLEND s
# between them) through `mimicpool stream` and `mimicpool serve` over a Redis server of its own on loopback, in
# real time, as TWIST's high level and low level run. Reports the falls (per 10 minutes) and the body error over
# the session (serve's summary), and plots it.
#   scripts/teleop_session.sh STUDENT_POLICY.pt DATASET.h5 [SPLIT]      (SPLIT: default test)
# Settings: OUT (folder, default runs/teleop_<policy's folder>), BLEND (0.3 s), FORMAT (twist|twist2|...),
# PORT (Redis, default 6391), ROBOT (a robot config for serve: sim2sim), SERVE_ARGS (more serve options).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ] || [ $# -gt 3 ]; then
  echo "usage: $0 STUDENT_POLICY.pt DATASET.h5 [SPLIT]" >&2
  exit 2
fi
POLICY="$1"
DATA="$2"
SPLIT="${3:-test}"
BIN=./build/trainer/mimicpool
OUT="${OUT:-runs/teleop_$(basename "$(dirname "$POLICY")")}"
BLEND="${BLEND:-0.3}"
FORMAT="${FORMAT:-twist}"
PORT="${PORT:-6391}"
WIRE=twist
[ "$FORMAT" = twist2 ] && WIRE=twist2
ROBOT_ARGS=()
[ -n "${ROBOT:-}" ] && ROBOT_ARGS=(--robot "$ROBOT")
for f in "$POLICY" "$DATA"; do [ -f "$f" ] || { echo "$0: $f: no such file" >&2; exit 2; }; done
command -v redis-server > /dev/null || { echo "$0: redis-server is missing (bash scripts/install_deps.sh)" >&2; exit 2; }
mkdir -p "$OUT"
ABS_OUT="$(cd "$OUT" && pwd)"

"$BIN" motion concat "$DATA" --split "$SPLIT" --blend "$BLEND" --name session --out "$OUT/session.h5"
SECONDS_LONG=$("$BIN" motion info "$OUT/session.h5" | awk '$1 == "session" {print $4}')

redis-server --port "$PORT" --bind 127.0.0.1 --save '' --appendonly no --daemonize yes \
  --pidfile "$ABS_OUT/redis.pid" --logfile "$ABS_OUT/redis.log" --dir "$ABS_OUT"
# On exit the server is shut down and waited for (redis-cli returns once it has gone).
trap 'redis-cli -p "$PORT" shutdown nosave > /dev/null 2>&1 || kill "$(cat "$ABS_OUT/redis.pid" 2> /dev/null)" 2> /dev/null || true' EXIT
for _ in $(seq 50); do redis-cli -p "$PORT" ping > /dev/null 2>&1 && break; sleep 0.1; done

# serve waits in the default pose until the stream starts (2 s later) and runs 3 s past its end.
DURATION=$(awk -v s="$SECONDS_LONG" 'BEGIN {print s + 5}')
echo "session: $SECONDS_LONG s of $SPLIT takes from $DATA, $POLICY serving ($FORMAT), Redis on port $PORT"
"$BIN" serve --policy "$POLICY" "${ROBOT_ARGS[@]}" --redis "127.0.0.1:$PORT" --wire "$WIRE" --duration "$DURATION" \
  --stand-up --trace "$OUT/trace.csv" --summary "$OUT/summary.json" ${SERVE_ARGS:-} > "$OUT/serve.log" 2>&1 &
SERVE_PID=$!
"$BIN" stream --motions "$OUT/session.h5" --clip session --redis "127.0.0.1:$PORT" --format "$FORMAT" --delay 2 \
  > "$OUT/stream.log" 2>&1
wait "$SERVE_PID" || { echo "$0: serve failed (see $OUT/serve.log)" >&2; tail -n 5 "$OUT/serve.log" >&2; exit 1; }
tail -n 1 "$OUT/stream.log"
tail -n 1 "$OUT/serve.log"
/usr/bin/python3 scripts/plot_session.py "$OUT/trace.csv" "$OUT/summary.json" "$OUT/session.png"
echo "wrote $OUT/summary.json, $OUT/trace.csv and $OUT/session.png"
