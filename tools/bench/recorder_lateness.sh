#!/usr/bin/env bash
# The servo's wake-up lateness with and without `cellctl record` at full rate beside it
# (issue 10). Runs the cell in real time over shared memory (`dqcell up --sim`, the servo on its
# own periodic loop) for SECONDS, alternately alone and with a recorder of every topic, ROUNDS
# times each, and prints the servo's p50 / p99 / max lateness and overruns of each run (from its
# published cycle statistics, `cellctl stats --json`), side by side.
#
#   tools/bench/recorder_lateness.sh [SECONDS] [ROUNDS]      (release builds are made first)
#
# SERVO_CPU=N puts the servo on CPU N (`servo.rt.cpu`), the admittance on another
# (`admittance.rt.cpu`), and the recorder and the stats readers on the CPUs but N (`taskset`):
# the production layout, where a client reaches the servo only through shared memory, caches
# and the kernel. RECORDER_WRAPPER is put before the recorder's command (e.g. "chrt --idle 0");
# KEEP_RECORDINGS=1 keeps the MCAP files (about 2.5 MB a second). Within one run, with less
# noise: tools/bench/recorder_toggle.py.
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_PER_RUN=${1:-20}
ROUNDS=${2:-2}
cargo build --release -q -p cell -p cellctl --bin dqcell --bin cellctl
BIN=${CARGO_TARGET_DIR:-target}/release
OUT=$(mktemp -d)
CONFIG=config/cell.toml
PIN=()
if [ -n "${SERVO_CPU:-}" ]; then
  OTHERS=$(python3 -c "import os; print(','.join(str(c) for c in sorted(os.sched_getaffinity(0)) if c != $SERVO_CPU))")
  [ -n "$OTHERS" ] || { echo "SERVO_CPU=$SERVO_CPU leaves no CPU for the rest" >&2; exit 2; }
  PIN=(taskset -c "$OTHERS")
  CONFIG="$OUT/cell.toml"
  sed -e "s|^\[servo.rt\]$|[servo.rt]\ncpu = $SERVO_CPU|" \
      -e "s|^\[admittance.rt\]$|[admittance.rt]\ncpu = ${OTHERS%%,*}|" \
      -e "s|\"robots/|\"$PWD/config/robots/|" -e "s|\"wrench/|\"$PWD/config/wrench/|" \
      config/cell.toml > "$CONFIG"
  echo "servo on CPU $SERVO_CPU, the admittance on CPU ${OTHERS%%,*}, the recorder on CPU(s) $OTHERS"
fi
run() { # $1 = alone | recorded, $2 = round
  local name="bench-$1-$2-$$"
  "$BIN/dqcell" up --sim --config "$CONFIG" --cell "$name" > "$OUT/$name.up" 2>&1 &
  local up=$!
  for _ in $(seq 1 300); do
    "$BIN/cellctl" status --cell "$name" 2>/dev/null | grep -q running && break
    sleep 0.1
  done
  local rec=""
  if [ "$1" = recorded ]; then
    "${PIN[@]}" ${RECORDER_WRAPPER:-} "$BIN/cellctl" record --cell "$name" -o "$OUT/$name.mcap" --for "$((SECONDS_PER_RUN + 5))s" \
      > "$OUT/$name.rec" 2>&1 &
    rec=$!
  fi
  sleep 1
  local before after
  before=$("${PIN[@]}" "$BIN/cellctl" stats --json --cell "$name")
  sleep "$SECONDS_PER_RUN"
  after=$("${PIN[@]}" "$BIN/cellctl" stats --json --cell "$name")
  [ -n "$rec" ] && kill -INT "$rec" 2>/dev/null && wait "$rec" || true
  kill -INT "$up"; wait "$up" || true
  [ -n "${KEEP_RECORDINGS:-}" ] || rm -f "$OUT/$name.mcap"
  python3 - "$1" "$before" "$after" "$OUT/results.tsv" <<'PY'
import json, sys
kind, a, b = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
s = b["servo"]
with open(sys.argv[4], "a") as f:
    f.write(f"{kind}\t{s['lateness_p99_ns']}\t{s['lateness_p50_ns']}\t{s['overruns']}\n")
print(f"{kind:9} cycles {s['cycles']:8d}  overruns {s['overruns']:5d}  lateness "
      f"p50 {s['lateness_p50_ns']/1e3:7.1f} us  p99 {s['lateness_p99_ns']/1e3:8.1f} us  "
      f"max {s['lateness_max_ns']/1e3:9.1f} us")
PY
}
for r in $(seq 1 "$ROUNDS"); do
  run alone "$r"
  run recorded "$r"
done
# Summary: medians of the p99s, and the median of the paired ratios (recorded / alone, each
# round's runs back to back) with a 95 % bootstrap interval (2000 resamples of the rounds).
python3 - "$OUT/results.tsv" <<'PY'
import random, statistics, sys
rows = [l.split("\t") for l in open(sys.argv[1]).read().split("\n") if l]
alone = [int(r[1]) / 1e3 for r in rows if r[0] == "alone"]
rec = [int(r[1]) / 1e3 for r in rows if r[0] == "recorded"]
n = min(len(alone), len(rec))
ratios = [rec[i] / alone[i] for i in range(n)]
print(f"p99 median: alone {statistics.median(alone):.1f} us, recorded {statistics.median(rec):.1f} us "
      f"({n} rounds)")
rng = random.Random(1)
boot = sorted(statistics.median(rng.choices(ratios, k=n)) for _ in range(2000))
print(f"paired ratio recorded/alone: median {statistics.median(ratios):.3f}, 95 % interval "
      f"[{boot[50]:.3f}, {boot[1949]:.3f}]")
PY
echo "(recordings and logs in $OUT)"
