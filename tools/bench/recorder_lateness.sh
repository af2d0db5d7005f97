#!/usr/bin/env bash
# The servo's wake-up lateness with and without `cellctl record` at full rate beside it
# (issue 10). Runs the cell in real time over shared memory (`dqcell up --sim`, the servo on its
# own periodic loop) for SECONDS, alternately alone and with a recorder of every topic, ROUNDS
# times each, and prints the servo's p50 / p99 / max lateness and overruns of each run (from its
# published cycle statistics, `cellctl stats --json`), side by side.
#
#   tools/bench/recorder_lateness.sh [SECONDS] [ROUNDS]      (release builds are made first)
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_PER_RUN=${1:-20}
ROUNDS=${2:-2}
cargo build --release -q -p cell --bin dqcell -p cellctl
BIN=${CARGO_TARGET_DIR:-target}/release
OUT=$(mktemp -d)
run() { # $1 = alone | recorded, $2 = round
  local name="bench-$1-$2-$$"
  "$BIN/dqcell" up --sim --cell "$name" > "$OUT/$name.up" 2>&1 &
  local up=$!
  for _ in $(seq 1 300); do
    "$BIN/cellctl" status --cell "$name" 2>/dev/null | grep -q running && break
    sleep 0.1
  done
  local rec=""
  if [ "$1" = recorded ]; then
    ${RECORDER_WRAPPER:-} "$BIN/cellctl" record --cell "$name" -o "$OUT/$name.mcap" --for "$((SECONDS_PER_RUN + 5))s" \
      > "$OUT/$name.rec" 2>&1 &
    rec=$!
  fi
  sleep 1
  local before after
  before=$("$BIN/cellctl" stats --json --cell "$name")
  sleep "$SECONDS_PER_RUN"
  after=$("$BIN/cellctl" stats --json --cell "$name")
  [ -n "$rec" ] && kill -INT "$rec" 2>/dev/null && wait "$rec" || true
  kill -INT "$up"; wait "$up" || true
  python3 - "$1" "$before" "$after" <<'PY'
import json, sys
kind, a, b = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
s = b["servo"]
print(f"{kind:9} cycles {s['cycles']:8d}  overruns {s['overruns']:5d}  lateness "
      f"p50 {s['lateness_p50_ns']/1e3:7.1f} us  p99 {s['lateness_p99_ns']/1e3:8.1f} us  "
      f"max {s['lateness_max_ns']/1e3:9.1f} us")
PY
}
for r in $(seq 1 "$ROUNDS"); do
  run alone "$r"
  run recorded "$r"
done
echo "(recordings and logs in $OUT)"
