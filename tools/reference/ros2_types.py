#!/usr/bin/env python3
"""Reference fixtures for the `rosview` crate (the ROS 2 view of a cell, issue 17 point 4).

Run from the repository root (the tests never run it; they read its output):

    pip install rosbags==0.11.9 pin==4.1.0 xxhash==4.1.0 numpy
    python3 tools/reference/ros2_types.py

It writes crates/rosview/tests/fixtures/ros2_reference.json with

- `hashes`: the RIHS01 type hash of every ROS 2 type the view uses (and their nested types), from
  rosbags' Jazzy type store (`Typestore.hash_rihs01`), an implementation of REP-2016 independent
  of ROS 2's own `rosidl_generator_type_description`;
- `messages`: the CDR bytes (little-endian, with the 4-byte encapsulation header) of a few
  messages with the field values listed beside them, from rosbags' `serialize_cdr`. The values
  include empty and odd-length strings and sequences, so that every alignment and padding rule
  of CDR is met (a double after a 1-, 2-, 3- or 5-byte string, an empty sequence before doubles,
  a byte before a string);
- `gids`: rmw_zenoh's publisher GID of a few liveliness key expressions: XXH3-128 of the key
  expression, its low 64 bits then its high 64 bits, each little-endian (from the `xxhash`
  package, not from the crate's own hash);
- `urdf`: for every crates/rosview/tests/fixtures/*.urdf (the URDFs the crate generates for
  config/robots/lwr4plus.toml and lbr4plus.toml, checked byte for byte by the crate's tests;
  regenerate them with `ROSVIEW_WRITE_URDF=1 cargo test -p rosview --test urdf` first),
  Pinocchio's forward kinematics of the URDF (`pin.buildModelFromXML`) at several
  configurations (zero, a fixed one, six uniform within the URDF's limits): the pose of the tool
  link in the root link, as translation and quaternion (x, y, z, w).
"""

import json
import math
import os
import random

import numpy as np
import pinocchio as pin
import xxhash
from rosbags.typesys import Stores, get_typestore

OUT = os.path.join("crates", "rosview", "tests", "fixtures", "ros2_reference.json")
FIXTURES = os.path.join("crates", "rosview", "tests", "fixtures")
SEED = 20261217

TYPES = [
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/Header",
    "std_msgs/msg/String",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Pose",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Wrench",
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/Transform",
    "geometry_msgs/msg/TransformStamped",
    "tf2_msgs/msg/TFMessage",
    "diagnostic_msgs/msg/KeyValue",
    "diagnostic_msgs/msg/DiagnosticStatus",
    "diagnostic_msgs/msg/DiagnosticArray",
]

# The value printed in rmw_zenoh's docs/design.md for std_msgs/String (its `chatter` example).
DESIGN_DOC_STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def main():
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    hashes = {t: ts.hash_rihs01(t) for t in TYPES}
    assert hashes["std_msgs/msg/String"] == DESIGN_DOC_STRING_HASH, hashes["std_msgs/msg/String"]

    def time(sec, nanosec):
        return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def header(sec, nanosec, frame):
        return T["std_msgs/msg/Header"](stamp=time(sec, nanosec), frame_id=frame)

    def vec3(x, y, z):
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def quat(x, y, z, w):
        return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def pose(p, q):
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]), orientation=quat(*q)
        )

    def transform(parent, child, sec, nanosec, p, q):
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(sec, nanosec, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=vec3(*p), rotation=quat(*q)),
        )

    def kv(k, v):
        return T["diagnostic_msgs/msg/KeyValue"](key=k, value=v)

    def status(level, name, message, hw, values):
        return T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name=name, message=message, hardware_id=hw, values=values
        )

    f64 = lambda xs: np.array(xs, dtype=np.float64)  # noqa: E731

    # name, type, message, the same values as plain JSON (the Rust test builds them by name)
    cases = [
        ("string_empty", "std_msgs/msg/String", T["std_msgs/msg/String"](data=""), {"data": ""}),
        ("string_odd", "std_msgs/msg/String", T["std_msgs/msg/String"](data="abc"), {"data": "abc"}),
        (
            "joint_state",
            "sensor_msgs/msg/JointState",
            T["sensor_msgs/msg/JointState"](
                header=header(1765980000, 123456789, ""),
                name=["j1", "joint_2x", "abc"],
                position=f64([0.1, -0.2, 0.3]),
                velocity=f64([]),
                effort=f64([1.5, -2.5, 3.25]),
            ),
            None,
        ),
        (
            "joint_state_empty",
            "sensor_msgs/msg/JointState",
            T["sensor_msgs/msg/JointState"](
                header=header(0, 0, "a"),
                name=[],
                position=f64([]),
                velocity=f64([]),
                effort=f64([]),
            ),
            None,
        ),
        (
            "pose_stamped",
            "geometry_msgs/msg/PoseStamped",
            T["geometry_msgs/msg/PoseStamped"](
                header=header(12, 500, "a"),
                pose=pose([0.5, -0.25, 1.0], [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]),
            ),
            None,
        ),
        (
            "wrench_stamped",
            "geometry_msgs/msg/WrenchStamped",
            T["geometry_msgs/msg/WrenchStamped"](
                header=header(7, 999999999, "cell1/tool"),
                wrench=T["geometry_msgs/msg/Wrench"](
                    force=vec3(1.0, -2.0, 3.5), torque=vec3(0.125, 0.0, -0.5)
                ),
            ),
            None,
        ),
        ("tf_empty", "tf2_msgs/msg/TFMessage", T["tf2_msgs/msg/TFMessage"](transforms=[]), None),
        (
            "tf_two",
            "tf2_msgs/msg/TFMessage",
            T["tf2_msgs/msg/TFMessage"](
                transforms=[
                    transform("ab", "abcde", 3, 4, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]),
                    transform("c/base", "c/desired", 5, 6, [-1.0, 0.5, 0.25], [0.5, 0.5, 0.5, 0.5]),
                ]
            ),
            None,
        ),
        (
            "diagnostics",
            "diagnostic_msgs/msg/DiagnosticArray",
            T["diagnostic_msgs/msg/DiagnosticArray"](
                header=header(100, 200, ""),
                status=[
                    status(2, "dqcell: c1", "holding: wrench", "c1", [kv("state", "holding"), kv("k", "")]),
                    status(0, "x", "", "", []),
                ],
            ),
            None,
        ),
    ]
    messages = []
    for name, typ, msg, _ in cases:
        data = bytes(ts.serialize_cdr(msg, typ, little_endian=True))
        assert data[:4] == b"\x00\x01\x00\x00"
        # round trip through rosbags' own deserializer
        back = ts.deserialize_cdr(data, typ)
        assert bytes(ts.serialize_cdr(back, typ)) == data
        messages.append({"name": name, "type": typ, "cdr_hex": data.hex()})

    tokens = [
        "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        "std_msgs::msg::dds_::String_/" + DESIGN_DOC_STRING_HASH + "/::,7:,:,:,,",
        "@ros2_lv/0/0123456789abcdef0123456789abcdef/0/1/MP/%/%cell1/gateway/%cell1%joint_states/"
        "sensor_msgs::msg::dds_::JointState_/" + hashes["sensor_msgs/msg/JointState"] + "/::,10:,:,:,,",
    ]
    gids = [
        {"token": t, "gid_hex": xxhash.xxh3_128_intdigest(t.encode()).to_bytes(16, "little").hex()}
        for t in tokens
    ]

    out = {
        "generator": "tools/reference/ros2_types.py",
        "rosbags_store": "ROS2_JAZZY",
        "hashes": hashes,
        "messages": messages,
        "gids": gids,
    }
    urdfs = sorted(f for f in os.listdir(FIXTURES) if f.endswith(".urdf"))
    if not urdfs:
        print(f"no URDF in {FIXTURES}: no URDF forward kinematics written")
    out["urdf"] = [urdf_fk(os.path.join(FIXTURES, f)) for f in urdfs]
    with open(OUT, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {OUT}")


def urdf_fk(path):
    with open(path) as f:
        xml = f.read()
    model = pin.buildModelFromXML(xml)
    data = model.createData()
    tool = [f.name for f in model.frames if f.name.endswith("/tool")]
    assert len(tool) == 1, tool
    fid = model.getFrameId(tool[0])
    rng = random.Random(SEED)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    configs = [[0.0] * model.nq, [0.3, -0.5, 0.7, 1.1, -0.4, 0.9, -1.2]]
    for _ in range(6):
        configs.append([rng.uniform(lo[i], hi[i]) for i in range(model.nq)])
    rows = []
    for q in configs:
        pin.framesForwardKinematics(model, data, np.array(q))
        m = data.oMf[fid]
        x, y, z, w = pin.Quaternion(m.rotation).coeffs()
        rows.append({"q": q, "translation": list(m.translation), "quaternion_xyzw": [x, y, z, w]})
    joints = [model.names[i] for i in range(1, model.njoints)]
    return {"file": path, "tool_frame": tool[0], "joints": joints, "nq": model.nq, "configs": rows}


if __name__ == "__main__":
    main()
