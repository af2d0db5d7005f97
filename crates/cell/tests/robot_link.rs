//! The robot-link conformance suite: the same scenarios against every [`RobotLink`] the plan can
//! choose (FRI, periodic shared memory, lockstep shared memory), each scenario written once over
//! a test-side robot ([`Peer`]), one peer per link:
//!
//! - FRI: the project's simulated cabinet ([`fri::CabinetSim`], the state machine that
//!   `fri::CabinetSocket` wraps) with a test arm, on a loopback socket of the suite's own, so that
//!   it reads every command it gets and can put on the wire what the project's cabinet never
//!   would (a NaN, a short datagram);
//! - periodic and lockstep: a test simulator on a cell of its own name (process id and test),
//!   publishing `JointMeasurement`, subscribing `JointCommand` and, in lockstep, notifying
//!   `measurement` and listening on `command`, stepping as `LockstepMirror` does (a cycle it got
//!   no command for is said again).
//!
//! Every cycle runs in the test's thread in the order the servo runs it (the peer sends, the link
//! receives, the servo answers, the peer reads what reached the robot), so nothing depends on two
//! threads' timing; every wait is bounded (the links' own waits, the peer's read timeout, a
//! deadline on every loop) and a watchdog aborts a test that hangs anyway.
//!
//! The scenarios (issue 15, `docs/cell.md`, "The robot link"): the first measurement (in
//! position and in torque mode), a dropped command, the robot refusing commands, a measurement
//! that is not finite or of the wrong size, the peer gone and back.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::net::{SocketAddr, UdpSocket};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus::{Cell, Header, JointCommand, JointMeasurement, Process};
use cell::link::{self, LinkOpenError, Measurement, Pace, Received, RobotLink};
use cell::plan::{Overrides, Plan};
use fri::{
    CabinetArm, CabinetConfig, CabinetSim, CommandDatagram, CommandFlags, ControlMode, JointDrive,
    JointSample, MEASUREMENT_SIZE, MeasurementDatagram,
};
use model::{ChainData, SerialChain};

/// The LWR4+'s joints.
const N: usize = 7;
/// Where the test arm starts (rad).
const Q0: [f64; N] = [0.1, 0.5, 1.2, -1.4, 0.3, 0.6, -0.2];
/// The test arm's measured torques (N m).
const TAU_MSR: [f64; N] = [0.5, -1.5, 0.25, 2.0, -0.125, 0.75, 0.0625];
/// The FRI test arm's tracking error in joint-position control (rad): it measures this much
/// beyond the position the cabinet commands, so that the commanded and the measured position
/// differ.
const TRACKING_ERROR: f64 = 5e-4;
/// How long the FRI peer waits for the link's answer to a measurement (the link sent it before
/// the peer looks, so this only bounds a link that does not answer).
const ANSWER_WAIT: Duration = Duration::from_secs(1);
/// The longest a loop waits for a condition (the FRI link's re-arm after a drop, a loaded
/// machine).
const DEADLINE: Duration = Duration::from_secs(60);
/// A test still running after this long has hung: the watchdog aborts the run.
const WATCHDOG: Duration = Duration::from_secs(600);
/// The FRI datagram's byte offset of `data.msr_jnt_pos` (`docs/fri.md`).
const MSR_JNT_POS_OFFSET: usize = 216;
/// The joint the faulty measurements spoil.
const BAD_JOINT: usize = 2;

/// The three links.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Fri,
    Periodic,
    Lockstep,
}

impl Kind {
    fn tag(self) -> &'static str {
        match self {
            Kind::Fri => "fri",
            Kind::Periodic => "shm",
            Kind::Lockstep => "lock",
        }
    }

    fn pace(self) -> Pace {
        match self {
            Kind::Fri => Pace::Robot,
            Kind::Periodic => Pace::Servo,
            Kind::Lockstep => Pace::Simulator,
        }
    }

    /// What reaches the robot when the servo answers a measurement the link took with nothing,
    /// or while the robot does not take commands: FRI answers every measurement, with the
    /// cabinet's own commanded position; the shared-memory links publish nothing.
    fn no_command(self) -> Got {
        match self {
            Kind::Fri => Got::Echo,
            Kind::Periodic | Kind::Lockstep => Got::Nothing,
        }
    }
}

/// Aborts the test binary when a test runs longer than [`WATCHDOG`] (dropping it disarms it).
struct Watchdog {
    _disarm: mpsc::Sender<()>,
}

impl Watchdog {
    fn arm(what: String) -> Watchdog {
        let (tx, rx) = mpsc::channel::<()>();
        std::thread::spawn(move || {
            if rx.recv_timeout(WATCHDOG) == Err(mpsc::RecvTimeoutError::Timeout) {
                eprintln!("robot_link: {what} still running after {WATCHDOG:?}: hung, aborting");
                std::process::abort();
            }
        });
        Watchdog { _disarm: tx }
    }
}

// ----------------------------------------------------------------------------------------------
// the plan

fn repo_config() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml").to_string()
}

/// The shipped configuration for `kind` under cell `name`: the sensor on shared memory, no
/// real-time settings (the link applies them to the test's thread), FRI on `local`/`cabinet`
/// and re-armed 0.1 s after a drop; in torque mode with TPID. Its relative paths resolve beside
/// the shipped file.
fn plan(kind: Kind, name: &str, torque: bool, local: SocketAddr, cabinet: SocketAddr) -> Plan {
    let file = repo_config();
    let text = std::fs::read_to_string(&file).unwrap();
    let mut text = text
        .replace("name = \"lwr\"", &format!("name = \"{name}\""))
        .replace("sensor = \"netft\"", "sensor = \"shm\"")
        .replace("127.0.0.1:49938", &local.to_string())
        .replace("127.0.0.1:49939", &cabinet.to_string())
        .replace("rearm_after_s = 1.0", "rearm_after_s = 0.1")
        .replace("priority = 80\n", "")
        .replace("lock_memory = true\n", "");
    match kind {
        Kind::Fri => {}
        Kind::Periodic => text = text.replace("link = \"fri\"", "link = \"shm\""),
        Kind::Lockstep => {
            text = text
                .replace("link = \"fri\"", "link = \"shm\"")
                .replace("lockstep = false", "lockstep = true");
        }
    }
    if torque {
        let start = text.find("[servo.inner]\n").unwrap();
        let end = text.find("[servo.rt]\n").unwrap();
        text.replace_range(
            start..end,
            "[servo.inner]\ncontroller = \"tpid\"\nkp = 100.0\nkd = 20.0\nki = 0.0\n\n",
        );
    }
    let plan = Plan::from_text(&file, &text, &Overrides::default())
        .unwrap_or_else(|e| panic!("the suite's plan for {kind:?}: {e}"));
    assert_eq!(plan.chain.dof(), N);
    assert_eq!(plan.servo.inner.is_torque(), torque);
    plan
}

fn free_port() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
}

// ----------------------------------------------------------------------------------------------
// the robot side

/// How a measurement goes out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sent {
    /// As the robot measures it.
    Good,
    /// A joint not finite. FRI: the test arm reports a NaN; the project's cabinet refuses to
    /// encode it (asserted), so the peer puts it on the wire past the encoder, as a faulty
    /// cabinet would.
    NotFinite,
    /// The wrong number of joints. Shared memory: `n` = 6; FRI (seven joints by format): a
    /// datagram four bytes short.
    WrongSize,
}

/// What reached the robot in answer to a measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Got {
    /// No answer at all (shared memory: no command; FRI: no datagram).
    Nothing,
    /// FRI: an answer echoing the position the cabinet commands itself (no command).
    Echo,
    /// Joint positions (rad).
    Position([f64; N]),
    /// Joint torques (N m), the cabinet's gravity compensation included for FRI.
    Torque([f64; N]),
}

/// The robot's side of a link, as the suite drives it.
trait Peer {
    /// The next measurement goes out (lockstep: the next cycle if the last one was answered,
    /// the same cycle again if not); the joints it carries, `None` when nothing went out.
    fn send(&mut self, how: Sent) -> Option<[f64; N]>;
    /// The last measurement again although it was answered: lockstep, cycle k said again (the
    /// simulator missed the command); FRI, the same datagram twice on the wire. `false` where
    /// the link has no such thing (periodic: every period's measurement is new to it).
    fn repeat(&mut self) -> bool;
    /// What reached the robot in answer to the last measurement.
    fn received(&mut self) -> Got;
    /// Where the robot holds while it does not take commands: FRI, the position the cabinet
    /// commands (in the last measurement); shared memory, the joints last measured.
    fn hold(&self) -> [f64; N];
    /// The robot stops taking commands (FRI: drives off; shared memory: measurements marked
    /// invalid), or takes them again.
    fn refuse_commands(&mut self, refuse: bool);
    /// The peer goes away (FRI: its measurements are lost on the wire, the cabinet ticking on;
    /// shared memory: the simulator's node and ports are gone).
    fn go_away(&mut self);
    /// And comes back.
    fn come_back(&mut self);
}

fn first7(v: &[f64]) -> [f64; N] {
    core::array::from_fn(|i| v[i])
}

fn f64s(v: &[f32; N]) -> [f64; N] {
    v.map(f64::from)
}

/// The FRI test arm: joint-position control puts it at the commanded position plus
/// [`TRACKING_ERROR`]; joint impedance leaves it where it is (a stiff arm; the torques are what
/// the suite reads, on the wire). `nan` makes it report a NaN joint.
#[derive(Debug)]
struct TestArm {
    q: [f64; N],
    nan: bool,
}

impl CabinetArm for TestArm {
    fn sample(&self) -> JointSample {
        let mut s = JointSample {
            q: self.q,
            tau: TAU_MSR,
            ..JointSample::default()
        };
        if self.nan {
            s.q[BAD_JOINT] = f64::NAN;
        }
        s
    }

    fn apply(&mut self, drive: &JointDrive, _dt: f64) -> Result<(), fri::ArmFault> {
        if let JointDrive::Position { q } = drive {
            self.q = q.map(|v| v + TRACKING_ERROR);
        }
        Ok(())
    }
}

/// The FRI peer: the simulated cabinet on a loopback socket, sending to the link's address.
struct FriPeer {
    sim: CabinetSim<TestArm>,
    socket: UdpSocket,
    link: SocketAddr,
    chain: SerialChain,
    data: ChainData,
    out: [u8; MEASUREMENT_SIZE],
    /// The last datagram on the wire (for a repeat).
    wire: Vec<u8>,
    /// The last well-formed measurement sent.
    sent: Option<MeasurementDatagram>,
    gone: bool,
}

impl FriPeer {
    fn new(plan: &Plan, socket: UdpSocket, link: SocketAddr) -> FriPeer {
        let control = if plan.servo.inner.is_torque() {
            ControlMode::JointImpedance
        } else {
            ControlMode::Position
        };
        let sim = CabinetSim::new(
            CabinetConfig {
                cycle_s: 0.001,
                control,
                ..CabinetConfig::default()
            },
            TestArm { q: Q0, nan: false },
        )
        .unwrap();
        socket.set_read_timeout(Some(ANSWER_WAIT)).unwrap();
        FriPeer {
            sim,
            socket,
            link,
            chain: plan.chain.clone(),
            data: ChainData::new(&plan.chain),
            out: [0; MEASUREMENT_SIZE],
            wire: Vec::new(),
            sent: None,
            gone: false,
        }
    }

    fn tick(&mut self) {
        self.sim
            .tick(bus::monotonic_ns(), &mut self.out)
            .expect("the cabinet's tick");
    }

    /// What the command datagram `c`, answering the last measurement sent, carries to the arm.
    fn read(&mut self, c: &CommandDatagram) -> Got {
        let m = self.sent.expect("an answer to a measurement the peer sent");
        assert_eq!(
            c.header.reflected_seq, m.header.send_seq,
            "the answer reflects the last well-formed measurement"
        );
        let flags = c.cmd.flags;
        if flags.contains(CommandFlags::JOINT_TORQUE) {
            // the cabinet adds gravity itself in joint-impedance control: the joint gets
            // add_jnt_trq + g(q)
            let q = f64s(&m.data.msr_jnt_pos);
            let g = model::dynamics::gravity(&self.chain, &mut self.data, &q).unwrap();
            let tau: [f64; N] = core::array::from_fn(|i| f64::from(c.cmd.add_jnt_trq[i]) + g[i]);
            return Got::Torque(tau);
        }
        assert_eq!(flags.0, CommandFlags::JOINT_POSITION, "flags {flags:?}");
        if c.cmd.jnt_pos == m.data.commanded_joint_position() {
            Got::Echo
        } else {
            Got::Position(f64s(&c.cmd.jnt_pos))
        }
    }
}

impl Peer for FriPeer {
    fn send(&mut self, how: Sent) -> Option<[f64; N]> {
        if how == Sent::NotFinite {
            // the project's cabinet never puts a NaN on the wire
            self.sim.arm_mut().nan = true;
            let refused = self.sim.tick(bus::monotonic_ns(), &mut self.out);
            assert!(
                matches!(refused, Err(fri::TickError::Unencodable(_))),
                "the cabinet encoded a NaN joint: {refused:?}"
            );
            self.sim.arm_mut().nan = false;
        }
        self.tick();
        if self.gone {
            return None;
        }
        let good = MeasurementDatagram::decode(&self.out).unwrap();
        let q = f64s(&good.data.msr_jnt_pos);
        self.wire = self.out.to_vec();
        match how {
            Sent::Good => self.sent = Some(good),
            Sent::NotFinite => {
                let at = MSR_JNT_POS_OFFSET + 4 * BAD_JOINT;
                assert_eq!(
                    self.wire[at..at + 4],
                    (q[BAD_JOINT] as f32).to_le_bytes(),
                    "msr_jnt_pos is at {MSR_JNT_POS_OFFSET}"
                );
                self.wire[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
            }
            Sent::WrongSize => {
                self.wire.truncate(MEASUREMENT_SIZE - 4);
            }
        }
        self.socket.send_to(&self.wire, self.link).unwrap();
        Some(q)
    }

    fn repeat(&mut self) -> bool {
        self.socket.send_to(&self.wire, self.link).unwrap();
        true
    }

    fn received(&mut self) -> Got {
        let mut rx = [0u8; 2048];
        let until = Instant::now() + ANSWER_WAIT;
        while Instant::now() < until {
            match self.socket.recv_from(&mut rx) {
                Ok((len, from)) if from == self.link => {
                    let bytes = &rx[..len];
                    let c = CommandDatagram::decode(bytes).expect("a well-formed command");
                    let got = self.read(&c);
                    // the cabinet takes it (it drives the arm with it at the next tick)
                    self.sim
                        .on_command(bytes, bus::monotonic_ns())
                        .expect("the cabinet takes the answer");
                    return got;
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
        Got::Nothing
    }

    fn hold(&self) -> [f64; N] {
        f64s(&self.sent.unwrap().data.commanded_joint_position())
    }

    fn refuse_commands(&mut self, refuse: bool) {
        self.sim.set_drives(!refuse);
    }

    fn go_away(&mut self) {
        self.gone = true;
    }

    fn come_back(&mut self) {
        self.gone = false;
    }
}

/// The test simulator's ports (gone: dropped).
struct ShmPorts {
    measurements: bus::Publisher<JointMeasurement>,
    commands: bus::Subscriber<JointCommand>,
    /// Lockstep: `measurement` notified, `command` listened on.
    events: Option<(bus::Notifier, bus::Listener)>,
    _cell: Cell,
}

impl ShmPorts {
    fn open(name: &str, lockstep: bool) -> ShmPorts {
        let cell = Cell::open(name, Process::Sim).unwrap();
        ShmPorts {
            measurements: cell.publisher().unwrap(),
            commands: cell.subscriber().unwrap(),
            events: lockstep.then(|| {
                (
                    cell.notifier("measurement").unwrap(),
                    cell.listener("command").unwrap(),
                )
            }),
            _cell: cell,
        }
    }
}

/// The shared-memory peer: a test simulator whose arm is at the last position commanded.
struct ShmPeer {
    name: String,
    lockstep: bool,
    ports: Option<ShmPorts>,
    q: [f64; N],
    k: u64,
    valid: bool,
    /// Lockstep: cycle `k` got its command (the next send steps).
    answered: bool,
    last: Option<JointMeasurement>,
}

impl ShmPeer {
    fn open(name: &str, lockstep: bool) -> ShmPeer {
        ShmPeer {
            name: name.to_string(),
            lockstep,
            ports: Some(ShmPorts::open(name, lockstep)),
            q: Q0,
            k: 0,
            valid: true,
            answered: true,
            last: None,
        }
    }

    fn publish(&mut self, m: &JointMeasurement) {
        let p = self.ports.as_mut().unwrap();
        p.measurements.publish(m).unwrap();
        if let Some((ready, _)) = &p.events {
            ready.notify().unwrap();
        }
    }
}

impl Peer for ShmPeer {
    fn send(&mut self, how: Sent) -> Option<[f64; N]> {
        self.ports.as_ref()?;
        // periodic: a new measurement every period; lockstep: the next cycle once this one got
        // its command, the same one again until then (as LockstepMirror)
        if !self.lockstep || self.answered {
            self.k += 1;
            self.answered = false;
        }
        let mut m = JointMeasurement {
            header: Header::now(self.k, self.valid),
            n: N as u32,
            command_sequence: self.k - 1,
            ..JointMeasurement::default()
        };
        m.q[..N].copy_from_slice(&self.q);
        m.tau[..N].copy_from_slice(&TAU_MSR);
        match how {
            Sent::Good => self.last = Some(m),
            Sent::NotFinite => m.q[BAD_JOINT] = f64::NAN,
            Sent::WrongSize => m.n = N as u32 - 1,
        }
        self.publish(&m);
        Some(self.q)
    }

    fn repeat(&mut self) -> bool {
        if !self.lockstep {
            return false;
        }
        let m = self.last.unwrap();
        assert_eq!(m.header.sequence, self.k);
        self.answered = false;
        self.publish(&m);
        true
    }

    fn received(&mut self) -> Got {
        let Some(p) = self.ports.as_mut() else {
            return Got::Nothing;
        };
        let mut newest = None;
        let k = self.k;
        let lockstep = self.lockstep;
        if let Some((_, command_event)) = &p.events {
            // the link notifies after it published: consume it
            let _ = command_event.try_wait();
        }
        p.commands
            .for_each(|c| {
                // lockstep takes only the command of its cycle
                if !lockstep || c.header.sequence == k {
                    newest = Some(*c);
                }
            })
            .unwrap();
        let Some(c) = newest else {
            return Got::Nothing;
        };
        assert!(c.all_finite() && c.n as usize == N, "{c:?}");
        self.answered = true;
        if c.mode == JointCommand::MODE_TORQUE {
            Got::Torque(first7(&c.tau))
        } else {
            self.q = first7(&c.q);
            Got::Position(self.q)
        }
    }

    fn hold(&self) -> [f64; N] {
        first7(&self.last.unwrap().q)
    }

    fn refuse_commands(&mut self, refuse: bool) {
        self.valid = !refuse;
    }

    fn go_away(&mut self) {
        self.ports = None;
    }

    fn come_back(&mut self) {
        self.ports = Some(ShmPorts::open(&self.name, self.lockstep));
    }
}

// ----------------------------------------------------------------------------------------------
// the rig: a link as the plan opens it, its peer, and the servo's side of a cycle

struct Rig {
    kind: Kind,
    torque: bool,
    link: Box<dyn RobotLink>,
    peer: Box<dyn Peer>,
    _cell: Cell,
    _watchdog: Watchdog,
}

impl Rig {
    fn open(kind: Kind, scenario: &str, torque: bool) -> Rig {
        let watchdog = Watchdog::arm(format!("{scenario} on {kind:?}"));
        let name = format!("rl{}-{}-{scenario}", std::process::id(), kind.tag());
        let cell = Cell::open(&name, Process::Servo).unwrap();
        let (link, peer): (Box<dyn RobotLink>, Box<dyn Peer>) = match kind {
            Kind::Fri => {
                let mut attempt = 0;
                loop {
                    // the cabinet's socket is bound first and kept; the servo's port is free a
                    // moment ago (another test may take it: then again with another)
                    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
                    let cabinet = socket.local_addr().unwrap();
                    let local = free_port();
                    let plan = plan(kind, &name, torque, local, cabinet);
                    match link::open(&plan, &cell) {
                        Ok(link) => break (link, Box::new(FriPeer::new(&plan, socket, local))),
                        Err(LinkOpenError::FriBind { .. }) if attempt < 10 => attempt += 1,
                        Err(e) => panic!("the FRI link: {e}"),
                    }
                }
            }
            Kind::Periodic | Kind::Lockstep => {
                // the [fri] addresses are not used
                let plan = plan(kind, &name, torque, free_port(), free_port());
                let peer = ShmPeer::open(&name, kind == Kind::Lockstep);
                let link = link::open(&plan, &cell).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
                (link, Box::new(peer))
            }
        };
        Rig {
            kind,
            torque,
            link,
            peer,
            _cell: cell,
            _watchdog: watchdog,
        }
    }

    fn receive(&mut self) -> Received {
        self.link.receive().expect("the link's receive")
    }

    /// What the link makes of what the peer just sent. Nothing within the link's wait (a
    /// loaded machine may deliver a datagram late) is a cycle without a measurement, as the
    /// servo runs it; then the link waits again, up to [`DEADLINE`].
    fn receive_sent(&mut self) -> Received {
        let until = Instant::now() + DEADLINE;
        loop {
            match self.receive() {
                Received::Nothing if Instant::now() < until => self.link.cycle_done(),
                got => return got,
            }
        }
    }

    /// The next measurement, which must be one.
    fn measurement(&mut self, why: &str) -> Measurement {
        match self.receive_sent() {
            Received::Measurement(m) => m,
            other => panic!("{:?}: {why}: {other:?}", self.kind),
        }
    }

    /// Answers the measurement received and ends the cycle; what reached the robot.
    fn answer(&mut self, command: Option<&JointCommand>) -> Got {
        self.link.answer(command).expect("the link's answer");
        self.link.cycle_done();
        self.peer.received()
    }

    /// A cycle's command for `m` as the servo makes it: going on from where the robot is
    /// commanded (or measured), `step` rad further on joint 0 (and proportionally beyond);
    /// torques in a torque plan.
    fn command(&self, m: &Measurement, step: f64) -> JointCommand {
        let from = m.commanded.unwrap_or(m.joints.q);
        let mut c = JointCommand {
            header: Header::now(m.joints.header.sequence, true),
            n: N as u32,
            mode: if self.torque {
                JointCommand::MODE_TORQUE
            } else {
                JointCommand::MODE_POSITION
            },
            ..JointCommand::default()
        };
        for (j, (q, from)) in c.q.iter_mut().zip(from).take(N).enumerate() {
            *q = from + step * (1.0 + j as f64 / N as f64);
        }
        if self.torque {
            for (j, tau) in c.tau.iter_mut().take(N).enumerate() {
                *tau = 0.5 * j as f64 - 1.25 + step;
            }
        }
        c
    }

    /// Cycles until the link takes commands; that measurement, not answered yet. Meanwhile each
    /// is answered with a command, and none reaches the robot.
    fn until_commanding(&mut self) -> Measurement {
        let until = Instant::now() + DEADLINE;
        loop {
            assert!(
                Instant::now() < until,
                "{:?}: the link never took commands",
                self.kind
            );
            self.peer.send(Sent::Good).unwrap();
            match self.receive_sent() {
                Received::Measurement(m) if m.may_command => return m,
                Received::Measurement(m) => {
                    assert!(m.link_hold().is_some());
                    let c = self.command(&m, 1e-4);
                    let got = self.answer(Some(&c));
                    assert_eq!(
                        got,
                        self.kind.no_command(),
                        "{:?}: a command reached a robot that does not take commands",
                        self.kind
                    );
                }
                other => panic!("{:?}: {other:?} for a good measurement", self.kind),
            }
        }
    }

    /// `n` cycles answered with nothing (the robot keeps its position).
    fn quiet_cycles(&mut self, n: usize) {
        for _ in 0..n {
            self.peer.send(Sent::Good).unwrap();
            let _ = self.measurement("a quiet cycle");
            let _ = self.answer(None);
        }
    }

    /// Answers `m` with a command and asserts that it reached the robot as commanded.
    fn command_reaches(&mut self, m: &Measurement, step: f64) -> JointCommand {
        assert!(m.may_command && m.link_hold().is_none());
        let c = self.command(m, step);
        let got = self.answer(Some(&c));
        self.assert_reached(got, &c);
        c
    }

    fn assert_reached(&self, got: Got, c: &JointCommand) {
        // FRI carries f32; its torques are the servo's less gravity, added back by the cabinet
        let (tol_q, tol_tau) = match self.kind {
            Kind::Fri => (1e-6, 1e-4),
            Kind::Periodic | Kind::Lockstep => (0.0, 0.0),
        };
        let close =
            |a: &[f64; N], b: &[f64], tol: f64| a.iter().zip(b).all(|(a, b)| (a - b).abs() <= tol);
        match got {
            Got::Position(q) if !self.torque => assert!(
                close(&q, &c.q[..N], tol_q),
                "{:?}: the robot got {q:?}, commanded {:?}",
                self.kind,
                &c.q[..N]
            ),
            Got::Torque(tau) if self.torque => assert!(
                close(&tau, &c.tau[..N], tol_tau),
                "{:?}: the robot got {tau:?}, commanded {:?}",
                self.kind,
                &c.tau[..N]
            ),
            other => panic!(
                "{:?}: the command did not reach the robot as commanded (torque: {}): {other:?}",
                self.kind, self.torque
            ),
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.link.finish();
    }
}

// ----------------------------------------------------------------------------------------------
// the scenarios

/// Scenario 1: the first measurement: nothing measured before it, the peer's joints, the link's
/// pace, and the first command reaching the robot as commanded (positions, or torques in a torque
/// plan). FRI: the cabinet starts in MON (quality rising, command mode asked for), so its first
/// measurements do not take commands.
fn first_measurement(kind: Kind, torque: bool) {
    let mut r = Rig::open(kind, if torque { "first-tau" } else { "first" }, torque);
    assert_eq!(r.link.pace(), kind.pace());
    assert!(!r.link.has_measured());
    // nothing from the peer yet: nothing within the link's wait, and still not measured
    assert!(matches!(r.receive(), Received::Nothing));
    assert!(!r.link.has_measured());
    r.link.cycle_done();

    let q = r.peer.send(Sent::Good).unwrap();
    let m = r.measurement("the first measurement");
    assert!(r.link.has_measured());
    assert_eq!(m.joints.n as usize, N);
    assert_eq!(
        first7(&m.joints.q),
        q,
        "the measurement's joints are the peer's"
    );
    assert_eq!(first7(&m.joints.tau), TAU_MSR.map(|t| t as f32 as f64));
    assert!(m.joints.header.is_valid() && m.joints.all_finite());
    match kind {
        Kind::Fri => {
            // MON: the servo holds where the cabinet commands, and the answer echoes it
            assert!(!m.may_command);
            assert_eq!(m.commanded, Some(pad(r.peer.hold())));
            assert_eq!(m.link_hold(), m.commanded);
            assert_eq!(m.joints.header.sequence, 1, "the servo's first cycle");
        }
        Kind::Periodic | Kind::Lockstep => {
            assert!(m.may_command);
            assert_eq!(m.commanded, None);
            assert_eq!(m.link_hold(), None);
            assert_eq!(m.joints.header.sequence, 1, "the simulator's first cycle");
        }
    }
    if m.may_command {
        r.command_reaches(&m, 2e-4);
    } else {
        let c = r.command(&m, 2e-4);
        assert_eq!(r.answer(Some(&c)), kind.no_command());
    }
    assert!(r.link.has_measured());
    // the first command the robot takes reaches it as commanded, and so do the next ones
    for i in 0..3 {
        let m = r.until_commanding();
        r.command_reaches(&m, 1e-4 * (i + 1) as f64);
    }
}

/// Scenario 2: a dropped command: the servo answers a cycle with nothing; the robot gets no command
/// (FRI: the cabinet's own position echoed) and the next cycle works normally, going on from where
/// the robot is commanded. Lockstep: the simulator says the cycle again and the link hands it on; a
/// cycle it says again after being answered is answered by the link itself (the command again), and
/// the servo does not see it.
fn dropped_command(kind: Kind) {
    let mut r = Rig::open(kind, "dropped", false);
    let m = r.until_commanding();
    let c1 = r.command_reaches(&m, 3e-4);

    // the servo drops the command of the next cycle
    r.peer.send(Sent::Good).unwrap();
    let m2 = r.measurement("the cycle after a command");
    assert!(m2.may_command);
    if kind == Kind::Fri {
        // the cabinet commands itself where the last command took it
        assert_eq!(m2.commanded, Some(pad(f32s(&c1.q))));
    }
    assert_eq!(r.answer(None), kind.no_command(), "a dropped command");

    // the next cycle works normally
    r.peer.send(Sent::Good).unwrap();
    let m3 = r.measurement("the cycle after a dropped command");
    assert!(m3.may_command);
    match kind {
        // the simulator got no command for cycle k: it says k again, and the link hands it on
        Kind::Lockstep => assert_eq!(m3.joints.header.sequence, m2.joints.header.sequence),
        Kind::Fri | Kind::Periodic => {
            assert!(m3.joints.header.sequence > m2.joints.header.sequence);
        }
    }
    // nothing made up for: the robot is still commanded where it was
    assert_eq!(m3.commanded, m2.commanded);
    let c3 = r.command_reaches(&m3, 3e-4);

    // the robot says an answered cycle again
    if r.peer.repeat() {
        assert!(
            matches!(r.receive(), Received::Nothing),
            "the servo does not see a repeated cycle"
        );
        r.link.cycle_done();
        let got = r.peer.received();
        match kind {
            // the link answered it itself: the same command again
            Kind::Lockstep => r.assert_reached(got, &c3),
            // a duplicate datagram is dropped (out of order), not answered twice
            Kind::Fri => assert_eq!(got, Got::Nothing),
            Kind::Periodic => unreachable!("a periodic simulator has no cycle to repeat"),
        }
    } else {
        // periodic: not applicable; the simulator publishes a new measurement every period
        // whether or not a command came, and the link reads the newest
        assert_eq!(kind, Kind::Periodic);
    }

    // and it goes on
    r.peer.send(Sent::Good).unwrap();
    let m4 = r.measurement("the cycle after a repeat");
    assert!(m4.joints.header.sequence > m3.joints.header.sequence);
    r.command_reaches(&m4, 1e-4);
}

/// Scenario 3: the robot refusing commands (FRI: the cabinet in MON at start, then the drives off;
/// shared memory: the simulator marks its measurements invalid): `may_command` false, the servo's
/// hold at the robot's commanded (FRI) or measured (shared memory) position, and a command does not
/// reach the robot; when it takes commands again, they reach it.
fn refusing_commands(kind: Kind) {
    let mut r = Rig::open(kind, "refusing", false);
    // FRI: until_commanding asserts that nothing reaches the cabinet while it is in MON
    let m = r.until_commanding();
    r.command_reaches(&m, 3e-4);

    r.peer.refuse_commands(true);
    for _ in 0..5 {
        let q = r.peer.send(Sent::Good).unwrap();
        let m = r.measurement("a measurement while the robot refuses commands");
        assert!(!m.may_command, "{kind:?}: the robot does not take commands");
        assert_eq!(first7(&m.joints.q), q);
        assert_eq!(m.link_hold(), Some(pad(r.peer.hold())));
        match kind {
            // the commanded position, not the measured one
            Kind::Fri => assert_ne!(m.link_hold(), Some(m.joints.q)),
            Kind::Periodic | Kind::Lockstep => assert_eq!(m.link_hold(), Some(m.joints.q)),
        }
        let c = r.command(&m, 5e-4);
        assert_eq!(
            r.answer(Some(&c)),
            kind.no_command(),
            "a command reached a robot that does not take commands"
        );
    }

    r.peer.refuse_commands(false);
    for i in 0..3 {
        let m = r.until_commanding();
        r.command_reaches(&m, 1e-4 * (i + 1) as f64);
    }
}

/// Scenario 4: a measurement not finite or of the wrong size: refused, nothing commanded, and the
/// next good one answered normally. A refused first measurement leaves the servo starting.
fn refused_measurement(kind: Kind) {
    let mut r = Rig::open(kind, "refused", false);
    r.peer.send(Sent::NotFinite).unwrap();
    assert!(matches!(r.receive_sent(), Received::Refused));
    r.link.cycle_done();
    assert!(!r.link.has_measured(), "a refused measurement is not one");
    assert_eq!(r.peer.received(), Got::Nothing);

    let m = r.until_commanding();
    r.command_reaches(&m, 3e-4);
    for how in [Sent::NotFinite, Sent::WrongSize] {
        r.peer.send(how).unwrap();
        assert!(
            matches!(r.receive_sent(), Received::Refused),
            "{kind:?}: {how:?} not refused"
        );
        r.link.cycle_done();
        assert!(r.link.has_measured());
        // not answered at all (FRI: a datagram that does not decode has nothing to reflect;
        // the cabinet counts the cycle missed)
        assert_eq!(r.peer.received(), Got::Nothing, "{how:?}");
        // the next good measurement is answered normally
        let m = r.until_commanding();
        r.command_reaches(&m, 2e-4);
        // FRI: the missed cycle leaves the cabinet's quality window before the next one (more
        // than two within 32 cycles would drop it to MON)
        r.quiet_cycles(fri::QUALITY_WINDOW as usize + 1);
    }
    let m = r.until_commanding();
    r.command_reaches(&m, 1e-4);
}

/// Scenario 5: the peer gone and back: nothing (within the link's wait) while it is gone,
/// measurements again when it is back, `has_measured` true throughout, and commands reaching it
/// again. FRI: the silence drops the cabinet to MON; the link re-arms command mode after
/// `rearm_after_s` at PERFECT.
fn gone_and_back(kind: Kind) {
    let mut r = Rig::open(kind, "gone", false);
    let m = r.until_commanding();
    r.command_reaches(&m, 3e-4);

    r.peer.go_away();
    for _ in 0..5 {
        assert_eq!(r.peer.send(Sent::Good), None);
        assert!(matches!(r.receive(), Received::Nothing));
        r.link.cycle_done();
        assert!(r.link.has_measured());
    }

    r.peer.come_back();
    let q = r.peer.send(Sent::Good).unwrap();
    let m = r.measurement("the first measurement of a peer back");
    assert!(r.link.has_measured());
    assert_eq!(first7(&m.joints.q), q);
    match kind {
        // the cabinet dropped to MON for the missed cycles
        Kind::Fri => assert!(!m.may_command),
        Kind::Periodic | Kind::Lockstep => assert!(m.may_command),
    }
    if m.may_command {
        r.command_reaches(&m, 2e-4);
    } else {
        let c = r.command(&m, 2e-4);
        assert_eq!(r.answer(Some(&c)), kind.no_command());
    }
    for i in 0..3 {
        let m = r.until_commanding();
        r.command_reaches(&m, 1e-4 * (i + 1) as f64);
    }
}

fn pad(q: [f64; N]) -> [f64; bus::MAX_JOINTS] {
    let mut p = [0.0; bus::MAX_JOINTS];
    p[..N].copy_from_slice(&q);
    p
}

/// `q` as FRI carries it (f32).
fn f32s(q: &[f64]) -> [f64; N] {
    core::array::from_fn(|i| f64::from(q[i] as f32))
}

/// Every scenario against every link.
macro_rules! against_every_link {
    ($scenario:ident $(, $arg:expr)*) => {
        mod $scenario {
            use super::Kind;

            #[test]
            fn fri() {
                super::$scenario(Kind::Fri $(, $arg)*);
            }

            #[test]
            fn periodic() {
                super::$scenario(Kind::Periodic $(, $arg)*);
            }

            #[test]
            fn lockstep() {
                super::$scenario(Kind::Lockstep $(, $arg)*);
            }
        }
    };
}

fn first_position_command(kind: Kind) {
    first_measurement(kind, false);
}

fn first_torque_command(kind: Kind) {
    first_measurement(kind, true);
}

against_every_link!(first_position_command);
against_every_link!(first_torque_command);
against_every_link!(dropped_command);
against_every_link!(refusing_commands);
against_every_link!(refused_measurement);
against_every_link!(gone_and_back);
