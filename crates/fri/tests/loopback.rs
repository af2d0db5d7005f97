//! Fault tests over loopback UDP: the remote client and the simulated cabinet on real sockets
//! (127.0.0.1, ephemeral ports), stepped in lockstep on a virtual clock so that "late" means
//! "after the next measurement was due", whatever the machine's load.

#![allow(clippy::unwrap_used, clippy::panic)]

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use fri::{
    ArmFault, CabinetArm, CabinetConfig, CabinetSim, CabinetSocket, ControlMode, FriState, JOINTS,
    JointDrive, JointSample, LWR4_MAX_JOINT_SPEED, MEASUREMENT_SIZE, MeasurementDatagram, Polled,
    QUALITY_WINDOW, Quality, RemoteClient, RemoteConfig, RemoteSocket, Target,
};

const CYCLE_NS: u64 = 1_000_000;

/// An ideal arm that records every drive and checks it is finite and within one step.
#[derive(Debug)]
struct RecordingArm {
    q: [f64; JOINTS],
    last_cmd: [f64; JOINTS],
    drives: u64,
    non_finite: u64,
    max_step_ratio: f64,
    last_tau: [f64; JOINTS],
}

impl RecordingArm {
    fn new(q: [f64; JOINTS]) -> Self {
        Self {
            q,
            last_cmd: q,
            drives: 0,
            non_finite: 0,
            max_step_ratio: 0.0,
            last_tau: [0.0; JOINTS],
        }
    }
}

impl CabinetArm for RecordingArm {
    fn sample(&self) -> JointSample {
        JointSample {
            q: self.q,
            ..JointSample::default()
        }
    }

    fn apply(&mut self, drive: &JointDrive, dt: f64) -> Result<(), ArmFault> {
        self.drives += 1;
        let (q, tau) = match drive {
            JointDrive::Position { q } => (*q, [0.0; JOINTS]),
            JointDrive::Impedance { q, tau, .. } => (*q, *tau),
        };
        if !q.iter().chain(tau.iter()).all(|v| v.is_finite()) {
            self.non_finite += 1;
            return Err(ArmFault);
        }
        for i in 0..JOINTS {
            let ratio = (q[i] - self.last_cmd[i]).abs() / (LWR4_MAX_JOINT_SPEED[i] * dt);
            self.max_step_ratio = self.max_step_ratio.max(ratio);
        }
        self.last_cmd = q;
        self.q = q;
        self.last_tau = tau;
        Ok(())
    }
}

const Q0: [f64; JOINTS] = [0.0, 0.5, 0.0, -1.2, 0.0, 0.7, 0.0];

struct Rig {
    cab: CabinetSocket<RecordingArm>,
    remote: RemoteSocket,
    t: u64,
}

fn localhost() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

impl Rig {
    fn new(control: ControlMode) -> Rig {
        // the cabinet's socket first, so that the remote knows its peer port
        let placeholder = UdpSocket::bind(localhost()).unwrap();
        let remote_addr = placeholder.local_addr().unwrap();
        drop(placeholder);
        let sim = CabinetSim::new(
            CabinetConfig {
                control,
                ..CabinetConfig::default()
            },
            RecordingArm::new(Q0),
        )
        .unwrap();
        let cab = CabinetSocket::open(localhost(), remote_addr, sim).unwrap();
        let client = RemoteClient::new(RemoteConfig::default()).unwrap();
        let remote = RemoteSocket::open(
            remote_addr,
            cab.local_addr().unwrap(),
            client,
            Some(Duration::from_millis(200)),
        )
        .unwrap();
        Rig { cab, remote, t: 0 }
    }

    /// One cabinet cycle; the remote answers at once unless `answer` is false.
    fn step(&mut self, answer: bool) -> bool {
        self.t += CYCLE_NS;
        let (_, sent) = self.cab.cycle(self.t).unwrap();
        if sent && answer {
            let t = self.t + 100_000;
            loop {
                match self.remote.poll(|| t).unwrap() {
                    Polled::Answered { .. } => break,
                    Polled::Dropped => continue,
                    Polled::Idle => panic!("the measurement did not arrive"),
                }
            }
        }
        sent
    }

    fn run(&mut self, cycles: usize) {
        for _ in 0..cycles {
            self.step(true);
        }
    }

    /// Up to PERFECT, into CMD, moving toward a target 0.3 rad away on every joint.
    fn engage(&mut self) {
        self.run(QUALITY_WINDOW as usize + 1);
        assert_eq!(self.cab.sim().quality(), Quality::Perfect);
        let c = self.remote.client_mut();
        c.set_target(Target::JointPosition(Q0.map(|q| q + 0.3)))
            .unwrap();
        c.request_command_mode(true);
        self.run(3);
        assert_eq!(self.cab.sim().state(), FriState::Cmd);
        assert_eq!(self.remote.client().state(), FriState::Cmd);
    }

    fn check_arm(&self) {
        let arm = self.cab.sim().arm();
        assert_eq!(arm.non_finite, 0);
        assert!(
            arm.max_step_ratio <= 1.0 + 1e-3,
            "a step of {} times the speed limit",
            arm.max_step_ratio
        );
        assert_eq!(self.cab.sim().stats().refused_jumps, 0);
        assert_eq!(self.cab.sim().stats().arm_faults, 0);
    }
}

#[test]
fn startup_mon_then_cmd_on_request_and_the_arm_moves_at_the_speed_limit() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.run(5);
    // the window starts full of misses: MON, not yet good enough
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    assert!(rig.cab.sim().quality() < Quality::Ok);
    rig.engage();
    rig.run(50);
    let arm = rig.cab.sim().arm();
    // 0.3 rad at 1.92 rad/s takes 157 cycles: still moving, at the limit
    assert!((arm.max_step_ratio - 1.0).abs() < 1e-3);
    assert!(arm.q[0] > Q0[0] + 0.05 && arm.q[0] < Q0[0] + 0.3);
    let s = rig.remote.client().stats();
    assert!(s.clamped > 40);
    assert_eq!(s.missing, 0);
    assert_eq!(s.answer_rate(), 1.0);
    assert_eq!(rig.cab.sim().stats().missed, 0);
    rig.run(200);
    assert!((rig.cab.sim().arm().q[6] - (Q0[6] + 0.3)).abs() < 1e-5);
    rig.check_arm();
}

#[test]
fn one_lost_measurement_keeps_cmd_with_quality_ok() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    rig.cab.lose_next(1);
    assert!(!rig.step(true));
    rig.run(1);
    assert_eq!(rig.cab.sim().state(), FriState::Cmd);
    assert_eq!(rig.cab.sim().quality(), Quality::Ok);
    assert_eq!(rig.remote.client().stats().missing, 1);
    rig.run(QUALITY_WINDOW as usize);
    assert_eq!(rig.cab.sim().quality(), Quality::Perfect);
    assert_eq!(rig.cab.sim().state(), FriState::Cmd);
    assert_eq!(rig.cab.sim().stats().drops, 0);
    rig.check_arm();
}

fn lose_and_recover(n: u32, quality_after: Quality) {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    let held_before = rig.cab.sim().commanded();
    rig.cab.lose_next(n);
    for _ in 0..n {
        assert!(!rig.step(true));
    }
    // the first measurement after the gap reports the drop
    rig.run(1);
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    assert_eq!(rig.cab.sim().quality(), quality_after);
    assert!(rig.cab.sim().drop_flagged());
    let s = *rig.remote.client().stats();
    assert_eq!(s.missing, u64::from(n));
    assert_eq!(s.drops, 1);
    assert!(
        !rig.remote.client().command_mode_requested(),
        "the client withdraws its request"
    );
    // the arm held where the last command left it (a few steps after held_before)
    let held = rig.cab.sim().commanded();
    for i in 0..JOINTS {
        assert!((held[i] - held_before[i]).abs() <= 3.0 * LWR4_MAX_JOINT_SPEED[i] * 1e-3);
    }
    // the drop flag clears once the request is withdrawn; the state stays MON
    rig.run(QUALITY_WINDOW as usize);
    assert!(!rig.cab.sim().drop_flagged());
    assert_eq!(rig.cab.sim().quality(), Quality::Perfect);
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    assert_eq!(rig.cab.sim().arm().q, held, "no motion in MON");
    // re-engaging is the caller's decision
    rig.remote.client_mut().request_command_mode(true);
    rig.run(3);
    assert_eq!(rig.cab.sim().state(), FriState::Cmd);
    rig.run(20);
    assert!(rig.cab.sim().arm().q[0] > held[0]);
    rig.check_arm();
}

#[test]
fn five_lost_measurements_drop_to_mon() {
    lose_and_recover(5, Quality::Bad);
}

#[test]
fn fifty_lost_measurements_drop_to_mon_unacceptable() {
    lose_and_recover(50, Quality::Unacceptable);
}

#[test]
fn a_burst_of_late_answers_drops_to_mon() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    // each answer leaves after the next measurement is out: one cycle late
    rig.step(false);
    for _ in 0..10 {
        rig.step(false);
        let t = rig.t;
        assert!(matches!(
            rig.remote.poll(|| t).unwrap(),
            Polled::Answered { .. }
        ));
    }
    rig.t += CYCLE_NS;
    rig.cab.cycle(rig.t).unwrap();
    let st = *rig.cab.sim().stats();
    assert!(st.late >= 10, "{st:?}");
    assert_eq!(st.drops, 1);
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    // catch up on the two measurements queued (the second one was sent in MON with the flag)
    let t = rig.t;
    for _ in 0..2 {
        assert!(matches!(
            rig.remote.poll(|| t).unwrap(),
            Polled::Answered { .. }
        ));
    }
    rig.run(2);
    assert_eq!(rig.remote.client().stats().drops, 1);
    assert!(!rig.remote.client().command_mode_requested());
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    rig.check_arm();
}

#[test]
fn datagrams_from_a_foreign_port_are_counted_and_ignored() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    // a valid measurement from another port, telling the remote the robot is elsewhere
    let intruder = UdpSocket::bind(localhost()).unwrap();
    let mut m = MeasurementDatagram::default();
    m.header.send_seq = 60_000;
    m.intf.state = FriState::Cmd;
    m.intf.quality = Quality::Perfect;
    m.data.cmd_jnt_pos = [3.0; JOINTS];
    let mut b = [0u8; MEASUREMENT_SIZE];
    m.encode(&mut b).unwrap();
    let remote_addr = rig.remote.local_addr().unwrap();
    intruder.send_to(&b, remote_addr).unwrap();
    // and a command to the cabinet from the same foreign port
    intruder
        .send_to(&[0u8; 376], rig.cab.local_addr().unwrap())
        .unwrap();
    let t = rig.t;
    assert_eq!(rig.remote.poll(|| t).unwrap(), Polled::Dropped);
    rig.run(5);
    assert_eq!(rig.remote.client().stats().foreign, 1);
    assert_eq!(rig.cab.sim().stats().foreign, 1);
    assert_eq!(rig.remote.client().stats().out_of_order, 0);
    assert_eq!(rig.cab.sim().state(), FriState::Cmd);
    assert_eq!(rig.cab.sim().quality(), Quality::Perfect);
    rig.check_arm();
}

#[test]
fn a_non_finite_target_is_refused_and_the_arm_keeps_going() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    let mut bad = Q0;
    bad[2] = f64::NAN;
    assert!(
        rig.remote
            .client_mut()
            .set_target(Target::JointPosition(bad))
            .is_err()
    );
    let mut far = Q0;
    far[0] = 1e9;
    rig.remote
        .client_mut()
        .set_target(Target::JointPosition(far))
        .unwrap();
    rig.run(20);
    assert_eq!(rig.remote.client().stats().refused_targets, 1);
    rig.check_arm();
}

#[test]
fn drives_off_echoes_and_leaves_cmd() {
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    rig.cab.sim_mut().set_drives(false);
    rig.run(3);
    assert_eq!(rig.cab.sim().state(), FriState::Mon);
    let r = rig.remote.client().last_reply().unwrap();
    assert!(!r.commanded);
    assert_eq!(
        r.command.cmd.jnt_pos,
        r.measurement.data.commanded_joint_position()
    );
    rig.check_arm();
}

#[test]
fn the_torque_path_is_joint_impedance_with_zero_stiffness() {
    let mut rig = Rig::new(ControlMode::JointImpedance);
    rig.run(QUALITY_WINDOW as usize + 1);
    let c = rig.remote.client_mut();
    c.set_target(Target::JointTorque([1.0, -2.0, 0.5, 0.0, 0.1, 0.2, -0.3]))
        .unwrap();
    c.request_command_mode(true);
    rig.run(5);
    assert_eq!(rig.cab.sim().state(), FriState::Cmd);
    let r = rig.remote.client().last_reply().unwrap();
    assert!(r.commanded);
    assert_eq!(r.command.cmd.jnt_stiffness, [0.0; JOINTS]);
    assert_eq!(rig.cab.sim().arm().last_tau[1], -2.0);
    rig.check_arm();
}

#[test]
fn a_target_set_between_receive_and_answer_answers_the_measurement_it_was_computed_from() {
    use fri::{Received, Rejected};
    let mut rig = Rig::new(ControlMode::Position);
    rig.engage();
    // the split cycle: receive, compute from the pending measurement, answer
    for k in 0..20 {
        rig.t += CYCLE_NS;
        let (tick, sent) = rig.cab.cycle(rig.t).unwrap();
        assert!(sent);
        let t = rig.t + 50_000;
        assert_eq!(rig.remote.receive(|| t).unwrap(), Received::Measurement);
        let pending = *rig.remote.client().pending().unwrap();
        assert_eq!(pending.header.send_seq, tick.seq);
        // a target one small step from where the cabinet commands now, different each cycle
        let from = pending.data.commanded_joint_position();
        let target = from.map(|v| f64::from(v) + 5e-5 * f64::from(k + 1));
        rig.remote
            .client_mut()
            .set_target(Target::JointPosition(target))
            .unwrap();
        let reply = rig.remote.answer().unwrap().unwrap();
        assert!(reply.commanded);
        assert_eq!(reply.command.header.reflected_seq, tick.seq);
        for (sent, wanted) in reply.command.cmd.jnt_pos.iter().zip(&target) {
            // the command carries this cycle's target, not the previous one
            assert!((f64::from(*sent) - wanted).abs() < 1e-6);
        }
    }
    // nothing pending: no answer is sent
    assert!(rig.remote.answer().unwrap().is_none());
    let mut out = [0u8; fri::COMMAND_SIZE];
    let mut c = RemoteClient::new(RemoteConfig::default()).unwrap();
    assert_eq!(c.answer(&mut out), Err(Rejected::NothingPending));
    assert!(!c.may_command());
    // two measurements accepted without an answer between them: the first counts unanswered
    let mut bytes = [0u8; MEASUREMENT_SIZE];
    let mut m = MeasurementDatagram::default();
    m.header.send_seq = 1;
    m.encode(&mut bytes).unwrap();
    c.accept(&bytes, 0).unwrap();
    m.header.send_seq = 2;
    m.encode(&mut bytes).unwrap();
    c.accept(&bytes, 1_000_000).unwrap();
    assert_eq!(c.stats().unanswered, 1);
    assert_eq!(c.pending().unwrap().header.send_seq, 2);
    c.answer(&mut out).unwrap();
    assert_eq!(c.stats().answered, 1);
    rig.check_arm();
}
