//! Publish/subscribe, events, layout refusal, node listing and cleanup, all in one process.

mod common;

use std::time::{Duration, Instant};

use bus::iceoryx2::prelude::{
    AttributeSpecifier, MessagingPattern, NodeBuilder, ServiceName, SignalHandlingMode, ipc,
};
use bus::iceoryx2::service::Service as _;
use bus::iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use bus::{
    Cell, CellOpenError, CellStatus, CompliantReference, EventError, FtSample, Goal, Heartbeat,
    JointCommand, JointMeasurement, PortError, Process, RobotState, SimPush, SupervisorCommand,
    Topic, WrenchState,
};
use common::{Values, unique_cell};

type TestResult = Result<(), Box<dyn std::error::Error>>;

fn round_trip<T: Topic>(from: &Cell, to: &Cell, msg: T) -> TestResult {
    let mut subscriber = to.subscriber::<T>()?;
    let mut publisher = from.publisher::<T>()?;
    publisher.publish(&msg)?;
    let got = subscriber.latest()?;
    assert_eq!(got, Some(msg), "{}", T::NAME);
    assert_eq!(subscriber.latest()?, None, "{}: one sample, once", T::NAME);
    // iceoryx2 knows the type by the name both sides set, not by a Rust path
    let name = ServiceName::new(&from.service_name::<T>())?;
    let details = ipc::Service::details(
        &name,
        from.node().config(),
        MessagingPattern::PublishSubscribe,
    )?
    .ok_or("service not found")?;
    let payload = details
        .static_details
        .publish_subscribe()
        .message_type_details()
        .payload;
    assert_eq!(payload.type_name().to_string(), T::TYPE_NAME);
    assert_eq!(payload.size(), core::mem::size_of::<T>());
    assert_eq!(
        bus::hash_attribute(details.static_details.attributes()),
        Some(T::LAYOUT_HASH)
    );
    Ok(())
}

#[test]
fn every_message_type_round_trips_between_two_cells() -> TestResult {
    let name = unique_cell("rt");
    let servo = Cell::open(&name, Process::Servo)?;
    let admittance = Cell::open(&name, Process::Admittance)?;
    assert_eq!(servo.name(), name);
    assert_eq!(servo.process(), Process::Servo);
    let v = &mut Values::new();
    round_trip(&servo, &admittance, common::joint_command(v))?;
    round_trip(&admittance, &servo, common::joint_measurement(v))?;
    round_trip(&servo, &admittance, common::ft_sample(v))?;
    round_trip(&servo, &admittance, common::robot_state(v))?;
    round_trip(&admittance, &servo, common::wrench_state(v))?;
    round_trip(&admittance, &servo, common::compliant_reference(v))?;
    round_trip(&servo, &admittance, common::goal(v))?;
    round_trip(&servo, &admittance, common::supervisor_command(v))?;
    round_trip(&servo, &admittance, common::cell_status(v))?;
    round_trip(&servo, &admittance, common::heartbeat(v))?;
    round_trip(&servo, &admittance, common::sim_push(v))?;
    Ok(())
}

#[test]
fn latest_returns_the_newest_after_many_publishes() -> TestResult {
    let name = unique_cell("latest");
    let servo = Cell::open(&name, Process::Servo)?;
    let client = Cell::open(&name, Process::Client)?;
    let mut subscriber = client.subscriber::<RobotState>()?;
    let mut publisher = servo.publisher::<RobotState>()?;
    let mut state = RobotState::default();
    // far more than the subscriber's buffer: the publisher never blocks, old samples go
    for i in 1..=1000u64 {
        state.q[0] = i as f64;
        let seq = publisher.publish_stamped(&mut state, true)?;
        assert_eq!(seq, i);
    }
    let newest = subscriber.latest()?.ok_or("nothing received")?;
    assert_eq!(newest.header.sequence, 1000);
    assert_eq!(newest.q[0], 1000.0);
    assert!(newest.header.is_valid());
    assert_eq!(subscriber.latest()?, None);
    Ok(())
}

#[test]
fn for_each_hands_over_every_pending_sample_in_order() -> TestResult {
    let name = unique_cell("foreach");
    let sim = Cell::open(&name, Process::Sim)?;
    let admittance = Cell::open(&name, Process::Admittance)?;
    let mut subscriber = admittance.subscriber::<FtSample>()?;
    let mut publisher = sim.publisher::<FtSample>()?;
    let buffer = FtSample::SETTINGS.buffer as u64;
    let mut sample = FtSample::default();
    for i in 1..=buffer + 5 {
        sample.sensor_sequence = i;
        publisher.publish_stamped(&mut sample, true)?;
    }
    let mut seen = Vec::new();
    let n = subscriber.for_each(|s| seen.push(s.sensor_sequence))?;
    assert_eq!(n, seen.len());
    // the oldest 5 were overwritten (safe overflow), the rest arrive in order
    assert_eq!(seen, (6..=buffer + 5).collect::<Vec<_>>());
    assert!(!subscriber.has_samples()?);
    Ok(())
}

#[test]
fn a_late_joiner_gets_the_last_value_on_history_topics() -> TestResult {
    let name = unique_cell("late");
    let supervisor = Cell::open(&name, Process::Supervisor)?;
    let mut publisher = supervisor.publisher::<CellStatus>()?;
    let mut status = CellStatus::default();
    for state in [
        CellStatus::STARTING,
        CellStatus::RUNNING,
        CellStatus::HOLDING,
    ] {
        status.state = state;
        publisher.publish_stamped(&mut status, true)?;
    }
    let client = Cell::open(&name, Process::Client)?;
    let mut subscriber = client.subscriber::<CellStatus>()?;
    // the history is handed over when the publisher next looks at its connections
    publisher.update_connections()?;
    let got = subscriber.latest()?.ok_or("the late joiner got nothing")?;
    assert_eq!(got.state, CellStatus::HOLDING);
    assert_eq!(got.header.sequence, 3);

    // without history (robot/command) a late joiner gets nothing of the past
    let servo = Cell::open(&name, Process::Servo)?;
    let mut commands = servo.publisher::<JointCommand>()?;
    commands.publish(&JointCommand::default())?;
    let sim = Cell::open(&name, Process::Sim)?;
    let mut sub = sim.subscriber::<JointCommand>()?;
    commands.update_connections()?;
    assert_eq!(sub.latest()?, None);
    Ok(())
}

#[test]
fn history_topics_are_the_ones_the_brief_names() {
    for (name, history) in [
        (RobotState::NAME, RobotState::SETTINGS.history),
        (
            CompliantReference::NAME,
            CompliantReference::SETTINGS.history,
        ),
        (Goal::NAME, Goal::SETTINGS.history),
        (SupervisorCommand::NAME, SupervisorCommand::SETTINGS.history),
        (CellStatus::NAME, CellStatus::SETTINGS.history),
    ] {
        assert_eq!(history, 1, "{name}");
    }
    for history in [
        JointCommand::SETTINGS.history,
        JointMeasurement::SETTINGS.history,
        FtSample::SETTINGS.history,
        WrenchState::SETTINGS.history,
        Heartbeat::SETTINGS.history,
        SimPush::SETTINGS.history,
    ] {
        assert_eq!(history, 0);
    }
}

fn hand_made_service(cell: &str, value: Option<&str>) -> TestResult {
    // a peer built from another version: same service name and type, another layout attribute
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let name = ServiceName::new(&bus::service_name::<RobotState>(cell))?;
    let builder = node
        .service_builder(&name)
        .publish_subscribe::<RobotState>();
    let service = match value {
        Some(v) => builder.create_with_attributes(&AttributeSpecifier::new().define(
            &AttributeKey::try_from(bus::LAYOUT_KEY)?,
            &AttributeValue::try_from(v)?,
        )?)?,
        None => builder.create()?,
    };
    let ours = Cell::open(cell, Process::Client)?;
    let refused = ours.subscriber::<RobotState>();
    let Err(PortError::IncompatibleLayout {
        service: s,
        ours: o,
        theirs,
    }) = &refused
    else {
        return Err(format!("expected IncompatibleLayout, got {refused:?}").into());
    };
    assert_eq!(s, &bus::service_name::<RobotState>(cell));
    assert_eq!(*o, RobotState::LAYOUT_HASH);
    assert_eq!(*theirs, value.and_then(bus::parse_hash));
    let message = refused
        .as_ref()
        .err()
        .map(ToString::to_string)
        .unwrap_or_default();
    assert!(message.contains(s.as_str()), "{message}");
    assert!(
        message.contains(&bus::format_hash(RobotState::LAYOUT_HASH)),
        "{message}"
    );
    match value {
        Some(v) => assert!(message.contains(v), "{message}"),
        None => assert!(message.contains("none"), "{message}"),
    }
    assert!(matches!(
        ours.publisher::<RobotState>(),
        Err(PortError::IncompatibleLayout { .. })
    ));
    drop(service);
    Ok(())
}

#[test]
fn a_peer_with_another_layout_is_refused() -> TestResult {
    hand_made_service(&unique_cell("layout"), Some("00000000deadbeef"))?;
    hand_made_service(&unique_cell("nolayout"), None)
}

#[test]
fn a_peer_with_another_type_under_the_same_name_is_refused() -> TestResult {
    let cell = unique_cell("type");
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let name = ServiceName::new(&bus::service_name::<Goal>(&cell))?;
    let _other = node
        .service_builder(&name)
        .publish_subscribe::<u64>()
        .create()?;
    let ours = Cell::open(&cell, Process::Admittance)?;
    let refused = ours.subscriber::<Goal>();
    assert!(
        matches!(
            &refused,
            Err(PortError::IncompatibleLayout { theirs: None, .. })
        ),
        "{refused:?}"
    );
    Ok(())
}

#[test]
fn invalid_cell_names_are_refused() {
    for bad in ["", "Cell", "a b", "a/b", "arm.1", "ü", &"x".repeat(33)] {
        let e = Cell::open(bad, Process::Client);
        assert!(
            matches!(&e, Err(CellOpenError::InvalidCellName { name, .. }) if name == bad),
            "{bad:?}: {e:?}"
        );
        let text = e.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(text.contains("[a-z0-9_-]"), "{text}");
        assert!(Cell::remove_stale(bad).is_err());
    }
    for good in ["a", "left-arm", "arm_2", &"x".repeat(32)] {
        assert!(bus::validate_cell_name(good).is_ok(), "{good}");
    }
}

#[test]
fn two_cells_do_not_see_each_other() -> TestResult {
    let left = unique_cell("left");
    let right = unique_cell("right");
    let left_servo = Cell::open(&left, Process::Servo)?;
    let right_servo = Cell::open(&right, Process::Servo)?;
    let left_client = Cell::open(&left, Process::Client)?;
    let right_client = Cell::open(&right, Process::Client)?;
    let mut left_sub = left_client.subscriber::<RobotState>()?;
    let mut right_sub = right_client.subscriber::<RobotState>()?;
    // one writer per cell is allowed: the two servos do not collide
    let mut left_pub = left_servo.publisher::<RobotState>()?;
    let mut right_pub = right_servo.publisher::<RobotState>()?;
    let mut state = RobotState::default();
    state.q[0] = 1.0;
    left_pub.publish(&state)?;
    state.q[0] = 2.0;
    right_pub.publish(&state)?;
    assert_eq!(left_sub.latest()?.map(|s| s.q[0]), Some(1.0));
    assert_eq!(right_sub.latest()?.map(|s| s.q[0]), Some(2.0));
    // events too
    let left_listener = left_client.listener("state")?;
    let right_notifier = right_servo.notifier("state")?;
    right_notifier.notify()?;
    assert!(!left_listener.wait(Duration::from_millis(20))?);
    Ok(())
}

#[test]
fn a_second_writer_on_a_single_writer_topic_is_refused() -> TestResult {
    let name = unique_cell("writers");
    let servo = Cell::open(&name, Process::Servo)?;
    let other = Cell::open(&name, Process::Servo)?;
    let _first = servo.publisher::<JointCommand>()?;
    let second = other.publisher::<JointCommand>();
    assert!(
        matches!(&second, Err(PortError::TooManyPublishers { max: 1, .. })),
        "{second:?}"
    );
    // heartbeat: one service, many publishers
    let mut beats = Vec::new();
    for p in [
        Process::Servo,
        Process::Admittance,
        Process::Supervisor,
        Process::Sim,
    ] {
        let _ = p;
        beats.push(servo.publisher::<Heartbeat>()?);
    }
    let supervisor = Cell::open(&name, Process::Supervisor)?;
    let mut sub = supervisor.subscriber::<Heartbeat>()?;
    for (i, (p, publisher)) in [
        Process::Servo,
        Process::Admittance,
        Process::Supervisor,
        Process::Sim,
    ]
    .into_iter()
    .zip(&mut beats)
    .enumerate()
    {
        let mut beat = Heartbeat {
            process: p as u32,
            state: Heartbeat::READY,
            ..Heartbeat::default()
        };
        beat.cycle.cycles = i as u64;
        publisher.publish_stamped(&mut beat, true)?;
    }
    let mut alive = 0u32;
    sub.for_each(|b| alive |= b.sender().map_or(0, Process::bit))?;
    assert_eq!(alive, 0b1111);
    // and enough subscribers for client tools
    let clients: Vec<_> = (0..8)
        .map(|_| supervisor.subscriber::<RobotState>())
        .collect::<Result<_, _>>()?;
    assert_eq!(clients.len(), 8);
    Ok(())
}

#[test]
fn notifier_wakes_listener() -> TestResult {
    let name = unique_cell("event");
    let servo = Cell::open(&name, Process::Servo)?;
    let sim = Cell::open(&name, Process::Sim)?;
    let listener = sim.listener("robot/command")?;
    let notifier = servo.notifier("robot/command")?;
    assert_eq!(
        listener.service(),
        format!("dqcell/{name}/event/robot/command")
    );
    assert!(!listener.try_wait()?);

    let start = Instant::now();
    assert!(!listener.wait(Duration::from_millis(30))?);
    assert!(start.elapsed() >= Duration::from_millis(25));

    assert_eq!(notifier.notify()?, 1);
    assert!(listener.wait(Duration::from_secs(5))?);
    assert!(!listener.try_wait()?, "consumed");

    // several notifications before a wait wake it once
    notifier.notify()?;
    notifier.notify()?;
    assert!(listener.try_wait()?);
    assert!(!listener.try_wait()?);

    // a wake-up from another thread while blocked
    let name2 = name.clone();
    let waker = std::thread::spawn(move || -> Result<(), String> {
        let cell = Cell::open(&name2, Process::Admittance).map_err(|e| e.to_string())?;
        let n = cell.notifier("robot/command").map_err(|e| e.to_string())?;
        std::thread::sleep(Duration::from_millis(20));
        n.notify().map(|_| ()).map_err(|e| e.to_string())
    });
    assert!(listener.wait(Duration::from_secs(5))?);
    waker.join().map_err(|_| "waker panicked")??;
    Ok(())
}

#[test]
fn invalid_event_names_are_refused() -> TestResult {
    let cell = Cell::open(&unique_cell("evname"), Process::Client)?;
    for bad in ["", "/a", "a/", "a//b", "A", "a b", &"x".repeat(65)] {
        assert!(
            matches!(cell.notifier(bad), Err(EventError::InvalidName { .. })),
            "{bad:?}"
        );
        assert!(matches!(
            cell.listener(bad),
            Err(EventError::InvalidName { .. })
        ));
    }
    Ok(())
}

#[test]
fn alive_nodes_lists_this_cell_only() -> TestResult {
    let name = unique_cell("nodes");
    let other = unique_cell("other");
    let servo = Cell::open(&name, Process::Servo)?;
    let _sim = Cell::open(&name, Process::Sim)?;
    let _elsewhere = Cell::open(&other, Process::Servo)?;
    let nodes = servo.alive_nodes()?;
    let names: Vec<_> = nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, [format!("{name}/servo"), format!("{name}/sim")]);
    assert_eq!(nodes[0].process, Some(Process::Servo));
    assert_eq!(nodes[1].process, Some(Process::Sim));
    assert!(nodes.iter().all(|n| n.pid == std::process::id() as i32));
    assert_eq!(Cell::alive_nodes_of(&name)?, nodes);
    drop(servo);
    assert_eq!(Cell::alive_nodes_of(&name)?.len(), 1);
    // nothing dead here: nothing to remove
    assert_eq!(Cell::remove_stale(&name)?.removed, 0);
    Ok(())
}

#[test]
fn ports_outlive_their_cell_and_services_go_with_the_last_port() -> TestResult {
    let name = unique_cell("drop");
    let servo = Cell::open(&name, Process::Servo)?;
    let client = Cell::open(&name, Process::Client)?;
    let mut publisher = servo.publisher::<WrenchState>()?;
    let mut subscriber = client.subscriber::<WrenchState>()?;
    drop(servo);
    drop(client);
    publisher.publish(&WrenchState::default())?;
    assert!(subscriber.latest()?.is_some());
    drop(publisher);
    drop(subscriber);
    let service = ServiceName::new(&bus::service_name::<WrenchState>(&name))?;
    let exists = ipc::Service::does_exist(
        &service,
        bus::iceoryx2::config::Config::global_config(),
        MessagingPattern::PublishSubscribe,
    )?;
    assert!(!exists, "the service is removed with its last port");
    Ok(())
}

#[test]
fn a_client_tool_keeps_a_deeper_queue_than_the_cells_processes() -> TestResult {
    let name = unique_cell("clientq");
    let servo = Cell::open(&name, Process::Servo)?;
    let admittance = Cell::open(&name, Process::Admittance)?;
    let client = Cell::open(&name, Process::Client)?;
    let mut own = admittance.subscriber::<RobotState>()?;
    let mut tool = client.subscriber::<RobotState>()?;
    let mut publisher = servo.publisher::<RobotState>()?;
    let buffer = RobotState::SETTINGS.buffer as u64;
    assert!(buffer < bus::CLIENT_BUFFER as u64);
    let sent = bus::CLIENT_BUFFER as u64 + 3;
    let mut state = RobotState::default();
    for _ in 0..sent {
        publisher.publish_stamped(&mut state, true)?;
    }
    let (mut seen_own, mut seen_tool) = (Vec::new(), Vec::new());
    own.for_each(|s| seen_own.push(s.header.sequence))?;
    tool.for_each(|s| seen_tool.push(s.header.sequence))?;
    // the process keeps its topic's buffer of the newest, the tool CLIENT_BUFFER of them
    assert_eq!(seen_own, ((sent - buffer + 1)..=sent).collect::<Vec<_>>());
    assert_eq!(
        seen_tool,
        ((sent - bus::CLIENT_BUFFER as u64 + 1)..=sent).collect::<Vec<_>>()
    );
    Ok(())
}
