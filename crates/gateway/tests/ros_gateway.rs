//! The ROS 2 view switched on in the gateway (`[gateway.ros] enabled = true`), fed from a real
//! iceoryx2 cell (a unique name), seen by a Zenoh client over TCP loopback as rmw_zenoh would
//! see it: `joint_states` on rmw_zenoh's literal Jazzy key, with the published state's q, at
//! the native view's state rate; the liveliness tokens of the domain; `robot_description`
//! reaching a late transient-local subscriber; `@info` saying so. With the view off, none of
//! it exists.
//!
//! The keys and the type hashes are written out here (rmw_zenoh's design document, rosview's
//! fixtures), not computed by the code under test. Every wait is bounded.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::{Cell, Process, RobotState};
use cellconfig::SupervisorSection;
use cellconfig::commands::Reach;
use cellconfig::gateway::RosDistro;
use dq::{UnitDualQuat, Vec3};
use gateway::ros::SkipKind;
use gateway::{Gateway, GatewayError, GatewayPlan, GoalChecks, RosPlan, RosRobot};
use model::{DescriptionSource, Robot, SerialChain};
use rosview::TopicId;
use rosview::rmw::Attachment;
use serde::Deserialize;
use zenoh::Wait as _;
use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig, RecoveryConfig};

/// The domain the tests run the view on (not the default 0: the domain must reach the keys).
const DOMAIN: u32 = 3;
/// `sensor_msgs/msg/JointState`'s RIHS01 type hash (Jazzy; rosview's fixture).
const JOINT_STATE_HASH: &str =
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
/// `std_msgs/msg/String`'s, the value printed in rmw_zenoh's design document.
const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
/// The native view's state rate in these tests (Hz).
const STATE_HZ: f64 = 100.0;
const WAIT: Duration = Duration::from_secs(10);

fn unique_cell(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "gw{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// The cell's ROS name as docs/ros2.md defines it (`-` written `_`; the names here start with
/// a letter).
fn ros_name(cell: &str) -> String {
    cell.replace('-', "_")
}

/// rmw_zenoh's key of `/<c>/joint_states` on [`DOMAIN`], Jazzy.
fn joint_states_key(cell: &str) -> String {
    format!(
        "{DOMAIN}/{}/joint_states/sensor_msgs::msg::dds_::JointState_/{JOINT_STATE_HASH}",
        ros_name(cell)
    )
}

/// rmw_zenoh's key of `/<c>/robot_description` on [`DOMAIN`], Jazzy.
fn robot_description_key(cell: &str) -> String {
    format!(
        "{DOMAIN}/{}/robot_description/std_msgs::msg::dds_::String_/{STRING_HASH}",
        ros_name(cell)
    )
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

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

fn ros_plan() -> RosPlan {
    RosPlan {
        distro: RosDistro::Jazzy,
        domain_id: DOMAIN,
        robot: Some(RosRobot {
            source: "config/robots/lwr4plus.toml".into(),
            chain: chain(),
            control_in_flange: UnitDualQuat::IDENTITY.to_array(),
        }),
    }
}

fn plan(cell: &str, port: u16, ros: Option<RosPlan>) -> GatewayPlan {
    GatewayPlan {
        enabled: true,
        file: "config/cell.toml".into(),
        cell: cell.into(),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        connect: Vec::new(),
        interface: None,
        guarded: Vec::new(),
        rates: gateway::policy::exported()
            .into_iter()
            .map(|n| (n, (n == "state").then_some(STATE_HZ)))
            .collect(),
        allow_commands: false,
        ros,
        tls: None,
        zenoh_config: None,
        goal: GoalChecks {
            reach: Reach {
                centre: Vec3::new(0.0, 0.0, 0.3105),
                radius: 0.868,
                source: "robot description",
            },
            limits: SupervisorSection::default().goal_limits(),
            source: "[supervisor] of config/cell.toml".into(),
        },
    }
}

fn client(port: u16) -> zenoh::Session {
    let c = remote::client_config(&format!("tcp/127.0.0.1:{port}")).unwrap();
    remote::open(c).unwrap()
}

type Seen = Arc<Mutex<Vec<(String, Vec<u8>, Option<Vec<u8>>)>>>;

fn subscribe(session: &zenoh::Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Seen) {
    let seen: Seen = Arc::new(Mutex::new(Vec::new()));
    let s = seen.clone();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            s.lock().unwrap().push((
                sample.key_expr().as_str().to_string(),
                sample.payload().to_bytes().into_owned(),
                sample.attachment().map(|a| a.to_bytes().into_owned()),
            ));
        })
        .wait()
        .unwrap();
    (sub, seen)
}

/// Runs the gateway for `d`, so that declarations and samples cross.
fn run_for(gateway: &mut Gateway, d: Duration) {
    let until = Instant::now() + d;
    while Instant::now() < until {
        gateway.cycle();
        std::thread::sleep(Duration::from_millis(4));
    }
}

/// The liveliness tokens under `pattern` the client finds now.
fn tokens(client: &zenoh::Session, pattern: &str) -> Vec<String> {
    let replies = client
        .liveliness()
        .get(pattern)
        .timeout(Duration::from_secs(1))
        .wait()
        .unwrap();
    let mut found = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            found.push(s.key_expr().as_str().to_string());
        }
    }
    found
}

/// The `@info` description, the gateway cycling until it answers.
fn info(gateway: &mut Gateway, client: &zenoh::Session, cell: &str) -> serde_json::Value {
    let replies = client
        .get(remote::info_key(cell))
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        gateway.cycle();
        if let Ok(Some(r)) = replies.try_recv() {
            let s = r.result().unwrap();
            return serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("no @info reply");
}

#[derive(Debug, Deserialize)]
struct TimeD {
    sec: i32,
    nanosec: u32,
}
#[derive(Debug, Deserialize)]
struct HeaderD {
    stamp: TimeD,
    #[allow(dead_code)]
    frame_id: String,
}
#[derive(Debug, Deserialize)]
struct JointStateD {
    header: HeaderD,
    name: Vec<String>,
    position: Vec<f64>,
    #[allow(dead_code)]
    velocity: Vec<f64>,
    #[allow(dead_code)]
    effort: Vec<f64>,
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

/// The servo's 1 kHz state for `d`, each with its own q (the gateway cycling every 4 ms);
/// returns the states published, by the bits of their q_1.
fn publish_states(
    states: &mut bus::Publisher<RobotState>,
    gateway: &mut Gateway,
    d: Duration,
) -> HashMap<u64, RobotState> {
    let mut published = HashMap::new();
    let start = Instant::now();
    let mut k = 0u64;
    while start.elapsed() < d {
        let mut s = RobotState {
            n: 7,
            mode: RobotState::TRACKING,
            pose: UnitDualQuat::IDENTITY.to_array(),
            ..RobotState::default()
        };
        for (j, q) in s.q.iter_mut().take(7).enumerate() {
            *q = 0.1 * j as f64 - 0.3 + 1e-5 * k as f64;
        }
        states.publish_stamped(&mut s, true).unwrap();
        published.insert(s.q[0].to_bits(), s);
        k += 1;
        if k.is_multiple_of(4) {
            gateway.cycle();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    published
}

#[test]
fn with_the_ros_view_on_a_client_sees_joint_states_at_the_state_rate_the_tokens_and_the_urdf() {
    let name = unique_cell("ros");
    let port = free_port();
    let servo = Cell::open(&name, Process::Servo).unwrap();
    let mut states = servo.publisher::<RobotState>().unwrap();
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&plan(&name, port, Some(ros_plan())), &cell).unwrap();
    let ros = gateway.ros().expect("the view is declared");
    let zid = ros.zid().to_string();
    let c = ros_name(&name);
    assert_eq!(
        ros.node_token(),
        format!("@ros2_lv/{DOMAIN}/{zid}/0/0/NN/%/%{c}/dqcell_gateway")
    );

    let remote = client(port);
    let (_sub, seen) = subscribe(&remote, &joint_states_key(&name));
    run_for(&mut gateway, Duration::from_millis(500));

    // the node's token and joint_states' publisher token, found from the client
    let deadline = Instant::now() + WAIT;
    let node = format!("@ros2_lv/{DOMAIN}/{zid}/0/0/NN/%/%{c}/dqcell_gateway");
    let publisher = format!(
        "@ros2_lv/{DOMAIN}/{zid}/0/10/MP/%/%{c}/dqcell_gateway/%{c}%joint_states/\
         sensor_msgs::msg::dds_::JointState_/{JOINT_STATE_HASH}/::,10:,:,:,,"
    );
    let found = loop {
        let found = tokens(&remote, &format!("@ros2_lv/{DOMAIN}/**"));
        if found.contains(&node) && found.contains(&publisher) {
            break found;
        }
        assert!(
            Instant::now() < deadline,
            "tokens not found in {WAIT:?}: {found:?}"
        );
        run_for(&mut gateway, Duration::from_millis(50));
    };
    // the node and its eight publishers
    let ours: Vec<&String> = found
        .iter()
        .filter(|t| t.starts_with(&format!("@ros2_lv/{DOMAIN}/{zid}/0/")))
        .collect();
    assert_eq!(ours.len(), 9, "{ours:#?}");

    // 3 s of the servo's 1 kHz state
    let published = publish_states(&mut states, &mut gateway, Duration::from_secs(3));
    run_for(&mut gateway, Duration::from_millis(500));

    let seen = seen.lock().unwrap().clone();
    assert!(seen.len() > 100, "{} joint_states samples", seen.len());
    let mut stamps = Vec::new();
    let mut last_sequence = 0;
    for (key, payload, attachment) in &seen {
        assert_eq!(key, &joint_states_key(&name));
        let js: JointStateD = decode(payload);
        assert_eq!(js.name.len(), 7);
        assert_eq!(js.name[0], format!("{c}/joint_1"));
        let s = published
            .get(&js.position[0].to_bits())
            .unwrap_or_else(|| panic!("positions {:?} were never published", js.position));
        assert_eq!(js.position, s.q[..7].to_vec(), "the published state's q");
        let a = Attachment::from_bytes(attachment.as_ref().expect("rmw_zenoh's attachment"))
            .expect("33 bytes");
        assert!(a.sequence > last_sequence, "sequences increase");
        last_sequence = a.sequence;
        let wall =
            i64::from(js.header.stamp.sec) * 1_000_000_000 + i64::from(js.header.stamp.nanosec);
        assert_eq!(a.source_timestamp_ns, wall, "the header's stamp");
        // the stamp is the state's monotonic stamp moved to the wall clock: near now
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as i64;
        assert!((now - wall).abs() < 60_000_000_000, "{wall} vs now {now}");
        stamps.push(wall);
    }
    // the rate, from the stamps (the states' own times)
    let span_s = (stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9;
    let hz = (stamps.len() - 1) as f64 / span_s;
    assert!(
        (hz - STATE_HZ).abs() <= 0.1 * STATE_HZ,
        "joint_states at {hz:.1} Hz, the state's rate is {STATE_HZ} Hz"
    );
    // the same decision as the native view's: as many joint_states as native states sent
    let native_sent = gateway
        .counts()
        .iter()
        .find(|c| c.0 == "state")
        .map(|c| c.2)
        .unwrap();
    let counters = *gateway.ros_counters().unwrap();
    assert_eq!(counters.published(TopicId::JointStates), native_sent);
    assert_eq!(counters.published(TopicId::Pose), native_sent);
    assert_eq!(counters.published(TopicId::RobotDescription), 1);
    assert_eq!(counters.skipped_total(), 0);
    assert!(
        seen.len() as u64 >= native_sent * 9 / 10,
        "{} of {native_sent} received",
        seen.len()
    );
    eprintln!(
        "joint_states: {} received of {native_sent} put at {hz:.2} Hz ({} states published)",
        seen.len(),
        published.len()
    );
    let summary = gateway.ros_summary().unwrap();
    assert!(
        summary.contains(&format!("/{c}/joint_states {native_sent}")),
        "{summary}"
    );
    assert!(summary.contains("refused 0"), "{summary}");
    assert!(summary.contains("not_finite 0"), "{summary}");

    // a state the view refuses: counted, nothing put natively-rate-limited or not
    let before = counters.skipped(SkipKind::NotFinite);
    let mut bad = RobotState {
        n: 7,
        pose: UnitDualQuat::IDENTITY.to_array(),
        ..RobotState::default()
    };
    bad.q[2] = f64::INFINITY;
    // after a silence longer than the period, the limiter admits it
    std::thread::sleep(Duration::from_millis(50));
    states.publish_stamped(&mut bad, true).unwrap();
    run_for(&mut gateway, Duration::from_millis(100));
    let counters = gateway.ros_counters().unwrap();
    assert_eq!(counters.skipped(SkipKind::NotFinite), before + 1);
    assert_eq!(counters.published(TopicId::JointStates), native_sent);

    // @info says the view is on and running
    let i = info(&mut gateway, &remote, &name);
    assert_eq!(i["ros"]["enabled"], true, "{i}");
    assert_eq!(i["ros"]["running"], true, "{i}");
    assert_eq!(i["ros"]["distro"], "jazzy", "{i}");
    assert_eq!(i["ros"]["domain_id"], DOMAIN, "{i}");
    assert_eq!(i["ros"]["node"], format!("/{c}/dqcell_gateway"), "{i}");

    // a late transient-local subscriber, as rmw_zenoh's: the URDF from the publisher's cache
    let late = client(port);
    let sub = late
        .declare_subscriber(robot_description_key(&name))
        .history(
            HistoryConfig::default()
                .detect_late_publishers()
                .max_samples(1),
        )
        .recovery(RecoveryConfig::default().heartbeat())
        .subscriber_detection()
        .wait()
        .unwrap();
    let deadline = Instant::now() + WAIT;
    let urdf = loop {
        gateway.cycle();
        if let Some(s) = sub.recv_timeout(Duration::from_millis(20)).unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "no robot_description in {WAIT:?}"
        );
    };
    let text: StringD = decode(&urdf.payload().to_bytes());
    assert!(
        text.data.contains(&format!("<robot name=\"{c}\"")),
        "{}",
        &text.data[..text.data.len().min(300)]
    );
    assert!(text.data.contains(&format!("\"{c}/joint_7\"")), "7 joints");
}

#[test]
fn with_the_ros_view_off_no_ros_key_token_or_urdf_exists() {
    let name = unique_cell("noros");
    let port = free_port();
    let servo = Cell::open(&name, Process::Servo).unwrap();
    let mut states = servo.publisher::<RobotState>().unwrap();
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&plan(&name, port, None), &cell).unwrap();
    assert!(gateway.ros().is_none());
    assert!(gateway.ros_summary().is_none());
    let remote = client(port);
    let (_all, everything) = subscribe(&remote, "**");
    let (_js, joint_states) = subscribe(&remote, &joint_states_key(&name));
    let late = client(port);
    let urdf = late
        .declare_subscriber(robot_description_key(&name))
        .history(
            HistoryConfig::default()
                .detect_late_publishers()
                .max_samples(1),
        )
        .recovery(RecoveryConfig::default().heartbeat())
        .subscriber_detection()
        .wait()
        .unwrap();
    run_for(&mut gateway, Duration::from_millis(500));
    let published = publish_states(&mut states, &mut gateway, Duration::from_secs(1));
    assert!(!published.is_empty());
    run_for(&mut gateway, Duration::from_millis(500));

    // the native view goes on (so this test could see samples at all), the ROS view does not
    let everything = everything.lock().unwrap().clone();
    assert!(
        everything
            .iter()
            .any(|(k, _, _)| k == &remote::topic_key(&name, "state")),
        "the native state was seen"
    );
    for (k, _, _) in &everything {
        assert!(k.starts_with("dqcell/"), "a key outside dqcell/: {k}");
    }
    assert!(joint_states.lock().unwrap().is_empty());
    assert!(urdf.try_recv().unwrap().is_none(), "no robot_description");
    assert_eq!(tokens(&remote, "@ros2_lv/**"), Vec::<String>::new());
    // the cell's own token is there: the query could find tokens
    assert!(!tokens(&remote, &remote::liveliness_key(&name)).is_empty());
    let i = info(&mut gateway, &remote, &name);
    assert_eq!(i["ros"], serde_json::json!({ "enabled": false }), "{i}");
}

#[test]
fn a_ros_view_that_cannot_be_built_stops_the_gateway_with_its_cause() {
    let name = unique_cell("badros");
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    // no robot given to the plan
    let mut ros = ros_plan();
    ros.robot = None;
    let Err(e) = Gateway::open(&plan(&name, free_port(), Some(ros)), &cell) else {
        panic!("opened without a robot");
    };
    assert!(matches!(e, GatewayError::Ros(_)), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("[gateway.ros]"), "{text}");
    assert!(text.contains("has no robot to describe"), "{text}");
    // a domain ROS 2 does not have (the configuration refuses it too)
    let mut ros = ros_plan();
    ros.domain_id = 300;
    let Err(e) = Gateway::open(&plan(&name, free_port(), Some(ros)), &cell) else {
        panic!("opened on domain 300");
    };
    let text = e.to_string();
    assert!(text.contains("domain_id = 300"), "{text}");
    assert!(text.contains("lwr4plus.toml"), "{text}");
}
