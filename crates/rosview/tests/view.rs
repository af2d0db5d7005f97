//! RosView: the topics, tokens and the encoding of the cell's bus messages, decoded back with
//! cdr-encoding's deserializer into mirror structs.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use bus::{CellStatus, CompliantReference, Header, Process, RobotState, WrenchState};
use common::chain;
use dq::{UnitDualQuat, UnitQuat, Vec3};
use model::{ChainData, kinematics};
use rosview::rmw::{Attachment, Distro, gid};
use rosview::{EncodeError, RosSettings, RosView, RosViewError, TopicId, wall_stamp};
use serde::Deserialize;

#[derive(Debug, Deserialize, PartialEq)]
struct TimeD {
    sec: i32,
    nanosec: u32,
}
#[derive(Debug, Deserialize)]
struct HeaderD {
    stamp: TimeD,
    frame_id: String,
}
#[derive(Debug, Deserialize)]
struct JointStateD {
    header: HeaderD,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}
#[derive(Debug, Deserialize)]
struct PoseStampedD {
    header: HeaderD,
    position: [f64; 3],
    orientation_xyzw: [f64; 4],
}
#[derive(Debug, Deserialize)]
struct WrenchStampedD {
    header: HeaderD,
    force: [f64; 3],
    torque: [f64; 3],
}
#[derive(Debug, Deserialize)]
struct TransformStampedD {
    header: HeaderD,
    child_frame_id: String,
    translation: [f64; 3],
    rotation_xyzw: [f64; 4],
}
#[derive(Debug, Deserialize)]
struct TfD {
    transforms: Vec<TransformStampedD>,
}
#[derive(Debug, Deserialize)]
struct KeyValueD {
    key: String,
    value: String,
}
#[derive(Debug, Deserialize)]
struct StatusD {
    level: u8,
    name: String,
    message: String,
    hardware_id: String,
    values: Vec<KeyValueD>,
}
#[derive(Debug, Deserialize)]
struct DiagD {
    header: HeaderD,
    status: Vec<StatusD>,
}
#[derive(Debug, Deserialize)]
struct StringD {
    data: String,
}

fn decode<T: for<'de> Deserialize<'de>>(payload: &[u8]) -> T {
    assert_eq!(&payload[..4], &[0, 1, 0, 0]);
    let (v, used) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&payload[4..]).unwrap();
    assert_eq!(used, payload.len() - 4, "trailing bytes");
    v
}

/// Monotonic 1000.5 s; offset to a wall clock of 2025-12-17.
const MONO: u64 = 1_000_500_000_000;
const OFFSET: i64 = 1_765_980_000_000_000_000 - 1_000_000_000_000;

fn view(cell: &str) -> RosView {
    RosView::new(RosSettings::new(cell), &chain("lwr4plus.toml")).unwrap()
}

const Q: [f64; 7] = [0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2];

fn state() -> RobotState {
    let c = chain("lwr4plus.toml");
    let mut data = ChainData::new(&c);
    let x = *kinematics::forward_kinematics(&c, &mut data, &Q).unwrap();
    RobotState {
        header: Header::new(42, MONO, true),
        n: 7,
        mode: RobotState::TRACKING,
        q: Q,
        qd: [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07],
        tau: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
        pose: x.to_array(),
        ..Default::default()
    }
}

fn x_of(axis: Vec3, angle: f64, p: Vec3) -> UnitDualQuat {
    UnitDualQuat::from_axis_angle_translation(&nalgebra::Unit::new_normalize(axis), angle, &p)
}

fn reference_msg() -> CompliantReference {
    CompliantReference {
        header: Header::new(7, MONO, true),
        x: x_of(Vec3::z(), 0.5, Vec3::new(0.3, 0.0, 0.6)).to_array(),
        goal: x_of(Vec3::x(), -0.25, Vec3::new(0.3, 0.1, 0.5)).to_array(),
        ..Default::default()
    }
}

#[test]
fn topics_names_types_and_key_expressions() {
    let mut s = RosSettings::new("cell-1");
    s.domain_id = 3;
    let v = RosView::new(s.clone(), &chain("lwr4plus.toml")).unwrap();
    assert_eq!(v.namespace(), "/cell_1");
    let names: Vec<&str> = v.topics().iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "/cell_1/joint_states",
            "/cell_1/pose",
            "/cell_1/compliant_pose",
            "/cell_1/desired_pose",
            "/cell_1/wrench",
            "/tf",
            "/diagnostics",
            "/cell_1/robot_description"
        ]
    );
    for (i, t) in v.topics().iter().enumerate() {
        assert_eq!(t.id.index(), i);
    }
    let js = v.topic(TopicId::JointStates);
    assert_eq!(js.ros_type, "sensor_msgs/msg/JointState");
    assert_eq!(
        js.key_expr,
        "3/cell_1/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    );
    assert_eq!(
        v.topic(TopicId::Tf).key_expr,
        "3/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    );
    assert_eq!(
        v.topic(TopicId::RobotDescription).qos.to_keyexpr(),
        ":1:,1:,:,:,,"
    );
    assert_eq!(v.topic(TopicId::Tf).qos.to_keyexpr(), "::,100:,:,:,,");
    // Humble: the placeholder in place of every hash
    s.distro = Distro::Humble;
    let h = RosView::new(s, &chain("lwr4plus.toml")).unwrap();
    for t in h.topics() {
        assert_eq!(t.type_hash, "TypeHashNotSupported");
        assert!(
            t.key_expr.ends_with("_/TypeHashNotSupported"),
            "{}",
            t.key_expr
        );
    }
    // a leading digit gets a prefix
    assert_eq!(view("2arm").namespace(), "/cell_2arm");
}

#[test]
fn tokens_and_gids() {
    let v = view("c1");
    let zid = "0123456789abcdef0123456789abcdef";
    assert_eq!(
        v.node_token(zid, 0).unwrap(),
        format!("@ros2_lv/0/{zid}/0/0/NN/%/%c1/dqcell_gateway")
    );
    let t = v.publisher_token(TopicId::JointStates, zid, 0, 11).unwrap();
    assert_eq!(
        t,
        format!(
            "@ros2_lv/0/{zid}/0/11/MP/%/%c1/dqcell_gateway/%c1%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e/::,10:,:,:,,"
        )
    );
    assert_eq!(
        v.publisher_gid(TopicId::JointStates, zid, 0, 11).unwrap(),
        gid(&t)
    );
    assert_ne!(
        v.publisher_gid(TopicId::JointStates, zid, 0, 11).unwrap(),
        v.publisher_gid(TopicId::Pose, zid, 0, 12).unwrap()
    );
    assert!(v.node_token("not hex", 0).is_err());
}

#[test]
fn joint_states_carry_names_and_the_measured_joints() {
    let mut v = view("c1");
    let s = state();
    let e = v.encode_joint_states(&s, OFFSET).unwrap();
    assert_eq!(e.topic, TopicId::JointStates);
    assert_eq!(e.source_timestamp_ns, 1_765_980_000_500_000_000);
    let m: JointStateD = decode(e.payload);
    assert_eq!(
        m.header.stamp,
        TimeD {
            sec: 1_765_980_000,
            nanosec: 500_000_000
        }
    );
    assert_eq!(m.header.frame_id, "");
    assert_eq!(
        m.name,
        (1..=7).map(|i| format!("c1/joint_{i}")).collect::<Vec<_>>()
    );
    assert_eq!(m.position, s.q);
    assert_eq!(m.velocity, s.qd);
    assert_eq!(m.effort, s.tau);
    // fewer joints used: the sequences shorten
    let mut s3 = s;
    s3.n = 3;
    let m: JointStateD = decode(v.encode_joint_states(&s3, OFFSET).unwrap().payload);
    assert_eq!(m.name.len(), 3);
    assert_eq!(m.position, &s.q[..3]);
}

#[test]
fn poses_are_position_and_xyzw_quaternion_in_the_base() {
    let mut v = view("c1");
    let r = reference_msg();
    let m: PoseStampedD = decode(v.encode_compliant_pose(&r, OFFSET).unwrap().payload);
    assert_eq!(m.header.frame_id, "c1/base");
    let (s, c) = 0.25f64.sin_cos();
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-15);
    assert!(close(&m.position, &[0.3, 0.0, 0.6]), "{:?}", m.position);
    assert!(
        close(&m.orientation_xyzw, &[0.0, 0.0, s, c]),
        "{:?}",
        m.orientation_xyzw
    );
    let m: PoseStampedD = decode(v.encode_desired_pose(&r, OFFSET).unwrap().payload);
    let (s, c) = (-0.125f64).sin_cos();
    assert!(close(&m.position, &[0.3, 0.1, 0.5]));
    assert!(close(&m.orientation_xyzw, &[s, 0.0, 0.0, c]));
    let st = state();
    let m: PoseStampedD = decode(v.encode_measured_pose(&st, OFFSET).unwrap().payload);
    let x = UnitDualQuat::try_from_array(&st.pose).unwrap();
    let p = x.translation();
    assert!(close(&m.position, &[p.x, p.y, p.z]));
}

#[test]
fn wrench_is_the_compensated_one_in_the_control_frame() {
    let mut v = view("c1");
    let w = WrenchState {
        header: Header::new(1, MONO, true),
        raw: [9.0; 6],
        compensated: [1.0, -2.0, 3.0, 0.1, -0.2, 0.3],
        ..Default::default()
    };
    let m: WrenchStampedD = decode(v.encode_wrench(&w, OFFSET).unwrap().payload);
    assert_eq!(m.header.frame_id, "c1/control");
    assert_eq!(m.force, [1.0, -2.0, 3.0]);
    assert_eq!(m.torque, [0.1, -0.2, 0.3]);
    let mut bad = w;
    bad.compensated[4] = f64::NAN;
    assert_eq!(
        v.encode_wrench(&bad, OFFSET).unwrap_err(),
        EncodeError::NotFinite {
            topic: TopicId::Wrench,
            field: "compensated"
        }
    );
}

fn from_tf(t: &TransformStampedD) -> UnitDualQuat {
    let [x, y, z, w] = t.rotation_xyzw;
    let r = UnitQuat::new_normalize(dq::Quat::new(w, x, y, z)).unwrap();
    UnitDualQuat::from_rotation_translation(&r, &Vec3::from(t.translation))
}

#[test]
fn tf_of_a_state_poses_every_link_and_composes_to_the_model() {
    let mut settings = RosSettings::new("c1");
    let control = x_of(Vec3::y(), 0.3, Vec3::new(0.0, 0.0, 0.05));
    settings.control_in_flange = control.to_array();
    let c = chain("lwr4plus.toml");
    let mut v = RosView::new(settings, &c).unwrap();
    let s = state();
    let m: TfD = decode(v.encode_tf_state(&s, OFFSET).unwrap().payload);
    assert_eq!(m.transforms.len(), 7 + 4);
    // walk base -> link_0 -> ... -> link_7 -> tool
    let mut k = UnitDualQuat::IDENTITY;
    let mut parent = "c1/base".to_string();
    let mut data = ChainData::new(&c);
    let x = *kinematics::forward_kinematics(&c, &mut data, &Q).unwrap();
    for (i, t) in m.transforms[..9].iter().enumerate() {
        assert_eq!(t.header.frame_id, parent);
        assert_eq!(
            t.header.stamp,
            TimeD {
                sec: 1_765_980_000,
                nanosec: 500_000_000
            }
        );
        k = k * from_tf(t);
        if i <= 7 {
            assert_eq!(t.child_frame_id, format!("c1/link_{i}"));
            let want = data.joint_frame(i).unwrap();
            assert!((k.vec8() - want.vec8()).norm() < 1e-12, "link {i}");
        }
        parent = t.child_frame_id.clone();
    }
    assert_eq!(parent, "c1/tool");
    assert!((k.vec8() - x.vec8()).norm() < 1e-12);
    // end_effector is x in the base; control is x^f_c in it
    let ee = &m.transforms[9];
    assert_eq!(
        (ee.header.frame_id.as_str(), ee.child_frame_id.as_str()),
        ("c1/base", "c1/end_effector")
    );
    assert!((from_tf(ee).vec8() - x.vec8()).norm() < 1e-12);
    let ct = &m.transforms[10];
    assert_eq!(
        (ct.header.frame_id.as_str(), ct.child_frame_id.as_str()),
        ("c1/end_effector", "c1/control")
    );
    assert!((from_tf(ct).vec8() - control.vec8()).norm() < 1e-12);
    // the state's n must be the chain's
    let mut s3 = s;
    s3.n = 3;
    assert_eq!(
        v.encode_tf_state(&s3, OFFSET).unwrap_err(),
        EncodeError::JointCount { n: 3, dof: 7 }
    );
}

#[test]
fn tf_of_a_reference_carries_compliant_and_desired() {
    let mut v = view("c1");
    let r = reference_msg();
    let m: TfD = decode(v.encode_tf_reference(&r, OFFSET).unwrap().payload);
    let children: Vec<&str> = m
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();
    assert_eq!(children, ["c1/compliant", "c1/desired"]);
    assert!(m.transforms.iter().all(|t| t.header.frame_id == "c1/base"));
    assert!(
        (from_tf(&m.transforms[0]).vec8() - UnitDualQuat::try_from_array(&r.x).unwrap().vec8())
            .norm()
            < 1e-15
    );
    let mut seen = Vec::new();
    v.encode_reference(&r, OFFSET, |e| seen.push(e.topic))
        .unwrap();
    assert_eq!(
        seen,
        [TopicId::CompliantPose, TopicId::DesiredPose, TopicId::Tf]
    );
    let mut seen = Vec::new();
    v.encode_state(&state(), OFFSET, |e| seen.push((e.topic, e.payload.len())))
        .unwrap();
    assert_eq!(
        seen.iter().map(|s| s.0).collect::<Vec<_>>(),
        [TopicId::JointStates, TopicId::Pose, TopicId::Tf]
    );
}

#[test]
fn diagnostics_level_text_and_values() {
    let mut v = view("c1");
    let mut c = CellStatus {
        header: Header::new(9, MONO, true),
        state: CellStatus::HOLDING,
        cause: 0,
        limit: 1.5,
        value: 2.25,
        alive: Process::Servo.bit() | Process::Supervisor.bit(),
        ..Default::default()
    };
    c.set_text("holding: operator");
    let m: DiagD = decode(v.encode_diagnostics(&c, OFFSET).unwrap().payload);
    assert_eq!(m.header.frame_id, "");
    assert_eq!(m.status.len(), 1);
    let s = &m.status[0];
    assert_eq!(
        (
            s.level,
            s.name.as_str(),
            s.message.as_str(),
            s.hardware_id.as_str()
        ),
        (1, "dqcell: c1", "holding: operator", "c1")
    );
    let kv: Vec<(&str, &str)> = s
        .values
        .iter()
        .map(|k| (k.key.as_str(), k.value.as_str()))
        .collect();
    assert_eq!(
        kv,
        [
            ("state", "holding"),
            ("cause", "0"),
            ("cause_text", "none"),
            ("limit", "1.5"),
            ("value", "2.25"),
            ("alive", "servo,supervisor"),
            ("sequence", "9")
        ]
    );
    for (state, level) in [
        (CellStatus::STARTING, 0),
        (CellStatus::RUNNING, 0),
        (CellStatus::HOLDING, 1),
        (CellStatus::STOPPED, 2),
        (17, 3),
    ] {
        c.state = state;
        c.set_text("");
        let m: DiagD = decode(v.encode_diagnostics(&c, OFFSET).unwrap().payload);
        assert_eq!(m.status[0].level, level, "state {state}");
        if state == CellStatus::STOPPED {
            assert_eq!(m.status[0].message, "stopped");
        }
    }
    c.header.valid = 0;
    c.state = CellStatus::RUNNING;
    let m: DiagD = decode(v.encode_diagnostics(&c, OFFSET).unwrap().payload);
    assert_eq!(m.status[0].level, 3, "an invalid status is stale");
}

#[test]
fn robot_description_is_the_urdf() {
    let mut v = view("c1");
    let urdf = v.robot_description().to_string();
    let e = v.encode_robot_description(5).unwrap();
    assert_eq!(e.source_timestamp_ns, 5);
    let m: StringD = decode(e.payload);
    assert_eq!(m.data, urdf);
    assert!(urdf.contains("<robot name=\"c1\">"));
}

#[test]
fn bad_messages_are_refused_with_their_topic() {
    let mut v = view("c1");
    let mut s = state();
    s.header.valid = 0;
    for r in [
        v.encode_joint_states(&s, OFFSET).map(|_| ()),
        v.encode_measured_pose(&s, OFFSET).map(|_| ()),
        v.encode_tf_state(&s, OFFSET).map(|_| ()),
    ] {
        assert!(matches!(r, Err(EncodeError::NotValid { .. })), "{r:?}");
    }
    let mut s = state();
    s.pose[0] = 3.0;
    let e = v.encode_measured_pose(&s, OFFSET).unwrap_err();
    assert!(
        matches!(
            e,
            EncodeError::NotAPose {
                topic: TopicId::Pose,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .starts_with("pose: the pose is not a unit dual quaternion"),
        "{e}"
    );
    let mut s = state();
    s.n = 8;
    assert_eq!(
        v.encode_joint_states(&s, OFFSET).unwrap_err(),
        EncodeError::JointCount { n: 8, dof: 7 }
    );
    let mut s = state();
    s.qd[6] = f64::NAN;
    assert_eq!(
        v.encode_joint_states(&s, OFFSET).unwrap_err(),
        EncodeError::NotFinite {
            topic: TopicId::JointStates,
            field: "qd"
        }
    );
    let mut s = state();
    s.q[2] = f64::INFINITY;
    assert_eq!(
        v.encode_tf_state(&s, OFFSET).unwrap_err(),
        EncodeError::NotFinite {
            topic: TopicId::Tf,
            field: "q"
        }
    );
    // an offset that puts the stamp before 1970
    let e = v
        .encode_joint_states(&state(), -2_000_000_000_000)
        .unwrap_err();
    assert!(matches!(e, EncodeError::StampOutOfRange { .. }), "{e:?}");
}

#[test]
fn wall_stamps() {
    assert_eq!(wall_stamp(1_500_000_000, 0).unwrap().0.sec, 1);
    assert_eq!(wall_stamp(1_500_000_000, 0).unwrap().0.nanosec, 500_000_000);
    assert_eq!(wall_stamp(0, 999).unwrap().1, 999);
    assert!(wall_stamp(0, -1).is_err());
    assert!(wall_stamp(0, (i64::from(i32::MAX) + 1) * 1_000_000_000).is_err());
    assert!(wall_stamp(0, i64::from(i32::MAX) * 1_000_000_000).is_ok());
}

#[test]
fn bad_settings_are_refused() {
    let c = chain("lwr4plus.toml");
    let e = RosView::new(RosSettings::new("Bad Name"), &c).unwrap_err();
    assert!(matches!(e, RosViewError::BadCellName { .. }));
    assert!(e.to_string().contains("\"Bad Name\""), "{e}");
    let mut s = RosSettings::new("c1");
    s.domain_id = 233;
    assert_eq!(
        RosView::new(s, &c).unwrap_err(),
        RosViewError::DomainId(233)
    );
    let mut s = RosSettings::new("c1");
    s.control_in_flange = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        RosView::new(s, &c).unwrap_err(),
        RosViewError::ControlFrame(_)
    ));
}

#[test]
fn attachments_round_trip_with_the_view_gid() {
    let v = view("c1");
    let g = v.publisher_gid(TopicId::Wrench, "ab12", 0, 14).unwrap();
    let a = Attachment {
        sequence: 1,
        source_timestamp_ns: 1_765_980_000_500_000_000,
        gid: g,
    };
    assert_eq!(Attachment::from_bytes(&a.to_bytes()), Some(a));
}

#[test]
fn payload_sizes_of_the_lwr4plus() {
    // printed for docs/ros2.md (bandwidth at 100 Hz); asserted loosely so a change is seen
    let mut v = view("lwr");
    let s = state();
    let r = reference_msg();
    let mut sizes = Vec::new();
    v.encode_state(&s, OFFSET, |e| sizes.push((e.topic, e.payload.len())))
        .unwrap();
    v.encode_reference(&r, OFFSET, |e| sizes.push((e.topic, e.payload.len())))
        .unwrap();
    let w = WrenchState {
        header: Header::new(1, MONO, true),
        ..Default::default()
    };
    sizes.push((
        TopicId::Wrench,
        v.encode_wrench(&w, OFFSET).unwrap().payload.len(),
    ));
    let c = CellStatus {
        header: Header::new(1, MONO, true),
        ..Default::default()
    };
    sizes.push((
        TopicId::Diagnostics,
        v.encode_diagnostics(&c, OFFSET).unwrap().payload.len(),
    ));
    sizes.push((
        TopicId::RobotDescription,
        v.encode_robot_description(0).unwrap().payload.len(),
    ));
    for (t, n) in &sizes {
        println!("{:?}: {n} bytes", t);
    }
    let js = sizes[0].1;
    // header 16, 7 names of "lwr/joint_i" (4 + 12 each, padded), 3 x (4 + 56) doubles, padding
    assert!((250..400).contains(&js), "{js}");
}
