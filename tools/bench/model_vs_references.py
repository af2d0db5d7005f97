#!/usr/bin/env python3
"""Run the `model` criterion benchmark, Pinocchio's C++ and dqrobotics on the same LWR4+ model
(config/robots/lwr4plus.toml), in one run, and print a side-by-side table with ratios.

    pip install pin==4.1.0 cmeel-eigen dqrobotics==26.4.0a7 numpy
    python3 tools/bench/model_vs_references.py [--quick]

Pinocchio is measured twice (tools/bench/pinocchio_bench.cpp, built here with g++):
- "wheel": linked against the `pin` wheel's libpinocchio_default.so, with the wheel's compile
  definitions (pinocchioTargets.cmake) and arguments passed as Eigen::Ref, the only form the
  library instantiates (a plain VectorXd would silently compile the algorithm into the
  benchmark instead), built -O3 for the default x86-64;
- "native": header-only, -O3 -march=native, everything inlined into the benchmark.
The ratio column is dq time / the faster Pinocchio build (<= 1.0 means no slower).

dqrobotics (C++ behind pybind11) is timed from Python as its users call it: fkm +
pose_jacobian + pose_jacobian_derivative; its figure includes the binding cost.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import timeit

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools", "reference"))
os.chdir(ROOT)

import gen_model_fixtures as ref  # noqa: E402  (the same TOML reader and Pinocchio builder)

OPS = ["pose_jacobian_and_derivative", "mass_matrix", "gravity", "coriolis_v",
       "inverse_dynamics", "forward_dynamics"]
Q = np.array([0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2])
QD = np.array([0.3, 0.1, -0.2, 0.4, -0.5, 0.2, 0.1])


def write_model_file(path):
    arm = ref.load("lwr4plus.toml")["arm"]
    model = ref.pin_arm(arm, False)
    def line(values):
        return " ".join(repr(float(v)) for v in values)

    rows = [line(model.gravity.linear), str(model.njoints - 1)]
    for i in range(1, model.njoints):
        pl = model.jointPlacements[i]
        ine = model.inertias[i]
        rows.append(line(list(pl.rotation.flatten()) + list(pl.translation)))
        rows.append(line([ine.mass] + list(ine.lever) + list(ine.inertia.flatten())))
        rows.append(line(list(np.eye(3).flatten()) + [0.0, 0.0, 0.0]))
    fr = model.frames[model.getFrameId("effector")].placement
    rows.append(line(list(fr.rotation.flatten()) + list(fr.translation)))
    with open(path, "w") as f:
        f.write("\n".join(rows) + "\n")


def prefix():
    import cmeel  # noqa: F401
    return os.path.join(os.path.dirname(os.path.dirname(cmeel.__file__)), "cmeel.prefix")


def build(tmp):
    p = prefix()
    inc = [f"-I{p}/include", f"-I{p}/include/eigen3"]
    defs = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
    src = os.path.join(ROOT, "tools", "bench", "pinocchio_bench.cpp")
    out = {}
    wheel = os.path.join(tmp, "pin_wheel")
    cmd = ["g++", "-std=c++17", "-O3", "-DNDEBUG", *defs, "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
           *inc, src, "-o", wheel, f"-L{p}/lib", "-lpinocchio_default", f"-Wl,-rpath,{p}/lib"]
    print("building Pinocchio (wheel library) ...", file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    out["wheel"] = wheel
    native = os.path.join(tmp, "pin_native")
    cmd = ["g++", "-std=c++17", "-O3", "-march=native", "-DNDEBUG", "-w", *defs, *inc, src, "-o", native]
    print("building Pinocchio (header-only, -march=native) ...", file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    out["native"] = native
    return out


def run_pin(exe, model_file):
    res = subprocess.run([exe, model_file], check=True, capture_output=True, text=True)
    return {k: float(v) for k, v in (line.split() for line in res.stdout.strip().splitlines())}


def run_criterion(quick):
    args = ["cargo", "bench", "-p", "model", "--bench", "model_ops", "--"]
    if quick:
        args += ["--warm-up-time", "1", "--measurement-time", "2"]
    print("running:", " ".join(args), file=sys.stderr, flush=True)
    subprocess.run(args, check=True, stdout=sys.stderr)
    out = {}
    for name in OPS:
        with open(os.path.join("target", "criterion", name, "new", "estimates.json")) as f:
            out[name] = json.load(f)["median"]["point_estimate"]
    return out


def time_dqrobotics(quick):
    arm = ref.load("lwr4plus.toml")["arm"]
    robot = ref.dqr_arm(arm)

    def f():
        robot.fkm(Q)
        robot.pose_jacobian(Q)
        robot.pose_jacobian_derivative(Q, QD)

    number = 500 if quick else 5000
    return min(timeit.repeat(f, number=number, repeat=5)) / number * 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter measurements")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model_file = os.path.join(tmp, "lwr4plus.txt")
        write_model_file(model_file)
        exes = build(tmp)
        rust = run_criterion(args.quick)
        print("running Pinocchio ...", file=sys.stderr, flush=True)
        pin = {k: run_pin(v, model_file) for k, v in exes.items()}
    print("timing dqrobotics ...", file=sys.stderr, flush=True)
    dqr = time_dqrobotics(args.quick)
    print(f"{'call (LWR4+, 7 joints)':<30} {'dq (ns)':>9} {'pin wheel':>10} {'pin native':>11} {'ratio':>7} {'dqrobotics':>11}")
    for name in OPS:
        best = min(pin["wheel"][name], pin["native"][name])
        d = f"{dqr:>11.0f}" if name == "pose_jacobian_and_derivative" else f"{'':>11}"
        print(f"{name:<30} {rust[name]:>9.1f} {pin['wheel'][name]:>10.1f} {pin['native'][name]:>11.1f} {rust[name] / best:>7.2f} {d}")
    print("ratio = dq / the faster Pinocchio build (<= 1.00: no slower); medians")
    return 0


if __name__ == "__main__":
    sys.exit(main())
