#!/usr/bin/env python3
"""The gateway's CPU and wake-ups, and the remote echo latency beside the local one, in one run.

Issue 17 (docs/performance.md, "The gateway beside the cell"). One cell (`dqcell up --sim`,
its own gateway off) runs for the whole benchmark; `dqcell gateway` is started from a copy of
the configuration with `[gateway] enabled = true`, listening on a free loopback port, first at
the default rates (the state at 100 Hz, every other exported topic in full), then with
`[gateway.rates] state = "full"` (with it every exported topic is at the full rate). For each:

1. CPU: over a fixed window, CPU seconds per second (`/proc/<pid>/stat` utime + stime, every
   thread) and voluntary context switches per second (`/proc/<pid>/task/*/status`, summed over
   the threads) of the gateway, of each of the cell's processes and of the subscriber, with no
   remote subscriber, then with one (`cellctl --remote tcp/127.0.0.1:PORT echo state`, its
   output to /dev/null); before the first gateway starts, the cell's processes alone over the
   same window.
2. Latency: `remote_latency` (crates/gateway/src/bin/remote_latency.rs) in one process takes
   both paths at once (local iceoryx2 subscribers polling every 4 ms and 200 us, and a Zenoh
   subscriber through the gateway), and, with `--forward-reference`, the same Zenoh TCP hop
   fed by its 200 us poller instead of the gateway.

    tools/bench/gateway_cpu_latency.py [--window 20] [--latency 20] [--json FILE]

Release builds are made first, in CARGO_TARGET_DIR or target/.
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TICK = os.sysconf("SC_CLK_TCK")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def absolute_config(text):
    text = text.replace('"robots/', f'"{ROOT}/config/robots/')
    return text.replace('"wrench/', f'"{ROOT}/config/wrench/')


def gateway_config(base, port, full):
    """`base` (the cell's configuration text) with the gateway on, on 127.0.0.1:`port`."""
    text = base.replace("\nenabled = false\n# The one network interface",
                        "\nenabled = true\n# The one network interface", 1)
    text = text.replace('# listen = ["tcp/127.0.0.1:7447"]', f'listen = ["tcp/127.0.0.1:{port}"]')
    if full:
        text = text.replace("\nstate = 100\n", '\nstate = "full"\n', 1)
    if "enabled = true" not in text or f"127.0.0.1:{port}" not in text:
        sys.exit("config/cell.toml's [gateway] section is not the one this script edits")
    return text


def cpu_ticks(pid):
    """utime + stime of every thread of `pid` (clock ticks), or None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])
    except (OSError, IndexError, ValueError):
        return None


def wakeups(pid):
    """Voluntary context switches summed over the threads of `pid` (the ones alive now)."""
    total = 0
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            try:
                for line in (task / "status").read_text().split("\n"):
                    if line.startswith("voluntary_ctxt_switches:"):
                        total += int(line.split()[1])
            except OSError:
                pass
    except OSError:
        return None
    return total


def cell_children(up_pid):
    """{role: pid} of the processes `dqcell up` started."""
    out = {}
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (p / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == up_pid and len(argv) > 1:
            out[argv[1].decode()] = int(p.name)
    return out


def measure(pids, window):
    """{name: (cpu s/s, voluntary switches/s)} of `pids` ({name: pid}) over `window` s."""
    c0 = {n: cpu_ticks(p) for n, p in pids.items()}
    w0 = {n: wakeups(p) for n, p in pids.items()}
    t0 = time.monotonic()
    time.sleep(window)
    dt = time.monotonic() - t0
    res = {}
    for n, p in pids.items():
        c1, w1 = cpu_ticks(p), wakeups(p)
        if None in (c0[n], c1, w0[n], w1):
            res[n] = None
        else:
            res[n] = ((c1 - c0[n]) / TICK / dt, (w1 - w0[n]) / dt)
    return res


def show(label, res):
    print(f"  {label}")
    for n, v in res.items():
        if v is None:
            print(f"    {n:12} gone")
        else:
            print(f"    {n:12} {v[0] * 100:6.2f} % of a CPU  {v[1]:8.0f} voluntary switches/s")


def wait_running(cellctl, name, up, log):
    deadline = time.monotonic() + 60
    while True:
        st = subprocess.run([str(cellctl), "status", "--cell", name],
                            capture_output=True, text=True)
        if "running" in st.stdout.split("\n")[0]:
            return
        if time.monotonic() > deadline or up.poll() is not None:
            sys.exit(f"the cell did not start: see {log}")
        time.sleep(0.1)


def stop(p):
    if p is not None and p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--window", type=float, default=20.0,
                    help="seconds of each CPU window (default 20)")
    ap.add_argument("--latency", type=float, default=20.0,
                    help="seconds of each latency measurement (default 20)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args()
    if args.window <= 0 or args.latency <= 0:
        sys.exit("--window and --latency must be positive")

    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "cell", "-p", "cellctl",
                    "-p", "gateway", "--bin", "dqcell", "--bin", "cellctl",
                    "--bin", "remote_latency"], cwd=ROOT, check=True)
    dqcell, cellctl = target / "release/dqcell", target / "release/cellctl"
    bench = target / "release/remote_latency"
    out = Path(tempfile.mkdtemp(prefix="gateway-bench-"))
    base = absolute_config((ROOT / "config/cell.toml").read_text())
    (out / "cell.toml").write_text(base)
    name = f"gwbench-{os.getpid()}"
    results = {"window_s": args.window, "latency_s": args.latency,
               "loadavg_start": os.getloadavg()}
    up = subprocess.Popen([str(dqcell), "up", "--sim", "--config", str(out / "cell.toml"),
                           "--cell", name],
                          stdout=open(out / "up.log", "w"), stderr=subprocess.STDOUT)
    gw = sub = None
    try:
        wait_running(cellctl, name, up, out / "up.log")
        time.sleep(3.0)
        cell = cell_children(up.pid)
        print(f"cell \"{name}\": {', '.join(f'{r} {p}' for r, p in cell.items())}; "
              f"windows of {args.window:.0f} s; load average {os.getloadavg()[0]:.2f}")
        res = measure(cell, args.window)
        show("gateway off", res)
        results["gateway_off"] = res
        for rate in ("default", "full"):
            port = free_port()
            cfg = out / f"gateway-{rate}.toml"
            cfg.write_text(gateway_config(base, port, rate == "full"))
            gw = subprocess.Popen([str(dqcell), "gateway", "--config", str(cfg), "--cell", name],
                                  stdout=open(out / f"gateway-{rate}.log", "w"),
                                  stderr=subprocess.STDOUT)
            time.sleep(3.0)
            if gw.poll() is not None:
                sys.exit(f"the gateway stopped: see {out / f'gateway-{rate}.log'}")
            pids = dict(cell, gateway=gw.pid)
            res = measure(pids, args.window)
            show(f"gateway at the {rate} rates, no remote subscriber", res)
            results[f"{rate}_no_subscriber"] = res
            endpoint = f"tcp/127.0.0.1:{port}"
            sub = subprocess.Popen([str(cellctl), "--remote", endpoint, "echo", "state",
                                    "--cell", name], stdout=subprocess.DEVNULL,
                                   stderr=open(out / "echo.log", "a"))
            time.sleep(2.0)
            res = measure(dict(pids, subscriber=sub.pid), args.window)
            show(f"gateway at the {rate} rates, one remote subscriber "
                 f"(cellctl --remote echo state)", res)
            results[f"{rate}_one_subscriber"] = res
            stop(sub)
            sub = None
            lat_json = out / f"latency-{rate}.json"
            lat = subprocess.run([str(bench), "--cell", name, "--remote", endpoint,
                                  "--seconds", str(args.latency), "--forward-reference",
                                  "--json", str(lat_json)], capture_output=True, text=True)
            print(f"  latency, gateway at the {rate} rates (load average "
                  f"{os.getloadavg()[0]:.2f}):")
            print("    " + lat.stdout.replace("\n", "\n    ").rstrip())
            if lat.returncode != 0:
                print(f"    remote_latency failed: {lat.stderr.strip()}")
            else:
                results[f"{rate}_latency"] = json.loads(lat_json.read_text())
            stop(gw)
            gw = None
    finally:
        stop(sub)
        stop(gw)
        stop(up)
    results["loadavg_end"] = os.getloadavg()
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
