//! The message types: sizes, offsets, no padding, the layout hash, helpers.

mod common;

use core::mem::{align_of, offset_of, size_of};

use bus::{
    AdmittanceEnergy, AdmittanceGains, CellStatus, CompliantReference, CycleStats, FtSample, Goal,
    Header, Heartbeat, JointCommand, JointMeasurement, Layout, MAX_JOINTS, OperatorCommand,
    Process, RobotState, STATUS_TEXT_LEN, SimFault, SimPush, SupervisorCommand, TOPICS, Topic,
    Wire, WrenchState, layout_hash, monotonic_ns,
};
use common::Values;

/// The fields, in declaration order, tile the struct from byte 0 to its end with no gap.
fn assert_contiguous<T: Layout>(expected_size: usize) {
    assert_eq!(size_of::<T>(), expected_size, "{}", T::TYPE_NAME);
    assert_eq!(align_of::<T>(), 8, "{}", T::TYPE_NAME);
    assert_eq!(T::OFFSETS.len(), T::SIZES.len());
    assert_eq!(
        T::OFFSETS.len(),
        T::FIELDS.split(';').filter(|f| !f.is_empty()).count()
    );
    let mut end = 0;
    for (offset, size) in T::OFFSETS.iter().zip(T::SIZES) {
        assert_eq!(
            *offset,
            end,
            "{}: gap before the field at {offset}",
            T::TYPE_NAME
        );
        end = offset + size;
    }
    assert_eq!(end, size_of::<T>(), "{}: tail padding", T::TYPE_NAME);
}

#[test]
fn every_message_has_its_size_and_no_padding() {
    assert_contiguous::<Header>(24);
    assert_contiguous::<CycleStats>(64);
    assert_contiguous::<JointCommand>(208);
    assert_contiguous::<JointMeasurement>(152);
    assert_contiguous::<FtSample>(80);
    assert_contiguous::<RobotState>(328);
    assert_contiguous::<WrenchState>(184);
    assert_contiguous::<CompliantReference>(296);
    assert_contiguous::<Goal>(232);
    assert_contiguous::<SupervisorCommand>(32);
    assert_contiguous::<CellStatus>(152);
    assert_contiguous::<Heartbeat>(96);
    assert_contiguous::<SimPush>(80);
    assert_contiguous::<OperatorCommand>(96);
    assert_contiguous::<AdmittanceEnergy>(64);
    assert_contiguous::<AdmittanceGains>(176);
    assert_contiguous::<SimFault>(88);
    assert_contiguous::<bus::AdmittanceGainsInForce>(336);
    assert_contiguous::<bus::InnerLoopConditioning>(112);
}

#[test]
fn offsets_of_the_fields_a_peer_in_another_language_would_hard_code() {
    assert_eq!(offset_of!(Header, sequence), 0);
    assert_eq!(offset_of!(Header, timestamp_ns), 8);
    assert_eq!(offset_of!(Header, valid), 16);
    assert_eq!(offset_of!(JointCommand, n), 24);
    assert_eq!(offset_of!(JointCommand, mode), 28);
    assert_eq!(offset_of!(JointCommand, q), 32);
    assert_eq!(offset_of!(JointCommand, qd), 32 + 8 * MAX_JOINTS);
    assert_eq!(offset_of!(JointCommand, tau), 32 + 16 * MAX_JOINTS);
    assert_eq!(offset_of!(JointMeasurement, command_sequence), 144);
    assert_eq!(offset_of!(FtSample, wrench), 32);
    assert_eq!(offset_of!(RobotState, pose), 200);
    assert_eq!(offset_of!(RobotState, cycle), 264);
    assert_eq!(offset_of!(WrenchState, invalid_samples), 168);
    assert_eq!(offset_of!(WrenchState, last_error), 176);
    assert_eq!(offset_of!(CompliantReference, valid_for_ns), 216);
    assert_eq!(offset_of!(CompliantReference, goal), 224);
    assert_eq!(offset_of!(Goal, duration_s), 224);
    assert_eq!(offset_of!(CellStatus, limit), 32);
    assert_eq!(offset_of!(CellStatus, text), 48);
    assert_eq!(offset_of!(CellStatus, alive), 48 + STATUS_TEXT_LEN);
    assert_eq!(offset_of!(Heartbeat, cycle), 32);
    assert_eq!(offset_of!(SimPush, duration_s), 72);
}

#[test]
fn topics_and_type_names_are_distinct_and_namespaced() {
    let mut names: Vec<_> = TOPICS.iter().map(|t| t.name).collect();
    let mut types: Vec<_> = TOPICS.iter().map(|t| t.type_name).collect();
    let mut hashes: Vec<_> = TOPICS.iter().map(|t| t.layout_hash).collect();
    for t in &TOPICS {
        assert!(t.type_name.starts_with("dqcell::") && t.type_name.ends_with("/v1"));
        assert!(t.settings.max_subscribers >= 8);
        assert!(t.settings.buffer >= t.settings.history.max(1));
    }
    for v in [&mut names, &mut types] {
        v.sort_unstable();
        v.dedup();
        assert_eq!(v.len(), TOPICS.len());
    }
    hashes.sort_unstable();
    hashes.dedup();
    assert_eq!(hashes.len(), TOPICS.len());
}

#[test]
fn history_and_writers_per_topic() {
    // the topics before issue 18 ...
    let history: Vec<_> = TOPICS[..16]
        .iter()
        .filter(|t| t.settings.history > 0)
        .map(|t| t.name)
        .collect();
    assert_eq!(
        history,
        [
            "state",
            "reference",
            "goal",
            "supervisor/command",
            "status",
            "admittance/gains",
            "servo/status"
        ]
    );
    // ... and issue 18's: one writer each (the admittance, the servo), with history, so a late
    // reader (`cellctl gains --show`, `record`) has the last value
    for t in &TOPICS[16..] {
        assert_eq!(
            (t.settings.history, t.settings.max_publishers),
            (1, 1),
            "{}",
            t.name
        );
    }
    let many: Vec<_> = TOPICS
        .iter()
        .filter(|t| t.settings.max_publishers > 1)
        .map(|t| t.name)
        .collect();
    assert_eq!(
        many,
        [
            "goal",
            "heartbeat",
            "sim/push",
            "operator",
            "admittance/gains",
            "sim/fault"
        ]
    );
}

/// A layout change is a protocol change: every process and client tool must be rebuilt. When
/// this test fails after an intended change, update the pin (and bump `Layout::VERSION` if
/// only a meaning changed).
#[test]
fn layout_hashes_are_pinned() {
    // the fifteen topics before servo/status (issue 16) keep their layouts: every peer built
    // before it still talks to this one on them
    let combined = TOPICS[..15]
        .iter()
        .fold(0u64, |acc, t| acc.rotate_left(7) ^ t.layout_hash);
    assert_eq!(
        format!("{combined:016x}"),
        "127f88d12fbb74bc",
        "{:#?}",
        TOPICS
            .iter()
            .map(|t| (t.name, bus::format_hash(t.layout_hash)))
            .collect::<Vec<_>>()
    );
    assert_eq!(RobotState::LAYOUT_HASH, layout_hash::<RobotState>());
    // the sixteen topics before admittance/gains_in_force and servo/status (issue 18)
    let all = TOPICS[..16]
        .iter()
        .fold(0u64, |acc, t| acc.rotate_left(7) ^ t.layout_hash);
    assert_eq!(
        format!("{all:016x}"),
        "443a80206ae47a98",
        "{:#?}",
        TOPICS
            .iter()
            .map(|t| (t.name, bus::format_hash(t.layout_hash)))
            .collect::<Vec<_>>()
    );
    // issue 18: the gains in force and the inner loop's conditioning
    let all = TOPICS
        .iter()
        .fold(0u64, |acc, t| acc.rotate_left(7) ^ t.layout_hash);
    assert_eq!(
        format!("{all:016x}"),
        "39d9ccbb98501f80",
        "{:#?}",
        TOPICS
            .iter()
            .map(|t| (t.name, bus::format_hash(t.layout_hash)))
            .collect::<Vec<_>>()
    );
}

#[test]
fn hash_format_round_trips() {
    for t in &TOPICS {
        let s = bus::format_hash(t.layout_hash);
        assert_eq!(s.len(), 16);
        assert_eq!(bus::parse_hash(&s), Some(t.layout_hash));
    }
    assert_eq!(bus::parse_hash("xyz"), None);
    assert_eq!(bus::parse_hash("00000000000000000"), None);
}

#[test]
fn defaults_are_zero_and_not_valid() {
    let s = RobotState::default();
    assert_eq!(s.header, Header::new(0, 0, false));
    assert!(!s.header.is_valid());
    assert_eq!(s.q, [0.0; MAX_JOINTS]);
    assert_eq!(s.cycle, CycleStats::default());
    let c = CellStatus::default();
    assert_eq!(c.text, [0; STATUS_TEXT_LEN]);
    assert_eq!(c.text(), "");
}

#[test]
fn header_helpers() {
    let h = Header::new(5, 1_000, true);
    assert!(h.is_valid());
    assert_eq!(
        (h.sequence, h.timestamp_ns, h.valid, h.reserved),
        (5, 1_000, 1, 0)
    );
    assert!(!Header::new(5, 1_000, false).is_valid());
    assert_eq!(h.age_ns(1_500), 500);
    assert_eq!(h.age_ns(10), 0);
    let now = Header::now(1, true);
    assert!(now.timestamp_ns > 0 && now.timestamp_ns <= monotonic_ns());
}

#[test]
fn monotonic_ns_is_clock_monotonic() {
    let a = monotonic_ns();
    std::thread::sleep(std::time::Duration::from_millis(2));
    let b = monotonic_ns();
    assert!(b - a >= 2_000_000, "{a} {b}");
    // CLOCK_MONOTONIC counts from boot, the same for every process: compare with /proc/uptime,
    // which is CLOCK_BOOTTIME (equal to it unless the machine was suspended)
    if let Ok(uptime) = std::fs::read_to_string("/proc/uptime") {
        let up: f64 = uptime
            .split_whitespace()
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.0);
        let ours = monotonic_ns() as f64 * 1e-9;
        assert!(ours <= up + 1.0, "monotonic {ours} s, uptime {up} s");
    }
}

#[test]
fn all_finite_checks_every_f64() {
    let mut v = Values::new();
    let mut s = common::robot_state(&mut v);
    assert!(s.all_finite());
    s.pose[7] = f64::NAN;
    assert!(!s.all_finite());
    s.pose[7] = 0.0;
    s.qd[3] = f64::INFINITY;
    assert!(!s.all_finite());

    let mut g = common::goal(&mut v);
    assert!(g.all_finite());
    g.duration_s = f64::NEG_INFINITY;
    assert!(!g.all_finite());

    let mut r = common::compliant_reference(&mut v);
    r.ddx[0] = f64::NAN;
    assert!(!r.all_finite());

    let mut w = common::wrench_state(&mut v);
    assert!(w.all_finite());
    w.removed[5] = f64::NAN;
    assert!(!w.all_finite());

    let mut c = common::cell_status(&mut v);
    assert!(c.all_finite());
    c.value = f64::NAN;
    assert!(!c.all_finite());

    // messages without f64 fields are always finite
    assert!(common::supervisor_command(&mut v).all_finite());
    assert!(common::heartbeat(&mut v).all_finite());
    // every f64 slot of every type, one at a time
    let mut m = common::joint_command(&mut v);
    for i in 0..MAX_JOINTS {
        for field in 0..3 {
            let mut bad = m;
            [&mut bad.q, &mut bad.qd, &mut bad.tau][field][i] = f64::NAN;
            assert!(!bad.all_finite());
        }
    }
    m.n = 0;
    assert!(m.all_finite());
    let mut f = common::ft_sample(&mut v);
    f.wrench[2] = f64::NAN;
    assert!(!f.all_finite());
    let mut j = common::joint_measurement(&mut v);
    j.tau[6] = f64::INFINITY;
    assert!(!j.all_finite());
    let mut p = common::sim_push(&mut v);
    p.duration_s = f64::NAN;
    assert!(!p.all_finite());
}

#[test]
fn status_text_is_cut_at_a_char_boundary_and_nul_padded() {
    let mut s = CellStatus::default();
    assert!(s.set_text("holding: joint 3 speed"));
    assert_eq!(s.text(), "holding: joint 3 speed");
    assert_eq!(s.text[22..], [0; STATUS_TEXT_LEN - 22]);

    assert!(s.set_text("ok"));
    assert_eq!(s.text(), "ok", "a shorter text clears the old one");

    let long = "é".repeat(60); // 120 bytes
    assert!(!s.set_text(&long));
    assert_eq!(s.text(), "é".repeat(48));

    let exact = "x".repeat(STATUS_TEXT_LEN);
    assert!(s.set_text(&exact));
    assert_eq!(s.text(), exact);

    // a peer that wrote invalid UTF-8: the valid prefix
    s.text = [0; STATUS_TEXT_LEN];
    s.text[..4].copy_from_slice(b"ab\xffc");
    assert_eq!(s.text(), "ab");
}

#[test]
fn processes_round_trip_through_u32_and_name() {
    for p in Process::ALL {
        assert_eq!(Process::from_u32(p as u32), Some(p));
        assert_eq!(Process::from_name(p.name()), Some(p));
        assert_eq!(p.bit(), 1 << (p as u32));
        assert_eq!(p.to_string(), p.name());
    }
    assert_eq!(Process::Servo as u32, 0);
    assert_eq!(Process::Client as u32, 4);
    assert_eq!(Process::Gateway as u32, 5);
    assert_eq!(Process::from_u32(6), None);
    assert_eq!(Process::from_name("robot"), None);
    let h = Heartbeat {
        process: Process::Sim as u32,
        ..Heartbeat::default()
    };
    assert_eq!(h.sender(), Some(Process::Sim));
}

/// The wire form ([`bus::Wire`]) is the memory form: fields in declaration order, each at the
/// offset where the previous one ended (so a little-endian host's memory holds exactly these
/// bytes), and it reads back to the same message; a wrong length is refused.
fn wire_round_trip<T: bus::Topic>(sample: T) {
    let mut end = 0;
    for (offset, size) in T::OFFSETS.iter().zip(T::SIZES) {
        assert_eq!(
            *offset,
            end,
            "{}: a field does not start where the last ended",
            T::NAME
        );
        end += size;
    }
    assert_eq!(end, core::mem::size_of::<T>(), "{}", T::NAME);
    let bytes = sample.to_bytes();
    assert_eq!(bytes.len(), core::mem::size_of::<T>(), "{}", T::NAME);
    assert_eq!(T::from_bytes(&bytes), Some(sample), "{}", T::NAME);
    assert_eq!(
        T::from_bytes(&bytes[1..]),
        None,
        "{}: one byte short",
        T::NAME
    );
    let mut long = bytes.clone();
    long.push(0);
    assert_eq!(T::from_bytes(&long), None, "{}: one byte long", T::NAME);
}

#[test]
fn wire_bytes_are_the_memory_bytes() {
    let mut v = Values::new();
    let mut state = RobotState::default();
    *state.header_mut() = bus::Header::new(0x0102_0304_0506_0708, 42, true);
    state.q[0] = -1.25;
    state.q[6] = f64::from_bits(0x7ff8_0000_0000_0001);
    let bytes = state.to_bytes();
    // the header's sequence, little-endian, first
    assert_eq!(&bytes[..8], &[8, 7, 6, 5, 4, 3, 2, 1]);
    assert_eq!(
        RobotState::from_bytes(&bytes).map(|s| s.q[6].to_bits()),
        Some(0x7ff8_0000_0000_0001),
        "a NaN's payload is carried as it is"
    );
    wire_round_trip(common::joint_command(&mut v));
    wire_round_trip(common::joint_measurement(&mut v));
    wire_round_trip(common::ft_sample(&mut v));
    state.q[6] = 0.5;
    wire_round_trip(state);
    wire_round_trip(common::wrench_state(&mut v));
    wire_round_trip(common::compliant_reference(&mut v));
    wire_round_trip(common::goal(&mut v));
    wire_round_trip(common::supervisor_command(&mut v));
    wire_round_trip(common::cell_status(&mut v));
    wire_round_trip(common::heartbeat(&mut v));
    wire_round_trip(common::sim_push(&mut v));
    wire_round_trip(bus::OperatorCommand::default());
    wire_round_trip(bus::AdmittanceEnergy::default());
    wire_round_trip(bus::AdmittanceGains::default());
    wire_round_trip(bus::SimFault::default());
    wire_round_trip(bus::ServoStatus::default());
    let mut g = bus::AdmittanceGainsInForce {
        request_sequence: 3,
        inertia: [1.5; 6],
        ..Default::default()
    };
    assert!(g.set_text("damping: -1 is not > 0"));
    assert_eq!(g.text(), "damping: -1 is not > 0");
    wire_round_trip(g);
    wire_round_trip(bus::InnerLoopConditioning {
        cond_mass: 7677.0,
        ..Default::default()
    });
}
