#!/usr/bin/env python3
"""The servo's wake-up lateness with and without `cellctl record` beside it, in one run.

Issue 10 asks that a recorder at full rate change the servo's p99 lateness by less than 10 %.
Between separate runs of the cell the p99 of this shared virtual machine spreads by a factor of
three (docs/performance.md), so this benchmark compares within one run: one cell (`dqcell up
--sim`, the servo on its own periodic loop) runs for the whole benchmark, a recorder of every
topic is started and stopped in alternating blocks (the order inside each pair of blocks drawn
at random), and the servo keeps every wake (`DQCELL_SERVO_TRACE`, written when it stops). Each
wake is assigned to the block its deadline fell in; the first second of each block is left out
on both sides (the recorder attaching and detaching is counted in neither). Slow changes of the
host's noise then fall on both conditions alike.

It prints the pooled p50 / p99 / p99.9 of each condition, the ratio of the p99s with a 95 %
bootstrap interval (2000 resamples of the pairs of blocks), and the p99 of `cyclictest` when it
runs beside (`--cyclictest`, as docs/performance.md reports it: the machine's own floor).

    tools/bench/recorder_toggle.py [--pairs 30] [--block 10] [--servo-cpu 1] [--json FILE]

With `--client gateway` (issue 17) the client toggled is the Zenoh gateway instead of the
recorder: each "on" block starts `dqcell gateway --config ...` (the same configuration with
`[gateway] enabled = true`, listening on a free loopback port; `--gateway-rate full`: the state
at the full rate) and one remote subscriber (`cellctl --remote tcp/127.0.0.1:PORT echo state`,
to /dev/null), and stops both at its end; the condition is labelled "gateway".

Release builds are made first (`cargo build --release`), in CARGO_TARGET_DIR or target/. Needs
numpy, and taskset (util-linux) with --servo-cpu.
"""

import argparse
import json
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gateway_cpu_latency import absolute_config, free_port, gateway_config

ROOT = Path(__file__).resolve().parents[2]


def monotonic_ns():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def wait_port(port, timeout):
    """Until something listens on 127.0.0.1:`port`, at most `timeout` s."""
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.1).close()
            return
        except OSError:
            time.sleep(0.02)


def pinned_config(out, servo_cpu):
    """config/cell.toml with the servo on `servo_cpu` and the admittance on another CPU, with
    absolute paths; returns (path, the CPUs left for the clients)."""
    others = sorted(c for c in os.sched_getaffinity(0) if c != servo_cpu)
    if not others:
        sys.exit(f"--servo-cpu {servo_cpu} leaves no CPU for the rest")
    text = (ROOT / "config/cell.toml").read_text()
    text = text.replace("[servo.rt]\n", f"[servo.rt]\ncpu = {servo_cpu}\n")
    text = text.replace("[admittance.rt]\n", f"[admittance.rt]\ncpu = {others[0]}\n")
    text = text.replace('"robots/', f'"{ROOT}/config/robots/')
    text = text.replace('"wrench/', f'"{ROOT}/config/wrench/')
    path = out / "cell.toml"
    path.write_text(text)
    return path, others


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=30, help="pairs of blocks (default 30)")
    ap.add_argument("--block", type=float, default=10.0, help="seconds per block (default 10)")
    ap.add_argument("--skip", type=float, default=1.0,
                    help="seconds left out at the start of each block (default 1)")
    ap.add_argument("--servo-cpu", type=int, default=None,
                    help="the servo's CPU; the admittance and the clients go on the others")
    ap.add_argument("--cyclictest", action="store_true",
                    help="run cyclictest (SCHED_FIFO 79, 1 kHz) beside, on the servo's CPU")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--client", choices=("recorder", "gateway"), default="recorder",
                    help="what is toggled: cellctl record (default), or dqcell gateway with a "
                         "remote subscriber")
    ap.add_argument("--gateway-rate", choices=("default", "full"), default="default",
                    help="with --client gateway: the state at 100 Hz (default) or in full")
    args = ap.parse_args()
    on = "recorded" if args.client == "recorder" else "gateway"
    if args.pairs < 2 or args.block <= args.skip:
        sys.exit("--pairs must be >= 2 and --block longer than --skip")

    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    # (`--bin` selects binaries across the packages given: both are named)
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "cell", "-p", "cellctl",
                    "--bin", "dqcell", "--bin", "cellctl"], cwd=ROOT, check=True)
    dqcell, cellctl = target / "release/dqcell", target / "release/cellctl"
    out = Path(tempfile.mkdtemp(prefix="recorder-toggle-"))
    config, client_cpus = ROOT / "config/cell.toml", None
    if args.servo_cpu is not None:
        config, client_cpus = pinned_config(out, args.servo_cpu)
        print(f"servo on CPU {args.servo_cpu}, admittance on CPU {client_cpus[0]}, "
              f"{args.client} on CPU(s) {','.join(map(str, client_cpus))}")
    gw_config, endpoint = out / "gateway.toml", None
    if args.client == "gateway":
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        gw_config.write_text(gateway_config(absolute_config(Path(config).read_text()), port,
                                            args.gateway_rate == "full"))

    def client(cmd, **kw):
        pre = ["taskset", "-c", ",".join(map(str, client_cpus))] if client_cpus else []
        return subprocess.Popen(pre + cmd, **kw)

    name = f"toggle-{os.getpid()}"
    trace = out / "servo_wakes.txt"
    env = dict(os.environ, DQCELL_SERVO_TRACE=str(trace))
    up = subprocess.Popen([str(dqcell), "up", "--sim", "--config", str(config), "--cell", name],
                          env=env, stdout=open(out / "up.log", "w"), stderr=subprocess.STDOUT)
    cyclic = None
    try:
        deadline = time.monotonic() + 60
        while True:
            st = subprocess.run([str(cellctl), "status", "--cell", name],
                                capture_output=True, text=True)
            if "running" in st.stdout.split("\n")[0]:
                break
            if time.monotonic() > deadline or up.poll() is not None:
                sys.exit(f"the cell did not start: see {out / 'up.log'}")
            time.sleep(0.1)
        if args.cyclictest:
            if shutil.which("cyclictest") is None:
                sys.exit("--cyclictest: cyclictest is not installed (Debian: rt-tests)")
            cpu = [f"--affinity={args.servo_cpu}"] if args.servo_cpu is not None else []
            cyclic = subprocess.Popen(
                ["cyclictest", "--priority=79", "--interval=1000", "--policy=fifo", "--quiet",
                 "--histogram=20000", "--mlockall"] + cpu,
                stdout=open(out / "cyclictest.txt", "w"), stderr=subprocess.STDOUT)
        time.sleep(2.0)
        blocks = []  # (kind, start_ns, end_ns)
        rng = random.Random(os.getpid())
        total = 2 * args.pairs * args.block
        t_start = time.monotonic()
        for i in range(args.pairs):
            order = [on, "alone"] if rng.random() < 0.5 else ["alone", on]
            for kind in order:
                t0 = monotonic_ns()
                if kind == "gateway":
                    gw = client([str(dqcell), "gateway", "--config", str(gw_config),
                                 "--cell", name],
                                stdout=subprocess.DEVNULL, stderr=open(out / "gw.log", "a"))
                    # the remote subscriber once the gateway listens (and has its token)
                    wait_port(port, 10.0)
                    time.sleep(0.2)
                    sub = client([str(cellctl), "--remote", endpoint, "echo", "state",
                                  "--cell", name],
                                 stdout=subprocess.DEVNULL, stderr=open(out / "sub.log", "a"))
                    time.sleep(args.block)
                    for p in (sub, gw):
                        p.send_signal(signal.SIGINT)
                    for p in (sub, gw):
                        try:
                            p.wait(timeout=10)
                        except subprocess.TimeoutExpired:
                            p.kill()
                            p.wait()
                elif kind == "recorded":
                    rec = client([str(cellctl), "record", "--cell", name, "-o",
                                  str(out / "rec.mcap"), "--for", f"{args.block}s"],
                                 stdout=subprocess.DEVNULL, stderr=open(out / "rec.log", "a"))
                    rec.wait()
                else:
                    time.sleep(args.block)
                blocks.append((kind, t0, monotonic_ns()))
                (out / "rec.mcap").unlink(missing_ok=True)
            done = time.monotonic() - t_start
            print(f"pair {i + 1}/{args.pairs}: {done:.0f} of about {total:.0f} s", flush=True)
    finally:
        if cyclic is not None:
            cyclic.send_signal(signal.SIGINT)
            cyclic.wait()
        up.send_signal(signal.SIGINT)
        up.wait()

    if not trace.exists():
        sys.exit(f"the servo wrote no trace {trace}: see {out / 'up.log'}")
    wakes = []
    for line in trace.read_text().split("\n"):
        if line and not line.startswith("#"):
            d, late, missed = line.split()
            wakes.append((int(d), int(late), int(missed)))
    skip_ns = int(args.skip * 1e9)
    # per block, a histogram of its wakes' lateness in 1 us bins (the last bin: 5 ms or more;
    # the p99.9 here is 2 to 3 ms, the maximum is kept exactly)
    nbins = 5001
    kinds, hist = [], np.zeros((len(blocks), nbins), dtype=np.int64)
    maxima = np.zeros(len(blocks))
    deadline = np.array([w[0] for w in wakes], dtype=np.int64)
    late_us = np.array([w[1] for w in wakes], dtype=np.int64) // 1000
    for b, (kind, t0, t1) in enumerate(blocks):
        sel = (deadline >= t0 + skip_ns) & (deadline < t1)
        kinds.append(kind)
        hist[b] = np.bincount(np.minimum(late_us[sel], nbins - 1), minlength=nbins)
        maxima[b] = late_us[sel].max() if sel.any() else 0
    is_rec = np.array([k == on for k in kinds])

    def pct(h, p):
        """Nearest-rank percentile (us) of a histogram."""
        c = np.cumsum(h)
        return float(np.searchsorted(c, p / 100.0 * c[-1]))

    def p99_ratio(weights):
        w = weights.astype(np.float64)
        hr = (w * is_rec) @ hist
        ha = (w * ~is_rec) @ hist
        return pct(hr, 99) / pct(ha, 99)

    ones = np.ones(len(blocks), dtype=np.int64)
    res = {"pairs": args.pairs, "block_s": args.block, "skip_s": args.skip,
           "servo_cpu": args.servo_cpu}
    if args.client != "recorder":
        res["client"] = args.client
        res["gateway_rate"] = args.gateway_rate
    for label, mask in (("alone", ~is_rec), (on, is_rec)):
        h = hist[mask].sum(axis=0)
        res[label] = {"wakes": int(h.sum()), "p50_us": pct(h, 50), "p99_us": pct(h, 99),
                      "p999_us": pct(h, 99.9), "max_us": float(maxima[mask].max()),
                      "overruns": int(h[1000:].sum())}
    ratio = p99_ratio(ones)
    # the bootstrap resamples pairs of adjacent blocks (each pair: one of each condition)
    brng = np.random.default_rng(1)
    boot = []
    for _ in range(2000):
        pick = brng.integers(0, args.pairs, args.pairs)
        w = np.zeros(len(blocks), dtype=np.int64)
        np.add.at(w, 2 * pick, 1)
        np.add.at(w, 2 * pick + 1, 1)
        boot.append(p99_ratio(w))
    boot.sort()
    res["p99_ratio"] = ratio
    res["p99_ratio_95"] = [boot[49], boot[1950]]
    alone_p99 = sorted(pct(hist[b], 99) for b in range(len(blocks)) if not is_rec[b])
    res["alone_block_p99_us_range"] = [alone_p99[0], alone_p99[-1]]
    if cyclic is not None:
        text = (out / "cyclictest.txt").read_text()
        m = re.search(r"# Max Latencies: (\d+)", text)
        hist = [(int(l.split()[0]), int(l.split()[1])) for l in text.split("\n")
                if re.match(r"^\d+\s+\d+", l)]
        n = sum(c for _, c in hist)
        acc, p99 = 0, None
        for us, c in hist:
            acc += c
            if p99 is None and acc >= 0.99 * n:
                p99 = us
        res["cyclictest"] = {"samples": n, "p99_us": p99,
                             "max_us": int(m.group(1)) if m else None}

    for label in ("alone", on):
        r = res[label]
        print(f"{label:9} {r['wakes']:8d} wakes  p50 {r['p50_us']:7.1f} us  p99 {r['p99_us']:7.1f} "
              f"us  p99.9 {r['p999_us']:8.1f} us  max {r['max_us']:9.1f} us  "
              f"overruns {r['overruns']}")
    lo, hi = res["p99_ratio_95"]
    print(f"p99 {on} / alone: {ratio:.3f} (95 % interval {lo:.3f} to {hi:.3f}); the p99 of "
          f"single {args.block - args.skip:.0f} s blocks alone spans "
          f"{res['alone_block_p99_us_range'][0]:.1f} to {res['alone_block_p99_us_range'][1]:.1f} us")
    if "cyclictest" in res:
        c = res["cyclictest"]
        print(f"cyclictest beside: {c['samples']} samples, p99 {c['p99_us']} us, max {c['max_us']} us")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
