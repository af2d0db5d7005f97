//! The ROS 2 view on Zenoh, seen from a second Zenoh session as rmw_zenoh would see it: two
//! peer sessions in this process over TCP loopback (multicast scouting off), the gateway's
//! listening on a free port, the "ROS side" connecting to it.
//!
//! Keys and tokens are written out here from rmw_zenoh's design document and rosview's
//! fixtures (`crates/rosview/tests/fixtures/ros2_reference.json`, the type hashes), not
//! computed by the code under test. Every wait is bounded.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus::{CellStatus, CompliantReference, Header, RobotState, WrenchState};
use dq::UnitDualQuat;
use gateway::ros::{RosPublishError, RosPublisher, SkipKind};
use model::{DescriptionSource, Robot, SerialChain};
use rosview::rmw::{Attachment, Distro};
use rosview::{EncodeError, RosSettings, RosView, TopicId};
use serde::Deserialize;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};
use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig, RecoveryConfig};

const JOINT_STATE_HASH: &str =
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
/// rmw_zenoh's key of `/lwr/joint_states` on domain 0, Jazzy.
const JOINT_STATES_KEY: &str = "0/lwr/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
/// The same on Humble.
const JOINT_STATES_KEY_HUMBLE: &str =
    "0/lwr/joint_states/sensor_msgs::msg::dds_::JointState_/TypeHashNotSupported";
/// `/lwr/robot_description` on domain 0, Jazzy.
const ROBOT_DESCRIPTION_KEY: &str = "0/lwr/robot_description/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

/// Monotonic 1000.5 s; an offset to a wall clock of 2025-12-17.
const MONO: u64 = 1_000_500_000_000;
const OFFSET: i64 = 1_765_980_000_000_000_000 - 1_000_000_000_000;
const WAIT: Duration = Duration::from_secs(10);

struct RepoRobots;

impl DescriptionSource for RepoRobots {
    fn read(&mut self, path: &str) -> Result<String, String> {
        let full = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/robots")
            .join(path);
        std::fs::read_to_string(&full).map_err(|e| format!("{}: {e}", full.display()))
    }
}

fn chain() -> SerialChain {
    match model::description::load(&mut RepoRobots, "lwr4plus.toml")
        .unwrap()
        .robot
    {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("not a serial chain"),
    }
}

fn view(distro: Distro) -> RosView {
    let mut s = RosSettings::new("lwr");
    s.distro = distro;
    RosView::new(s, &chain()).unwrap()
}

/// A free TCP port on loopback: bound to port 0, then released.
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

fn config(listen: Option<u16>, connect: Option<u16>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let ep = |p: Option<u16>| match p {
        Some(p) => format!("[\"tcp/127.0.0.1:{p}\"]"),
        None => "[]".to_string(),
    };
    c.insert_json5("listen/endpoints", &ep(listen)).unwrap();
    c.insert_json5("connect/endpoints", &ep(connect)).unwrap();
    c
}

/// The gateway's session (listening) and the ROS side's (connected to it).
fn sessions() -> (Session, u16) {
    let port = free_port();
    let gw = zenoh::open(config(Some(port), None)).wait().unwrap();
    (gw, port)
}

fn ros_side(port: u16) -> Session {
    zenoh::open(config(None, Some(port))).wait().unwrap()
}

fn state(i: u32) -> RobotState {
    let mut q = [0.0; bus::MAX_JOINTS];
    for (k, v) in q.iter_mut().take(7).enumerate() {
        *v = 0.01 * f64::from(i) + 0.1 * k as f64;
    }
    RobotState {
        header: Header::new(u64::from(i), MONO + u64::from(i) * 10_000_000, true),
        n: 7,
        mode: RobotState::TRACKING,
        q,
        pose: UnitDualQuat::IDENTITY.to_array(),
        ..Default::default()
    }
}

#[derive(Debug, Deserialize)]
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
struct WrenchStampedD {
    header: HeaderD,
    force: [f64; 3],
    torque: [f64; 3],
}
#[derive(Debug, Deserialize)]
struct StringD {
    data: String,
}

fn decode<T: for<'de> Deserialize<'de>>(payload: &[u8]) -> T {
    assert_eq!(&payload[..4], &[0, 1, 0, 0], "CDR little-endian header");
    let (v, used) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&payload[4..]).unwrap();
    assert_eq!(used, payload.len() - 4, "trailing bytes");
    v
}

fn attachment(s: &Sample) -> Attachment {
    let bytes = s.attachment().expect("an attachment").to_bytes();
    Attachment::from_bytes(&bytes).unwrap_or_else(|| panic!("not rmw_zenoh's: {bytes:?}"))
}

#[test]
fn joint_states_reach_an_rmw_zenoh_subscriber_with_sequence_stamp_and_gid() {
    let (gw, port) = sessions();
    let mut p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let sub = ros.declare_subscriber(JOINT_STATES_KEY).wait().unwrap();

    // publish until the route is up and the first sample arrives
    let deadline = Instant::now() + WAIT;
    let mut i = 0;
    let first = loop {
        assert!(Instant::now() < deadline, "no joint_states within {WAIT:?}");
        i += 1;
        p.on_state(&state(i)).unwrap();
        if let Some(s) = sub.recv_timeout(Duration::from_millis(50)).unwrap() {
            break s;
        }
    };
    // the samples that were put before the subscriber was known are lost; the first one seen
    // is one of them or the last
    let mut last = attachment(&first).sequence;
    assert!((1..=i64::from(i)).contains(&last), "{last}");
    while sub.try_recv().unwrap().is_some() {}
    let expected_gid = p
        .view()
        .publisher_gid(TopicId::JointStates, p.zid(), 0, 10)
        .unwrap();

    for k in 0..5 {
        i += 1;
        if k == 2 {
            // a non-finite joint: refused, counted, nothing put, no sequence number taken
            let mut bad = state(i);
            bad.q[3] = f64::NAN;
            let e = p.on_state(&bad).unwrap_err();
            assert!(
                matches!(
                    e,
                    RosPublishError::Encode(EncodeError::NotFinite { field: "q", .. })
                ),
                "{e}"
            );
            continue;
        }
        let s_in = state(i);
        p.on_state(&s_in).unwrap();
        let s = sub
            .recv_timeout(WAIT)
            .unwrap()
            .unwrap_or_else(|| panic!("sample {k} not received"));
        assert_eq!(s.key_expr().as_str(), JOINT_STATES_KEY);
        assert_eq!(s.encoding(), &zenoh::bytes::Encoding::default());
        let a = attachment(&s);
        assert_eq!(a.sequence, last + 1, "sequence increments by one");
        last = a.sequence;
        assert_eq!(a.gid, expected_gid);
        let wall = i64::try_from(s_in.header.timestamp_ns).unwrap() + OFFSET;
        assert_eq!(a.source_timestamp_ns, wall);
        let js: JointStateD = decode(&s.payload().to_bytes());
        assert_eq!(js.position, s_in.q[..7].to_vec());
        assert_eq!(js.velocity, vec![0.0; 7]);
        assert_eq!(js.effort, vec![0.0; 7]);
        assert_eq!(js.name.len(), 7);
        assert_eq!(js.name[0], "lwr/joint_1");
        assert_eq!(
            i64::from(js.header.stamp.sec),
            wall.div_euclid(1_000_000_000)
        );
        assert_eq!(
            i64::from(js.header.stamp.nanosec),
            wall.rem_euclid(1_000_000_000)
        );
        assert_eq!(js.header.frame_id, "");
    }
    assert!(
        sub.recv_timeout(Duration::from_millis(200))
            .unwrap()
            .is_none(),
        "the refused state put nothing"
    );
    let c = p.counters();
    assert_eq!(c.skipped(SkipKind::NotFinite), 1);
    assert_eq!(c.skipped_total(), 1);
    // all good states put on all three of their topics, the bad one on none
    let good = u64::from(i) - 1;
    assert_eq!(c.published(TopicId::JointStates), good);
    assert_eq!(c.published(TopicId::Pose), good);
    assert_eq!(c.published(TopicId::Tf), good);
    assert_eq!(c.published(TopicId::RobotDescription), 1);
    assert_eq!(i64::try_from(good).unwrap(), last);
}

/// `@ros2_lv/<domain>/<zid>/<node>/<entity>/<kind>/<enclave>/<namespace>/<node name>[/<topic>/
/// <type>/<hash>/<qos>]`, split.
fn fields(token: &str) -> Vec<&str> {
    token.split('/').collect()
}

#[test]
fn liveliness_tokens_name_the_node_and_every_publisher() {
    let (gw, port) = sessions();
    let p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let zid = gw.zid().to_string();

    let deadline = Instant::now() + WAIT;
    let tokens: Vec<String> = loop {
        assert!(
            Instant::now() < deadline,
            "tokens not all found in {WAIT:?}"
        );
        let replies = ros
            .liveliness()
            .get("@ros2_lv/0/**")
            .timeout(Duration::from_secs(1))
            .wait()
            .unwrap();
        let mut found = Vec::new();
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                found.push(s.key_expr().as_str().to_string());
            }
        }
        if found.len() >= 9 {
            break found;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(tokens.len(), 9, "{tokens:#?}");
    let mut by_entity = BTreeMap::new();
    for t in &tokens {
        let f = fields(t);
        assert_eq!(f[0], "@ros2_lv");
        assert_eq!(f[1], "0", "domain");
        assert_eq!(f[2], zid, "the session's id as ZenohId displays it");
        assert_eq!(f[3], "0", "node id");
        assert_eq!(f[6], "%", "enclave /");
        assert_eq!(f[7], "%lwr", "namespace /lwr");
        assert_eq!(f[8], "dqcell_gateway");
        by_entity.insert(f[4].parse::<u32>().unwrap(), f);
    }
    let node = &by_entity[&0];
    assert_eq!(node.len(), 9);
    assert_eq!(node[5], "NN");
    assert_eq!(
        p.node_token(),
        tokens.iter().find(|t| t.contains("/NN/")).unwrap()
    );

    // entity 10 + index, in rosview's topic order
    let expected = [
        (
            10,
            "%lwr%joint_states",
            "sensor_msgs::msg::dds_::JointState_",
            "::,10:,:,:,,",
        ),
        (
            11,
            "%lwr%pose",
            "geometry_msgs::msg::dds_::PoseStamped_",
            "::,10:,:,:,,",
        ),
        (
            12,
            "%lwr%compliant_pose",
            "geometry_msgs::msg::dds_::PoseStamped_",
            "::,10:,:,:,,",
        ),
        (
            13,
            "%lwr%desired_pose",
            "geometry_msgs::msg::dds_::PoseStamped_",
            "::,10:,:,:,,",
        ),
        (
            14,
            "%lwr%wrench",
            "geometry_msgs::msg::dds_::WrenchStamped_",
            "::,10:,:,:,,",
        ),
        (
            15,
            "%tf",
            "tf2_msgs::msg::dds_::TFMessage_",
            "::,100:,:,:,,",
        ),
        (
            16,
            "%diagnostics",
            "diagnostic_msgs::msg::dds_::DiagnosticArray_",
            "::,10:,:,:,,",
        ),
        (
            17,
            "%lwr%robot_description",
            "std_msgs::msg::dds_::String_",
            ":1:,1:,:,:,,",
        ),
    ];
    for (entity, topic, ty, qos) in expected {
        let f = &by_entity[&entity];
        assert_eq!(f.len(), 13, "{f:?}");
        assert_eq!(f[5], "MP");
        assert_eq!(f[9], topic);
        assert_eq!(f[10], ty);
        assert!(
            f[11].starts_with("RIHS01_") && f[11].len() == 7 + 64,
            "{f:?}"
        );
        assert_eq!(f[12], qos);
    }
    assert_eq!(by_entity[&10][11], JOINT_STATE_HASH);
    assert_eq!(by_entity[&17][11], STRING_HASH);
    // the GID a sample carries is XXH3-128 of the token as found on the network
    let js_token = tokens.iter().find(|t| t.contains("/0/10/MP/")).unwrap();
    assert_eq!(
        p.gid(TopicId::JointStates).unwrap(),
        rosview::rmw::gid(js_token)
    );
}

#[test]
fn a_late_transient_local_subscriber_gets_robot_description() {
    let (gw, port) = sessions();
    let p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    assert_eq!(p.counters().published(TopicId::RobotDescription), 1);
    // the ROS side starts after the URDF was put, and subscribes as rmw_zenoh's transient-local
    // reliable subscription of depth 1 does (rmw_subscription_data.cpp): an advanced
    // subscriber that detects late publishers and queries their cache, with heartbeat recovery
    let ros = ros_side(port);
    let sub = ros
        .declare_subscriber(ROBOT_DESCRIPTION_KEY)
        .history(
            HistoryConfig::default()
                .detect_late_publishers()
                .max_samples(1),
        )
        .recovery(RecoveryConfig::default().heartbeat())
        .subscriber_detection()
        .wait()
        .unwrap();
    let s = sub
        .recv_timeout(WAIT)
        .unwrap()
        .unwrap_or_else(|| panic!("no robot_description within {WAIT:?}"));
    assert_eq!(s.key_expr().as_str(), ROBOT_DESCRIPTION_KEY);
    let a = attachment(&s);
    assert_eq!(a.sequence, 1);
    assert_eq!(a.source_timestamp_ns, i64::try_from(MONO).unwrap() + OFFSET);
    assert_eq!(a.gid, p.gid(TopicId::RobotDescription).unwrap());
    let urdf: StringD = decode(&s.payload().to_bytes());
    assert_eq!(urdf.data, p.view().robot_description());
    assert!(
        urdf.data.contains("<robot name=\"lwr\""),
        "{}",
        &urdf.data[..200]
    );

    // a volatile subscriber (rmw_zenoh's default) that joins late does not get it: the cache
    // is what serves late joiners
    let plain = ros
        .declare_subscriber(ROBOT_DESCRIPTION_KEY)
        .wait()
        .unwrap();
    assert!(
        plain
            .recv_timeout(Duration::from_millis(700))
            .unwrap()
            .is_none()
    );
}

#[test]
fn every_bus_message_reaches_its_topics_and_bad_ones_are_counted() {
    let (gw, port) = sessions();
    let mut p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let sub = ros.declare_subscriber("0/**").wait().unwrap();

    let wrench = WrenchState {
        header: Header::new(3, MONO, true),
        compensated: [1.0, -2.0, 3.5, 0.1, 0.2, -0.3],
        ..Default::default()
    };
    // wait for the route with the wrench
    let deadline = Instant::now() + WAIT;
    let w = loop {
        assert!(Instant::now() < deadline, "no wrench within {WAIT:?}");
        p.on_wrench(&wrench).unwrap();
        if let Some(s) = sub.recv_timeout(Duration::from_millis(50)).unwrap() {
            break s;
        }
    };
    assert!(
        w.key_expr()
            .as_str()
            .starts_with("0/lwr/wrench/geometry_msgs::msg::dds_::WrenchStamped_/RIHS01_"),
        "{}",
        w.key_expr()
    );
    let wd: WrenchStampedD = decode(&w.payload().to_bytes());
    assert_eq!(wd.force, [1.0, -2.0, 3.5]);
    assert_eq!(wd.torque, [0.1, 0.2, -0.3]);
    assert_eq!(wd.header.frame_id, "lwr/control");
    assert_eq!(wd.header.stamp.sec, 1_765_980_000);
    assert_eq!(wd.header.stamp.nanosec, 500_000_000);
    while sub.try_recv().unwrap().is_some() {}

    let reference = CompliantReference {
        header: Header::new(4, MONO, true),
        x: UnitDualQuat::IDENTITY.to_array(),
        goal: UnitDualQuat::IDENTITY.to_array(),
        ..Default::default()
    };
    let mut status = CellStatus {
        header: Header::new(5, MONO, true),
        state: CellStatus::RUNNING,
        ..Default::default()
    };
    status.set_text("running");
    p.on_state(&state(1)).unwrap();
    p.on_reference(&reference).unwrap();
    p.on_status(&status).unwrap();

    // bad ones: nothing put
    let mut nan_wrench = wrench;
    nan_wrench.compensated[4] = f64::INFINITY;
    assert_eq!(
        p.on_wrench(&nan_wrench).unwrap_err().kind(),
        SkipKind::NotFinite
    );
    let mut not_a_pose = reference;
    not_a_pose.goal[0] = 2.0;
    assert_eq!(
        p.on_reference(&not_a_pose).unwrap_err().kind(),
        SkipKind::NotAPose
    );
    let mut invalid = state(2);
    invalid.header.valid = 0;
    assert_eq!(p.on_state(&invalid).unwrap_err().kind(), SkipKind::NotValid);

    let mut got = Vec::new();
    while got.len() < 7 {
        match sub.recv_timeout(WAIT).unwrap() {
            Some(s) => got.push(s),
            None => panic!("only {} samples: {got:?}", got.len()),
        }
    }
    assert!(
        sub.recv_timeout(Duration::from_millis(200))
            .unwrap()
            .is_none(),
        "the refused messages put nothing"
    );
    let topic_of = |s: &Sample| {
        let k = s.key_expr().as_str();
        let parts: Vec<&str> = k.split('/').collect();
        // domain, the topic's chunks, type, hash
        parts[1..parts.len() - 2].join("/")
    };
    let topics: Vec<String> = got.iter().map(topic_of).collect();
    assert_eq!(
        topics,
        [
            "lwr/joint_states",
            "lwr/pose",
            "tf",
            "lwr/compliant_pose",
            "lwr/desired_pose",
            "tf",
            "diagnostics"
        ]
    );
    // /tf's sequence counts both of its sources
    assert_eq!(
        attachment(&got[2]).sequence + 1,
        attachment(&got[5]).sequence
    );
    let c = p.counters();
    assert_eq!(c.skipped(SkipKind::NotFinite), 1);
    assert_eq!(c.skipped(SkipKind::NotAPose), 1);
    assert_eq!(c.skipped(SkipKind::NotValid), 1);
    assert_eq!(c.skipped_total(), 3);
    assert_eq!(c.published(TopicId::Tf), 2);
    assert_eq!(c.published(TopicId::Diagnostics), 1);
    assert_eq!(c.published(TopicId::CompliantPose), 1);
}

#[test]
fn a_humble_view_publishes_without_type_hashes() {
    let (gw, port) = sessions();
    let mut p = RosPublisher::declare(&gw, view(Distro::Humble), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let sub = ros
        .declare_subscriber(JOINT_STATES_KEY_HUMBLE)
        .wait()
        .unwrap();
    let deadline = Instant::now() + WAIT;
    let s = loop {
        assert!(Instant::now() < deadline, "no joint_states within {WAIT:?}");
        p.on_state(&state(1)).unwrap();
        if let Some(s) = sub.recv_timeout(Duration::from_millis(50)).unwrap() {
            break s;
        }
    };
    let js: JointStateD = decode(&s.payload().to_bytes());
    assert_eq!(js.position, state(1).q[..7].to_vec());
    assert!(p.node_token().ends_with("/NN/%/%lwr/dqcell_gateway"));
}

#[test]
fn a_wrong_clock_offset_is_refused_at_declaration() {
    let (gw, _port) = sessions();
    let e = RosPublisher::declare(&gw, view(Distro::Jazzy), -2 * OFFSET, MONO).unwrap_err();
    assert!(e.to_string().contains("outside 1970..2038"), "{e}");
}

/// A log sink shared with the test.
#[derive(Clone, Default)]
struct Sink(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for Sink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn refusals_are_logged_once_per_kind_and_all_counted() {
    let (gw, _port) = sessions();
    let mut p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let sink = Sink::default();
    let writer = sink.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_ansi(false)
        .with_max_level(tracing::Level::WARN)
        .with_writer(move || writer.clone())
        .finish();
    tracing::subscriber::with_default(subscriber, || {
        for i in 0..5 {
            let mut bad = state(i);
            bad.qd[1] = f64::NAN;
            assert_eq!(p.on_state(&bad).unwrap_err().kind(), SkipKind::NotFinite);
        }
        for i in 0..3 {
            let mut w = WrenchState {
                header: Header::new(i, MONO, false),
                ..Default::default()
            };
            w.compensated[0] = 1.0;
            assert_eq!(p.on_wrench(&w).unwrap_err().kind(), SkipKind::NotValid);
        }
        // a good one in between changes nothing
        p.on_state(&state(9)).unwrap();
        let mut bad = state(10);
        bad.tau[0] = f64::NEG_INFINITY;
        assert_eq!(p.on_state(&bad).unwrap_err().kind(), SkipKind::NotFinite);
    });
    let log = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
    let ours: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("ROS 2 view: message not published"))
        .collect();
    assert_eq!(ours.len(), 2, "{log}");
    assert!(ours.iter().all(|l| l.contains("WARN")), "{log}");
    assert!(ours[0].contains("joint_states: qd is not finite"), "{log}");
    assert!(
        ours[1].contains("wrench: the bus message is marked invalid"),
        "{log}"
    );
    let c = p.counters();
    assert_eq!(c.skipped(SkipKind::NotFinite), 6);
    assert_eq!(c.skipped(SkipKind::NotValid), 3);
    assert_eq!(c.published(TopicId::JointStates), 1);
    assert_eq!(c.published(TopicId::Wrench), 0);
}

#[test]
fn a_remote_subscriber_that_stops_reading_never_holds_the_gateway_up() {
    let port = free_port();
    let mut c = config(Some(port), None);
    // a "block" put would wait 2 minutes for the stuck reader before Zenoh closed the link
    // (5 s by default): only "drop" gets through the burst below before the watchdog
    c.insert_json5(
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        "120000000",
    )
    .unwrap();
    let gw = zenoh::open(c).wait().unwrap();
    let mut p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let live = ros.declare_subscriber(JOINT_STATES_KEY).wait().unwrap();
    let deadline = Instant::now() + WAIT;
    while live
        .recv_timeout(Duration::from_millis(50))
        .unwrap()
        .is_none()
    {
        assert!(Instant::now() < deadline, "no route within {WAIT:?}");
        p.on_state(&state(0)).unwrap();
    }
    let before = p.counters().published(TopicId::JointStates);
    // a subscriber to everything that never reads: its queue fills, then the ROS side's
    // session stops reading the connection, then the gateway's send queue fills
    let _stuck = ros.declare_subscriber("0/**").wait().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    const N: u32 = 3000;
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let worker = std::thread::spawn(move || {
        for i in 0..N {
            p.on_state(&state(i)).unwrap();
        }
        done_tx.send(()).unwrap();
        p
    });
    // a watchdog, not a time limit on the gateway: with congestion control "block" this would
    // wait for the stuck reader
    assert!(
        done_rx.recv_timeout(Duration::from_secs(60)).is_ok(),
        "on_state blocked behind a subscriber that does not read"
    );
    let p = worker.join().unwrap();
    // every put returned; what the network could not take was dropped
    assert_eq!(
        p.counters().published(TopicId::JointStates),
        before + u64::from(N)
    );
    let mut received = 0;
    while live.try_recv().unwrap().is_some() {
        received += 1;
    }
    assert!(received < N, "{received} of {N}: the reader was not stuck");
}

/// Not a check: the cost of one state (three topics encoded and put) with a remote subscriber
/// taking every topic, what arrives of a burst, and the same with a remote subscriber that
/// stops reading (its queue full: congestion control drop must keep the gateway going).
/// `cargo test -p gateway --test ros_view -- --ignored --nocapture cost`.
#[test]
#[ignore = "a measurement, printed"]
fn cost_of_a_state() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let (gw, port) = sessions();
    let mut p = RosPublisher::declare(&gw, view(Distro::Jazzy), OFFSET, MONO).unwrap();
    let ros = ros_side(port);
    let js = Arc::new(AtomicU64::new(0));
    let every = Arc::new(AtomicU64::new(0));
    let (js2, every2) = (js.clone(), every.clone());
    let _sub = ros
        .declare_subscriber(JOINT_STATES_KEY)
        .callback(move |_| {
            js2.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let _all = ros
        .declare_subscriber("0/**")
        .callback(move |_| {
            every2.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let deadline = Instant::now() + WAIT;
    while js.load(Ordering::Relaxed) == 0 {
        assert!(Instant::now() < deadline);
        p.on_state(&state(0)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let run = |p: &mut RosPublisher, label: &str, n: u32, pause: Option<Duration>| {
        std::thread::sleep(Duration::from_millis(300));
        let (js0, every0) = (js.load(Ordering::Relaxed), every.load(Ordering::Relaxed));
        let mut times = Vec::with_capacity(n as usize);
        let start = Instant::now();
        for i in 0..n {
            let s = state(i);
            let t0 = Instant::now();
            p.on_state(&s).unwrap();
            times.push(t0.elapsed());
            if let Some(d) = pause {
                std::thread::sleep(d);
            }
        }
        let wall = start.elapsed();
        std::thread::sleep(Duration::from_millis(500));
        times.sort();
        let q = |f: f64| times[((times.len() as f64 - 1.0) * f) as usize].as_secs_f64() * 1e6;
        println!(
            "{label}: {n} states in {:.0} ms, on_state p50 {:.1} us, p99 {:.1} us, max {:.1} us; \
             received: joint_states {}, all topics {} of {}",
            wall.as_secs_f64() * 1e3,
            q(0.5),
            q(0.99),
            q(1.0),
            js.load(Ordering::Relaxed) - js0,
            every.load(Ordering::Relaxed) - every0,
            3 * n
        );
    };
    run(&mut p, "burst", 5000, None);
    run(&mut p, "1 kHz", 2000, Some(Duration::from_millis(1)));
    // a remote subscriber that never reads: its queue (256) fills, Zenoh's reader blocks
    let _stuck = ros.declare_subscriber("0/**").wait().unwrap();
    run(
        &mut p,
        "stuck subscriber, 1 kHz",
        2000,
        Some(Duration::from_millis(1)),
    );
}
