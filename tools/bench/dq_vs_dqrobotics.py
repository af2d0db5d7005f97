#!/usr/bin/env python3
"""Run the `dq` criterion benchmark and the same operations through dqrobotics, in one run, and
print both side by side with their ratio.

    pip install dqrobotics==26.4.0a7 numpy
    python3 tools/bench/dq_vs_dqrobotics.py [--quick]

dqrobotics is C++ (Eigen) behind pybind11, so its per-call time includes the Python call and the
conversion of the result to numpy: that is what a Python user of dqrobotics pays, and it is the
reference this project was asked to compare with. G_log^-1 has no dqrobotics function; it is
assembled from dqrobotics' Q4, haminus4 and numpy by the thesis's (3.27), as a dqrobotics user
would. The poses are the same as in crates/dq/benches/dq_ops.rs.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import timeit
from importlib import metadata

import numpy as np
import dqrobotics as dqr
from dqrobotics import DQ, E_

OPS = ["product", "log", "exp", "pow", "q8", "g_log_inv", "q8_dot"]


def pose(axis, phi, p):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    r = DQ([math.cos(phi / 2)] + list(math.sin(phi / 2) * axis))
    return r + E_ * 0.5 * DQ([0.0] + list(p)) * r


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def g_log_inv(x):
    """(3.27) with W^-1 = (1/2) Q4^+ H-4(r) Ibar^T (3.22)."""
    r = dqr.rotation(x)
    p = dqr.vec3(dqr.translation(x))
    winv = 0.5 * np.linalg.pinv(dqr.Q4(r)) @ dqr.haminus4(r)[:, 1:]
    g = np.zeros((6, 6))
    g[:3, :3] = winv
    g[3:, :3] = -0.5 * skew(p)
    g[3:, 3:] = 0.5 * np.eye(3)
    return g


def time_dqrobotics(quick):
    a = pose([0.3, -0.5, 0.8], 1.234, [0.1, -0.4, 0.7])
    b = pose([-0.9, 0.2, 0.1], 2.5, [-0.3, 0.2, 0.05])
    g = dqr.log(a)
    calls = {
        "product": lambda: a * b,
        "log": lambda: dqr.log(a),
        "exp": lambda: dqr.exp(g),
        "pow": lambda: dqr.pow(a, 0.37),
        "q8": lambda: dqr.Q8(a),
        "g_log_inv": lambda: g_log_inv(a),
    }
    out = {}
    number = 2000 if quick else 20000
    for name, f in calls.items():
        best = min(timeit.repeat(f, number=number, repeat=5))
        out[name] = best / number * 1e9
    return out


def run_criterion(quick, root):
    args = ["cargo", "bench", "-p", "dq", "--bench", "dq_ops", "--"]
    if quick:
        args += ["--warm-up-time", "1", "--measurement-time", "2"]
    print("running:", " ".join(args), file=sys.stderr, flush=True)
    subprocess.run(args, cwd=root, check=True, stdout=sys.stderr)
    out = {}
    for name in OPS:
        path = os.path.join(root, "target", "criterion", name, "new", "estimates.json")
        with open(path) as f:
            est = json.load(f)
        out[name] = est["median"]["point_estimate"]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter measurement (about 30 s)")
    args = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    rust = run_criterion(args.quick, root)
    print("timing dqrobotics ...", file=sys.stderr, flush=True)
    ref = time_dqrobotics(args.quick)
    print(f"dqrobotics {metadata.version('dqrobotics')}, numpy {np.__version__}")
    print(f"{'operation':<12} {'dq (ns)':>10} {'dqrobotics (ns)':>16} {'ratio':>8}")
    for name in OPS:
        r = rust[name]
        if name in ref:
            print(f"{name:<12} {r:>10.1f} {ref[name]:>16.1f} {ref[name] / r:>7.0f}x")
        else:
            print(f"{name:<12} {r:>10.1f} {'(none)':>16} {'':>8}")
    print("ratio = dqrobotics time / dq time (median of criterion; best of 5 timeit repeats)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
