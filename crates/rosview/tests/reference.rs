//! The crate's type hashes, CDR bytes and GIDs against tools/reference/ros2_types.py (rosbags'
//! Jazzy type store and CDR serializer, the `xxhash` package).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use common::{reference, unhex};
use rosview::cdr::encode;
use rosview::msg::*;
use std::f64::consts::FRAC_1_SQRT_2;

fn hash_of(fixture: &serde_json::Value, name: &str) -> String {
    fixture["hashes"][name]
        .as_str()
        .unwrap_or_else(|| panic!("no hash for {name} in the fixture"))
        .to_string()
}

fn check<T: RosType>(fixture: &serde_json::Value) {
    assert_eq!(T::HASH, hash_of(fixture, T::NAME), "{}", T::NAME);
    // the DDS name is the ROS name with `::msg::dds_::` and a trailing underscore
    let (pkg, name) = T::NAME.split_once("/msg/").unwrap();
    assert_eq!(T::DDS_NAME, format!("{pkg}::msg::dds_::{name}_"));
}

#[test]
fn type_hashes_equal_rosbags_jazzy() {
    let f = reference();
    check::<Time>(&f);
    check::<Header<'_>>(&f);
    check::<RosString<'_>>(&f);
    check::<JointState<'_>>(&f);
    check::<Point>(&f);
    check::<Quaternion>(&f);
    check::<Pose>(&f);
    check::<PoseStamped<'_>>(&f);
    check::<Vector3>(&f);
    check::<Wrench>(&f);
    check::<WrenchStamped<'_>>(&f);
    check::<Transform>(&f);
    check::<TransformStamped<'_>>(&f);
    check::<TfMessage<'_>>(&f);
    check::<KeyValue<'_>>(&f);
    check::<DiagnosticStatus<'_>>(&f);
    check::<DiagnosticArray<'_>>(&f);
    assert_eq!(f["hashes"].as_object().unwrap().len(), 17);
}

#[test]
fn string_hash_equals_rmw_zenoh_design_doc() {
    // printed in rmw_zenoh's docs/design.md, key expression of the `chatter` example
    assert_eq!(
        RosString::HASH,
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    );
    assert_eq!(RosString::DDS_NAME, "std_msgs::msg::dds_::String_");
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header<'_> {
    Header {
        stamp: Time { sec, nanosec },
        frame_id,
    }
}

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn q4(x: f64, y: f64, z: f64, w: f64) -> Quaternion {
    Quaternion { x, y, z, w }
}

fn ts<'a>(
    parent: &'a str,
    child: &'a str,
    sec: i32,
    nanosec: u32,
    p: Vector3,
    r: Quaternion,
) -> TransformStamped<'a> {
    TransformStamped {
        header: header(sec, nanosec, parent),
        child_frame_id: child,
        transform: Transform {
            translation: p,
            rotation: r,
        },
    }
}

/// The messages of the fixture, built here from the same values as in ros2_types.py.
fn encoded(name: &str) -> Vec<u8> {
    let r = match name {
        "string_empty" => encode(&RosString { data: "" }),
        "string_odd" => encode(&RosString { data: "abc" }),
        "joint_state" => encode(&JointState {
            header: header(1765980000, 123456789, ""),
            name: &["j1", "joint_2x", "abc"],
            position: &[0.1, -0.2, 0.3],
            velocity: &[],
            effort: &[1.5, -2.5, 3.25],
        }),
        "joint_state_empty" => encode(&JointState::<'_, &str> {
            header: header(0, 0, "a"),
            name: &[],
            position: &[],
            velocity: &[],
            effort: &[],
        }),
        "pose_stamped" => encode(&PoseStamped {
            header: header(12, 500, "a"),
            pose: Pose {
                position: Point {
                    x: 0.5,
                    y: -0.25,
                    z: 1.0,
                },
                orientation: q4(0.0, FRAC_1_SQRT_2, 0.0, FRAC_1_SQRT_2),
            },
        }),
        "wrench_stamped" => encode(&WrenchStamped {
            header: header(7, 999999999, "cell1/tool"),
            wrench: Wrench {
                force: v3(1.0, -2.0, 3.5),
                torque: v3(0.125, 0.0, -0.5),
            },
        }),
        "tf_empty" => encode(&TfMessage { transforms: &[] }),
        "tf_two" => encode(&TfMessage {
            transforms: &[
                ts(
                    "ab",
                    "abcde",
                    3,
                    4,
                    v3(1.0, 2.0, 3.0),
                    q4(0.0, 0.0, 0.0, 1.0),
                ),
                ts(
                    "c/base",
                    "c/desired",
                    5,
                    6,
                    v3(-1.0, 0.5, 0.25),
                    q4(0.5, 0.5, 0.5, 0.5),
                ),
            ],
        }),
        "diagnostics" => encode(&DiagnosticArray {
            header: header(100, 200, ""),
            status: &[
                DiagnosticStatus {
                    level: DiagnosticStatus::ERROR,
                    name: "dqcell: c1",
                    message: "holding: wrench",
                    hardware_id: "c1",
                    values: &[
                        KeyValue {
                            key: "state",
                            value: "holding",
                        },
                        KeyValue {
                            key: "k",
                            value: "",
                        },
                    ],
                },
                DiagnosticStatus {
                    level: DiagnosticStatus::OK,
                    name: "x",
                    message: "",
                    hardware_id: "",
                    values: &[],
                },
            ],
        }),
        other => panic!("the fixture has a message {other} this test does not build"),
    };
    r.unwrap()
}

#[test]
fn cdr_bytes_equal_rosbags() {
    let f = reference();
    let messages = f["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 9);
    for m in messages {
        let name = m["name"].as_str().unwrap();
        let want = unhex(m["cdr_hex"].as_str().unwrap());
        let got = encoded(name);
        assert_eq!(got, want, "{name}: ours {got:02x?}\nrosbags {want:02x?}");
        assert_eq!(&got[..4], &[0, 1, 0, 0], "{name}: encapsulation header");
    }
}

#[test]
fn cdr_pads_a_double_after_an_odd_string() {
    // header: stamp (8 bytes), frame "a" (u32 length 2, 'a', NUL): 14 bytes after the
    // encapsulation header, then 2 bytes of padding so the first double is at offset 16
    let b = encoded("pose_stamped");
    assert_eq!(&b[4..8], &12i32.to_le_bytes());
    assert_eq!(&b[12..16], &2u32.to_le_bytes());
    assert_eq!(&b[16..20], &[b'a', 0, 0, 0]);
    assert_eq!(&b[20..28], &0.5f64.to_le_bytes());
    assert_eq!(b.len(), 4 + 16 + 7 * 8);
}

#[test]
fn gids_equal_xxh3_128_of_the_token() {
    let f = reference();
    let gids = f["gids"].as_array().unwrap();
    assert!(gids.len() >= 2);
    for g in gids {
        let token = g["token"].as_str().unwrap();
        let want = unhex(g["gid_hex"].as_str().unwrap());
        assert_eq!(rosview::rmw::gid(token).to_vec(), want, "{token}");
    }
}
