#!/usr/bin/env bash
# The servo's FRI answer latency (fri_answer) between two cyclictest runs in the same minutes,
# for docs/performance.md: cyclictest at SCHED_FIFO 80 (the servo's priority) for SECONDS, then
# fri_answer with the given arguments, then cyclictest again.
#
#   tools/bench/fri_answer_vs_cyclictest.sh [SECONDS] [-- FRI_ANSWER_ARGS...]
#   tools/bench/fri_answer_vs_cyclictest.sh 20 -- --cycles 30000 --servo-cpu 1 --others-cpu 0 --cabinet-cpu 0
#
# Needs cyclictest (Debian: apt-get install rt-tests), root (SCHED_FIFO, mlockall) and the
# release binaries (cargo build --release -p cell --bin dqcell --bin fri_answer); BIN=DIR runs
# the binaries of another build (the probe build of tools/bench/servo_probes.patch). Writes
# into OUT (default out/fri_answer): ct_before.hist, ct_after.hist, fri_answer.txt, fri_answer.err.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=20
if [[ $# -gt 0 && $1 != "--" ]]; then
    seconds=$1
    shift
fi
if [[ $# -gt 0 && $1 == "--" ]]; then
    shift
fi
if ! [[ $seconds =~ ^[0-9]+$ ]] || ((seconds < 1)); then
    echo "fri_answer_vs_cyclictest.sh: SECONDS must be a whole number >= 1, not \"$seconds\"" >&2
    exit 2
fi
bin=${BIN:-target/release}
out=${OUT:-out/fri_answer}
for b in "$bin/fri_answer" "$bin/dqcell"; do
    if [[ ! -x $b ]]; then
        echo "fri_answer_vs_cyclictest.sh: $b not found: cargo build --release -p cell --bin dqcell --bin fri_answer" >&2
        exit 2
    fi
done
if ! command -v cyclictest >/dev/null; then
    echo "fri_answer_vs_cyclictest.sh: cyclictest not found (Debian: apt-get install rt-tests)" >&2
    exit 2
fi
mkdir -p "$out"
ct() {
    cyclictest --mlockall --priority=80 --interval=1000 --duration="$seconds" \
        --histogram=20000 --histfile="$out/$1.hist" --quiet >/dev/null
    printf 'cyclictest %-10s SCHED_FIFO 80, 1 kHz, %ss: ' "$1" "$seconds"
    python3 tools/bench/cyclictest_percentiles.py "$out/$1.hist"
}
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
ct ct_before
"$bin/fri_answer" "$@" >"$out/fri_answer.txt" 2>"$out/fri_answer.err"
cat "$out/fri_answer.txt"
ct ct_after
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
