//! The cell's four real processes in real time, the servo driving the simulator's FRI cabinet
//! and the admittance reading the simulator's Net F/T stream, both over loopback UDP (the
//! hardware-in-the-loop path: the same binaries and wire protocols as on the LWR4+):
//! - a simulated push reaches the admittance through RDT and deflects x_c by f / K, the arm
//!   (behind FRI) follows, and every command is finite and within the joint speed limit;
//! - datagrams from a foreign source port at the servo's FRI port are counted and ignored while
//!   the cell keeps tracking.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CompliantReference, JointCommand, JointMeasurement, Process, RobotState, SimPush};
use e2e::{dqcell, free_ports, fri_config, interrupt_and_wait, pose};

struct Processes(Vec<(&'static str, Child)>, String, PathBuf);

impl Processes {
    /// The four processes; each one's standard error goes to `<dir>/<role>.log`.
    fn start(config: &PathBuf, name: &str) -> Processes {
        let dir = config.parent().unwrap().to_path_buf();
        let mut v = Vec::new();
        for role in ["supervisor", "sim", "servo", "admittance"] {
            let log = std::fs::File::create(dir.join(format!("{role}.log"))).unwrap();
            let c = Command::new(dqcell())
                .args([role, "--config"])
                .arg(config)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(log)
                .spawn()
                .unwrap();
            v.push((role, c));
        }
        Processes(v, name.to_string(), dir)
    }

    /// Interrupts every process (as systemd or Ctrl-C does) and waits for them.
    fn stop(&mut self) {
        interrupt_and_wait(self.0.iter_mut().map(|(_, c)| c), Duration::from_secs(5));
        let _ = Cell::remove_stale(&self.1);
    }

    fn log(&self, role: &str) -> String {
        std::fs::read_to_string(self.2.join(format!("{role}.log"))).unwrap_or_default()
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The number before `what` in the servo's closing FRI line ("..., 12 foreign, ...").
fn count(log: &str, what: &str) -> u64 {
    let line = log
        .lines()
        .find(|l| l.contains("servo: FRI:"))
        .unwrap_or_else(|| panic!("no FRI summary in the servo's log:\n{log}"));
    let before = line.split(what).next().unwrap();
    before
        .rsplit(|c: char| !c.is_ascii_digit())
        .find(|s| !s.is_empty())
        .unwrap()
        .parse()
        .unwrap()
}

/// What the test watches: every state, reference, command and measurement the cell publishes
/// (a slow test may miss some; the checks only compare consecutive sequence numbers).
struct Watch {
    states: bus::Subscriber<RobotState>,
    refs: bus::Subscriber<CompliantReference>,
    commands: bus::Subscriber<JointCommand>,
    measured: bus::Subscriber<JointMeasurement>,
    push: bus::Publisher<SimPush>,
    state: Option<RobotState>,
    reference: Option<CompliantReference>,
    last_command: Option<JointCommand>,
    last_measured: Option<JointMeasurement>,
    commands_seen: u64,
    max_speed: f64,
    max_step: f64,
    non_finite: u64,
    not_tracking: u64,
    _cell: Cell,
}

impl Watch {
    fn open(name: &str) -> Watch {
        let cell = Cell::open(name, Process::Client).unwrap();
        Watch {
            states: cell.subscriber().unwrap(),
            refs: cell.subscriber().unwrap(),
            commands: cell.subscriber().unwrap(),
            measured: cell.subscriber().unwrap(),
            push: cell.publisher().unwrap(),
            state: None,
            reference: None,
            last_command: None,
            last_measured: None,
            commands_seen: 0,
            max_speed: 0.0,
            max_step: 0.0,
            non_finite: 0,
            not_tracking: 0,
            _cell: cell,
        }
    }

    fn poll(&mut self, tracking_from: Option<u64>) {
        let _ = self.states.for_each(|s| {
            if tracking_from.is_some_and(|k| s.header.sequence > k)
                && s.mode != RobotState::TRACKING
            {
                self.not_tracking += 1;
            }
            self.state = Some(*s);
        });
        let _ = self.refs.for_each(|r| self.reference = Some(*r));
        let _ = self.measured.for_each(|m| self.last_measured = Some(*m));
        let mut last = self.last_command;
        let (mut speed, mut step, mut bad, mut seen) = (0.0f64, 0.0f64, 0, 0);
        let _ = self.commands.for_each(|c| {
            seen += 1;
            if !c.all_finite() {
                bad += 1;
            }
            let n = c.n as usize;
            for i in 0..n {
                speed = speed.max(c.qd[i].abs());
            }
            if let Some(p) = last
                && c.header.sequence == p.header.sequence + 1
            {
                for i in 0..n {
                    step = step.max((c.q[i] - p.q[i]).abs());
                }
            }
            last = Some(*c);
        });
        self.last_command = last;
        self.max_speed = self.max_speed.max(speed);
        self.max_step = self.max_step.max(step);
        self.non_finite += bad;
        self.commands_seen += seen;
    }

    fn until(&mut self, what: &str, timeout: Duration, mut f: impl FnMut(&Watch) -> bool) {
        let t = Instant::now();
        loop {
            self.poll(None);
            if f(self) {
                return;
            }
            assert!(t.elapsed() < timeout, "timed out waiting for: {what}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Watches for `d`, checking every state from cycle `k` on is tracking.
    fn watch_for(&mut self, d: Duration, tracking_from: u64, mut each: impl FnMut(&Watch)) {
        let t = Instant::now();
        while t.elapsed() < d {
            self.poll(Some(tracking_from));
            each(self);
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

#[test]
fn over_fri_and_rdt_a_push_deflects_x_c_by_f_over_k_and_foreign_datagrams_are_ignored() {
    let name = format!("e2e-fri-{}", std::process::id());
    let ports = free_ports();
    let cfg = fri_config(&name, ports);
    let mut p = Processes::start(&cfg, &name);
    let mut w = Watch::open(&name);
    w.until("the cell tracking over FRI", Duration::from_secs(60), |w| {
        w.state.is_some_and(|s| s.mode == RobotState::TRACKING)
            && w.reference.is_some_and(|r| r.header.is_valid())
    });
    let x_d = pose(&w.reference.unwrap().goal);
    let k0 = w.state.unwrap().header.sequence;

    // a foreign sender: well-formed measurements from another port, 2 kHz for 1 s
    let foreign = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut m = fri::MeasurementDatagram::default();
    let mut bytes = [0u8; fri::MEASUREMENT_SIZE];
    let servo = format!("127.0.0.1:{}", ports[0]);
    let mut sent = 0u64;
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(1) {
        m.header.send_seq = m.header.send_seq.wrapping_add(1);
        // a measurement claiming the arm is elsewhere: it must never be used
        m.data.msr_jnt_pos = [1.0; 7];
        m.encode(&mut bytes).unwrap();
        foreign.send_to(&bytes, &servo).unwrap();
        sent += 1;
        w.poll(Some(k0));
        std::thread::sleep(Duration::from_micros(500));
    }
    assert_eq!(
        w.not_tracking, 0,
        "the servo stopped tracking under foreign datagrams"
    );
    let q = w.last_measured.unwrap().q;
    assert!(
        (q[0] - 1.0).abs() > 0.1,
        "the servo published a foreign measurement: {q:?}"
    );

    // 10 N along x for 4 s, through the simulated sensor's RDT stream
    let f = 10.0;
    let mut push = SimPush {
        wrench: [f, 0.0, 0.0, 0.0, 0.0, 0.0],
        duration_s: 4.0,
        ..SimPush::default()
    };
    w.push.publish_stamped(&mut push, true).unwrap();
    // B_d / K = 0.05 s, M_d / B_d = 0.15 s: settled after 3 s; the mean over the last second
    w.watch_for(Duration::from_secs(3), k0, |_| {});
    let mut sum = 0.0;
    let mut lag: f64 = 0.0;
    let mut samples = 0;
    w.watch_for(Duration::from_millis(800), k0, |w| {
        let (x, x_c) = (pose(&w.state.unwrap().pose), pose(&w.reference.unwrap().x));
        sum += x_c.translation()[0] - x_d.translation()[0];
        lag = lag.max((x.translation() - x_c.translation()).norm());
        samples += 1;
    });
    let deflection = sum / f64::from(samples);
    let expected = f / 200.0;
    eprintln!("deflection {deflection} m (f / K = {expected} m), tracking within {lag} m");
    assert!(
        (deflection - expected).abs() < 0.03 * expected,
        "x_c moved {deflection} m along the push, f / K = {expected} m"
    );
    assert!(lag < 5e-3, "the arm behind FRI tracks x_c: {lag} m");
    assert_eq!(w.not_tracking, 0, "the servo left tracking during the push");
    // what the servo measured over FRI is where it commanded the arm (one cycle behind)
    let (c, m) = (w.last_command.unwrap(), w.last_measured.unwrap());
    for i in 0..7 {
        assert!(
            (c.q[i] - m.q[i]).abs() < 0.2 * 0.01,
            "joint {i}: commanded {} measured {}",
            c.q[i],
            m.q[i]
        );
    }
    assert!(w.commands_seen > 1000, "{} commands seen", w.commands_seen);
    assert_eq!(w.non_finite, 0);
    assert!(
        w.max_speed <= 0.2 + 1e-9,
        "joint speed {} rad/s",
        w.max_speed
    );
    assert!(
        w.max_step <= 0.2 * 1e-3 + 1e-9,
        "a command stepped {} rad in one cycle",
        w.max_step
    );

    p.stop();
    let log = p.log("servo");
    let foreign_counted = count(&log, "foreign");
    assert!(
        foreign_counted >= sent * 9 / 10,
        "{sent} foreign datagrams sent, {foreign_counted} counted:\n{log}"
    );
    assert_eq!(count(&log, "malformed"), 0, "{log}");
    let sim = p.log("sim");
    assert!(
        sim.contains("sim: FRI Cmd"),
        "the cabinet never went to CMD:\n{sim}"
    );
    let adm = p.log("admittance");
    assert!(adm.contains("Net F/T:"), "{adm}");
}
