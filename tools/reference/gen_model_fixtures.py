#!/usr/bin/env python3
"""Reference fixtures for the `model` crate, from dqrobotics (kinematics) and Pinocchio (dynamics).

Run from the repository root (the tests never run it; they read its output):

    pip install dqrobotics==26.4.0a7 pin==4.1.0 numpy
    python3 tools/reference/gen_model_fixtures.py

It reads the same TOML descriptions the Rust loader reads (config/robots/*.toml) with Python's
own tomllib, builds from them

- a dqrobotics DQ_SerialManipulatorDH / DQ_SerialManipulatorMDH per arm (base frame and effector
  set from the file): poses, pose Jacobians and their time derivatives; for BAZAR also
  DQ_CooperativeDualTaskSpace (relative and absolute poses, relative Jacobian) and
  DQ_HolonomicBase, combined into the whole-body pose and Jacobian by the thesis's (3.46)-(3.47).
  dqrobotics' absolute_pose_jacobian is NOT used: it disagrees with finite differences of
  dqrobotics' own absolute_pose (by up to 1.4 at random configurations; this script prints the
  worst), so the absolute Jacobian reference is a Richardson-extrapolated central difference of
  dqrobotics' absolute_pose;
- a Pinocchio model per arm: one revolute-z joint per DH row, placed by the fixed part of the DH
  transform, each link's inertia appended in its DH frame, the end-effector as an operational
  frame: M(q) (crba, with and without the motor inertias as `armature`), g(q), C(q, qd) qd
  (nonLinearEffects - g), the Coriolis matrix C(q, qd), and inverse dynamics (rnea).

Before writing, it checks that the two libraries agree on every frame, to 1e-12, at every
configuration: each link's DH frame (Pinocchio's joint placement times the link's fixed DH part
against dqrobotics' fkm(q, i)) and the end-effector (Pinocchio's operational frame). It writes
crates/model/tests/fixtures/model_reference.json.

Configurations: 50 random ones per description (uniform within the joint limits, widened by 10%
so that some lie outside; velocities and accelerations N(0, 1)), plus the thesis configurations
that apply: E1's q0 and its 5- and 3-link variants (LBR4+), E3's q0 and goal (LBR4+), E5's q(0)
(LWR4+ and BAZAR's right arm; E4's and E8's initial configurations are only shown in figures),
E10's whole-body configuration (BAZAR).
"""

import json
import math
import os
import sys
import tomllib
from importlib import metadata

import numpy as np
import pinocchio as pin
import dqrobotics as dqr
from dqrobotics import DQ, E_, i_, j_, k_
from dqrobotics.robot_modeling import (
    DQ_CooperativeDualTaskSpace,
    DQ_HolonomicBase,
    DQ_SerialManipulatorDH,
    DQ_SerialManipulatorMDH,
)

ROBOTS = os.path.join("config", "robots")
OUT = os.path.join("crates", "model", "tests", "fixtures", "model_reference.json")
SEED = 20261214
N_RANDOM = 50


# ------------------------------------------------------------------ descriptions (independent)

def angles(table, key, n=None, default=None):
    if key in table and key + "_deg" in table:
        raise ValueError(f"both {key} and {key}_deg")
    if key in table:
        v = [float(x) for x in table[key]]
    elif key + "_deg" in table:
        v = [math.radians(float(x)) for x in table[key + "_deg"]]
    elif default is not None:
        v = list(default)
    else:
        raise ValueError(f"missing {key}")
    if n is not None and len(v) != n:
        raise ValueError(f"{key}: wrong length")
    return v


def pose_from(table):
    """A DQ from {translation, rotations = [{axis, angle | angle_deg}]}, rotations composed left to right."""
    table = table or {}
    r = DQ([1.0])
    for rot in table.get("rotations", []):
        ax = rot["axis"]
        ax = {"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}[ax] if isinstance(ax, str) else ax
        ax = np.asarray(ax, dtype=float)
        ax = ax / np.linalg.norm(ax)
        ang = rot["angle"] if "angle" in rot else math.radians(rot["angle_deg"])
        r = r * DQ([math.cos(ang / 2)] + list(math.sin(ang / 2) * ax))
    p = table.get("translation", [0.0, 0.0, 0.0])
    return r + E_ * 0.5 * DQ([0.0] + [float(v) for v in p]) * r


def load_serial(path):
    with open(path, "rb") as f:
        t = tomllib.load(f)
    k = t["kinematics"]
    n = len(k["d"])
    arm = {
        "name": t["name"],
        "convention": k["convention"],
        "theta": angles(k, "theta", n, [0.0] * n),
        "d": [float(v) for v in k["d"]],
        "a": [float(v) for v in k["a"]],
        "alpha": angles(k, "alpha", n),
        "base": pose_from(k.get("base")),
        "tool": pose_from(k.get("tool")),
        "mass": [float(v) for v in t["dynamics"]["mass"]],
        "com": [[float(x) for x in c] for c in t["dynamics"]["com"]],
        "inertia": [np.array(m, dtype=float) for m in t["dynamics"]["inertia"]],
        "motor_inertia": [float(v) for v in t["dynamics"]["motor_inertia"]],
        "gravity": [float(v) for v in t.get("gravity", [0, 0, -9.81])],
        "q_min": angles(t["limits"], "position_min", n),
        "q_max": angles(t["limits"], "position_max", n),
    }
    return arm


def load(name):
    path = os.path.join(ROBOTS, name)
    with open(path, "rb") as f:
        t = tomllib.load(f)
    kind = t.get("kind", "serial")
    if kind == "serial":
        return {"kind": "serial", "arm": load_serial(path)}
    if kind == "mounted":
        arm = load_serial(os.path.join(ROBOTS, t["arm"]))
        arm["base"] = pose_from(t.get("mount")) * arm["base"]
        arm["gravity"] = [float(v) for v in t.get("gravity", [0, 0, -9.81])]
        return {"kind": "serial", "arm": arm}
    if kind == "bimanual_mobile":
        arms = {}
        for side in ("right", "left"):
            arm = load_serial(os.path.join(ROBOTS, t[side]["arm"]))
            arm["base"] = pose_from(t[side].get("mount")) * arm["base"]
            arm["gravity"] = [float(v) for v in t.get("gravity", [0, 0, -9.81])]
            arms[side] = arm
        return {"kind": "bimanual_mobile", "right": arms["right"], "left": arms["left"]}
    raise ValueError(kind)


# ------------------------------------------------------------------ dqrobotics

def dqr_arm(arm, locked=None):
    """A dqrobotics manipulator; locked joints are folded into the DH table as fixed offsets by
    building the chain from the free joints only is not possible in dqrobotics, so locked chains
    are evaluated by substituting the locked values into q (the Jacobian columns are then taken
    for the free joints)."""
    n = len(arm["d"])
    m = np.array([arm["theta"], arm["d"], arm["a"], arm["alpha"], [0] * n], dtype=float)
    robot = DQ_SerialManipulatorMDH(m) if arm["convention"] == "modified" else DQ_SerialManipulatorDH(m)
    robot.set_base_frame(arm["base"])
    robot.set_reference_frame(arm["base"])
    robot.set_effector(arm["tool"])
    return robot


def v8(x):
    return [float(v) for v in dqr.vec8(x)]


def mat(m):
    return np.asarray(m, dtype=float).tolist()


# ------------------------------------------------------------------ pinocchio

def dq_to_se3(x):
    r = dqr.rotation(x)
    p = dqr.vec3(dqr.translation(x))
    w, a, b, c = dqr.vec4(r)
    quat = pin.Quaternion(w, a, b, c)  # (w, x, y, z)
    return pin.SE3(quat.matrix(), np.array(p))


def rot_x(a):
    return DQ([math.cos(a / 2), math.sin(a / 2), 0, 0])


def trans(x, y, z):
    return 1 + E_ * 0.5 * DQ([0, x, y, z])


def rot_z(a):
    return DQ([math.cos(a / 2), 0, 0, math.sin(a / 2)])


def dh_posts(arm):
    """The fixed transform from each joint's rotated frame to its link's DH frame."""
    out = []
    for i in range(len(arm["d"])):
        d, a, al = arm["d"][i], arm["a"][i], arm["alpha"][i]
        if arm["convention"] == "standard":
            out.append(trans(0, 0, d) * trans(a, 0, 0) * rot_x(al))
        else:
            out.append(trans(0, 0, d))
    return out


def pin_arm(arm, with_motor):
    """Joint i turns about its own z; its placement in the previous joint's frame is the fixed
    part of the DH transform (and the joint offset); link i's inertia is placed at its DH frame."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array(arm["gravity"]), np.zeros(3))
    parent = 0
    prev_post = DQ([1.0])
    n = len(arm["d"])
    for i in range(n):
        d, a, al, th = arm["d"][i], arm["a"][i], arm["alpha"][i], arm["theta"][i]
        if arm["convention"] == "standard":
            pre = prev_post
            post = trans(0, 0, d) * trans(a, 0, 0) * rot_x(al)
        else:
            pre = prev_post * rot_x(al) * trans(a, 0, 0)
            post = trans(0, 0, d)
        if i == 0:
            pre = arm["base"] * pre
        placement = dq_to_se3(pre * rot_z(th))
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        inertia = pin.Inertia(arm["mass"][i], np.array(arm["com"][i]), arm["inertia"][i])
        model.appendBodyToJoint(jid, inertia, dq_to_se3(post))
        parent = jid
        prev_post = post
    model.addFrame(pin.Frame("effector", parent, 0, dq_to_se3(prev_post * arm["tool"]), pin.FrameType.OP_FRAME))
    if with_motor:
        model.armature = np.array(arm["motor_inertia"])
    return model


def se3_to_vec8(m):
    q = pin.Quaternion(m.rotation)
    r = DQ([q.w, q.x, q.y, q.z])
    p = DQ([0.0] + list(m.translation))
    x = r + E_ * 0.5 * p * r
    return np.array(dqr.vec8(x))


def same_pose(a, b):
    a = np.asarray(a)
    b = np.asarray(b)
    return min(np.max(np.abs(a - b)), np.max(np.abs(a + b)))


def dynamics(arm, q, qd, qdd, v):
    out = {}
    for tag, motor in (("", False), ("_motor", True)):
        model = pin_arm(arm, motor)
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        out["mass_matrix" + tag] = mat(M)
        out["inverse_dynamics" + tag] = mat(pin.rnea(model, data, q, qd, qdd))
        if not motor:
            g = pin.computeGeneralizedGravity(model, data, q)
            nle = pin.nonLinearEffects(model, data, q, qd)
            C = pin.computeCoriolisMatrix(model, data, q, qd)
            out["gravity"] = mat(g)
            out["coriolis"] = mat(nle - g)
            out["coriolis_matrix"] = mat(C)
            out["coriolis_v"] = mat(C @ v)
            pin.framesForwardKinematics(model, data, q)
            out["_pin_effector"] = se3_to_vec8(data.oMf[model.getFrameId("effector")])
            out["_pin_frames"] = [se3_to_vec8(data.oMi[i + 1] * dq_to_se3(post))
                                  for i, post in enumerate(dh_posts(arm))]
    return out


# ------------------------------------------------------------------ samples

def arm_sample(arm, q, qd, qdd, v, locked=None):
    """q, qd, qdd, v over the free joints; locked = {index: value}."""
    n = len(arm["d"])
    locked = locked or {}
    free = [i for i in range(n) if i not in locked]

    def full(x, fill_locked):
        out = np.zeros(n)
        k = 0
        for i in range(n):
            if i in locked:
                out[i] = locked[i] if fill_locked else 0.0
            else:
                out[i] = x[k]
                k += 1
        return out

    qf, qdf, qddf, vf = full(q, True), full(qd, False), full(qdd, False), full(v, False)
    robot = dqr_arm(arm)
    x = robot.fkm(qf)
    J = robot.pose_jacobian(qf)[:, free]
    Jd = robot.pose_jacobian_derivative(qf, qdf)[:, free]
    dyn = dynamics(arm, qf, qdf, qddf, vf)
    err = same_pose(dyn.pop("_pin_effector"), dqr.vec8(x))
    if err > 1e-12:
        raise SystemExit(f"Pinocchio and dqrobotics disagree on the end-effector by {err:e}")
    # the DH frame of every link but the last (whose fkm includes the effector), both libraries
    frames = [v8(robot.fkm(qf, i)) for i in range(n - 1)]
    pin_frames = dyn.pop("_pin_frames")
    for i, f in enumerate(frames):
        e = same_pose(pin_frames[i], f)
        if e > 1e-12:
            raise SystemExit(f"Pinocchio and dqrobotics disagree on the frame of link {i + 1} by {e:e}")
    idx = np.ix_(free, free)
    s = {
        "q": list(map(float, q)),
        "qd": list(map(float, qd)),
        "qdd": list(map(float, qdd)),
        "v": list(map(float, v)),
        "pose": v8(x),
        "pose_jacobian": mat(J),
        "pose_jacobian_derivative": mat(Jd),
        "frames": frames,
    }
    for key, val in dyn.items():
        a = np.asarray(val)
        if a.ndim == 2:
            s[key] = mat(a[idx])
        else:
            s[key] = mat(a[free])
    if locked:
        s["locked"] = [[int(i), float(val)] for i, val in sorted(locked.items())]
    return s


def random_arm_samples(arm, rng, n):
    lo, hi = np.array(arm["q_min"]), np.array(arm["q_max"])
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 1.1
    out = []
    for _ in range(n):
        dof = len(lo)
        q = rng.uniform(mid - half, mid + half)
        out.append(arm_sample(arm, q, rng.normal(size=dof), rng.normal(size=dof), rng.normal(size=dof)))
    return out


WORST = {}
ABSOLUTE_JACOBIAN_NOTE = (
    "dqrobotics' DQ_CooperativeDualTaskSpace.absolute_pose_jacobian disagrees with finite "
    "differences of its own absolute_pose; the absolute Jacobian reference is a Richardson-"
    "extrapolated central difference (h = 1e-3) of dqrobotics' absolute_pose instead")


def absolute_jacobian_fd(cdts, q, h=1e-3):
    n = len(q)

    def d(h):
        return np.array([(dqr.vec8(cdts.absolute_pose(q + h * e)) - dqr.vec8(cdts.absolute_pose(q - h * e))) / (2 * h)
                         for e in np.eye(n)]).T

    return (4 * d(h / 2) - d(h)) / 3


def whole_body_sample(rob, q_wb, qd_wb):
    right, left = rob["right"], rob["left"]
    nr = len(right["d"])
    qb, qr, ql = q_wb[:3], q_wb[3:3 + nr], q_wb[3 + nr:]
    qdb, qdr, qdl = qd_wb[:3], qd_wb[3:3 + nr], qd_wb[3 + nr:]
    rr, rl = dqr_arm(right), dqr_arm(left)
    # dqrobotics' CDTS defines x_rel = x2^* x1 and x_abs = x2 x_rel^{1/2}: robot 1 is the left
    # arm and robot 2 the right one for the thesis's x_rel = x_right^* x_left (3.41); its
    # Jacobian columns come as [q_left, q_right] and are put back in the order [q_right, q_left].
    cdts = DQ_CooperativeDualTaskSpace(rl, rr)
    q12 = np.concatenate([ql, qr])
    x_rel = cdts.relative_pose(q12)
    x_abs = cdts.absolute_pose(q12)
    nl = len(ql)
    reorder = lambda J: np.hstack([J[:, nl:], J[:, :nl]])
    J_rel = reorder(cdts.relative_pose_jacobian(q12))
    # dqrobotics' absolute_pose_jacobian is not the derivative of its absolute_pose (they differ
    # by up to 1.4 at random configurations; see ABSOLUTE_JACOBIAN_NOTE), so the reference is a
    # Richardson-extrapolated central difference of dqrobotics' absolute_pose (error ~1e-12).
    J_abs_fd = absolute_jacobian_fd(cdts, q12)
    WORST["dqrobotics_absolute_pose_jacobian_vs_fd"] = max(
        WORST.get("dqrobotics_absolute_pose_jacobian_vs_fd", 0.0),
        float(np.abs(cdts.absolute_pose_jacobian(q12) - J_abs_fd).max()))
    J_abs = reorder(J_abs_fd)
    chk_rel = dqr.conj(rr.fkm(qr)) * rl.fkm(ql)
    if same_pose(dqr.vec8(chk_rel), dqr.vec8(x_rel)) > 1e-12:
        raise SystemExit("dqrobotics' relative pose is not x_right^* x_left")
    base = DQ_HolonomicBase()
    xb = base.fkm(qb)
    Jb = base.pose_jacobian(qb)
    J_ba = np.hstack([dqr.haminus8(x_abs) @ Jb, dqr.hamiplus8(xb) @ J_abs])
    J_rel_wb = np.hstack([np.zeros((8, 3)), J_rel])
    return {
        "q": list(map(float, q_wb)),
        "qd": list(map(float, qd_wb)),
        "base_pose": v8(xb),
        "base_jacobian": mat(Jb),
        "base_jacobian_derivative": mat(base.pose_jacobian_derivative(qb, qdb)),
        "right_pose": v8(xb * rr.fkm(qr)),
        "left_pose": v8(xb * rl.fkm(ql)),
        "relative_pose": v8(x_rel),
        "absolute_pose": v8(xb * x_abs),
        "absolute_pose_in_base": v8(x_abs),
        "absolute_jacobian": mat(J_ba),
        "relative_jacobian": mat(J_rel_wb),
    }


def main():
    rng = np.random.default_rng(SEED)
    out = {"meta": {
        "generator": "tools/reference/gen_model_fixtures.py",
        "seed": SEED,
        "dqrobotics": metadata.version("dqrobotics"),
        "pin": metadata.version("pin"),
        "numpy": np.__version__,
    }, "robots": {}}

    for name in ("lwr4plus.toml", "bazar_right_arm.toml", "lbr4plus.toml"):
        rob = load(name)
        arm = rob["arm"]
        samples = random_arm_samples(arm, rng, N_RANDOM)
        thesis = []
        if name in ("lwr4plus.toml", "bazar_right_arm.toml"):
            z7 = np.zeros(7)
            e5 = np.array([0, 0.5, math.pi / 2, -math.pi / 2, 0, 0, 0])
            thesis.append(dict(arm_sample(arm, e5, z7, z7, z7), label="E5 q(0)"))
            thesis.append(dict(arm_sample(arm, e5, rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)), label="E5 q(0), moving"))
        if name == "lbr4plus.toml":
            z7 = np.zeros(7)
            e1 = np.array([0.3207, -2.2062, 0.3014, 0, 0, 0, 0])
            thesis.append(dict(arm_sample(arm, e1, z7, z7, z7), label="E1 q0"))
            thesis.append(dict(arm_sample(arm, e1[:5], np.zeros(5), np.zeros(5), np.zeros(5), {5: 0.0, 6: 0.0}), label="E1 q0, 5 links"))
            thesis.append(dict(arm_sample(arm, e1[:3], np.zeros(3), np.zeros(3), np.zeros(3), {3: 0.0, 4: 0.0, 5: 0.0, 6: 0.0}), label="E1 q0, 3 links"))
            e3q0 = np.array([0, math.pi / 6, 0, -5 * math.pi / 9, 0, 0, 0])
            e3qd = np.array([0, math.pi / 2, -math.pi / 2, -5 * math.pi / 9, 0, 0, 0])
            thesis.append(dict(arm_sample(arm, e3q0, z7, z7, z7), label="E3 q0"))
            thesis.append(dict(arm_sample(arm, e3qd, z7, z7, z7), label="E3 goal"))
            # a locked chain at a random configuration with motion, for the locked Jacobians
            thesis.append(dict(arm_sample(arm, rng.normal(size=5), rng.normal(size=5), rng.normal(size=5), rng.normal(size=5), {1: 0.4, 4: -0.3}), label="joints 2 and 5 locked"))
        out["robots"][name] = {"kind": "serial", "samples": samples, "thesis": thesis}
        print(f"{name}: {len(samples)} random + {len(thesis)} thesis configurations", file=sys.stderr)

    rob = load("bazar.toml")
    wb = []
    arms = {"right": [], "left": []}
    for _ in range(N_RANDOM):
        q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, size=1),
                            rng.uniform(-2.5, 2.5, size=7), rng.uniform(-2.5, 2.5, size=7)])
        qd = rng.normal(size=17)
        wb.append(whole_body_sample(rob, q, qd))
    e10 = np.array([0, 0, 0] + [0, 0.8726, 0, -2, 0, 0, 0] * 2)
    thesis_wb = [dict(whole_body_sample(rob, e10, np.zeros(17)), label="E10 initial configuration")]
    for side in ("right", "left"):
        arms[side] = random_arm_samples(rob[side], rng, 10)
    out["robots"]["bazar.toml"] = {
        "kind": "bimanual_mobile",
        "samples": wb,
        "thesis": thesis_wb,
        "right_arm_samples": arms["right"],
        "left_arm_samples": arms["left"],
    }
    print(f"bazar.toml: {len(wb)} random + 1 thesis whole-body configurations", file=sys.stderr)

    out["meta"]["absolute_jacobian"] = ABSOLUTE_JACOBIAN_NOTE
    out["meta"]["worst"] = WORST
    print(f"dqrobotics absolute_pose_jacobian vs finite differences, worst: {WORST['dqrobotics_absolute_pose_jacobian_vs_fd']:.3f}", file=sys.stderr)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
