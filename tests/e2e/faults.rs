//! Fault injection against the cell's real processes in lockstep with the simulator
//! (`docs/safety.md`): each test asserts what the robot was commanded, from the recorded
//! command and reference topics, not only what the supervisor said.
//! - `kill -9` of the supervisor and of the simulator mid-motion, a stalled admittance
//!   (SIGSTOP): the servo holds, the commanded joint speed never passes its limit, no command
//!   jumps; restarted (continued), the cell resumes and x_c goes on without a jump;
//! - wrench faults of the simulated sensor (NaN, infinity, a 1e6 N spike, a frozen sensor, a bias
//!   step): each ends in its documented reaction, and no non-finite number is ever commanded;
//! - goals outside the workspace or far beyond the speed limit: refused or slowed down;
//! - a gain change that makes the admittance generate energy is caught by the passivity monitor.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::time::{Duration, Instant};

use bus::{
    AdmittanceGains, Cell, CellStatus, CompliantReference, Goal, JointCommand, OperatorCommand,
    Process, RobotState, SimFault,
};
use dq::UnitDualQuat;
use e2e::{Client, Processes, config, pose, unique};

/// The servo's joint speed clamp (rad/s) and period (s) in the shipped configuration.
const SPEED_LIMIT: f64 = 0.2;
const DT: f64 = 1e-3;
const ACCELERATION_LIMIT: f64 = 10.0;

/// Every command and reference the cell publishes while it is watched.
struct Recorder {
    commands: bus::Subscriber<JointCommand>,
    refs: bus::Subscriber<CompliantReference>,
    faults: bus::Publisher<SimFault>,
    gains: bus::Publisher<AdmittanceGains>,
    last_command: Option<JointCommand>,
    /// `(servo cycle, x_c translation)` of every reference seen.
    x_c: Vec<(u64, [f64; 3])>,
    commands_seen: u64,
    max_speed: f64,
    max_step: f64,
    max_dqd: f64,
    non_finite: u64,
    _cell: Cell,
}

impl Recorder {
    fn open(name: &str) -> Recorder {
        let cell = Cell::open(name, Process::Client).unwrap();
        Recorder {
            commands: cell.subscriber().unwrap(),
            refs: cell.subscriber().unwrap(),
            faults: cell.publisher().unwrap(),
            gains: cell.publisher().unwrap(),
            last_command: None,
            x_c: Vec::new(),
            commands_seen: 0,
            max_speed: 0.0,
            max_step: 0.0,
            max_dqd: 0.0,
            non_finite: 0,
            _cell: cell,
        }
    }

    fn poll(&mut self) {
        let mut last = self.last_command;
        let (mut speed, mut step, mut dqd, mut bad, mut seen) = (0.0f64, 0.0f64, 0.0f64, 0, 0);
        let _ = self.commands.for_each(|c| {
            seen += 1;
            if !c.all_finite() {
                bad += 1;
                return;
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
                    dqd = dqd.max((c.qd[i] - p.qd[i]).abs());
                }
            }
            last = Some(*c);
        });
        self.last_command = last;
        self.max_speed = self.max_speed.max(speed);
        self.max_step = self.max_step.max(step);
        self.max_dqd = self.max_dqd.max(dqd);
        self.non_finite += bad;
        self.commands_seen += seen;
        let x_c = &mut self.x_c;
        let _ = self.refs.for_each(|r| {
            if r.header.is_valid() {
                let p = pose(&r.x).translation();
                x_c.push((r.header.sequence, [p[0], p[1], p[2]]));
            }
        });
    }

    /// The commands stayed finite, within the speed limit, without a jump in position (more
    /// than the speed limit times the period) or in velocity (more than the hold's
    /// deceleration times the period, or the tracking law's own change per cycle).
    fn check_commands(&self, what: &str) {
        assert!(self.commands_seen > 0, "{what}: no command seen");
        assert_eq!(self.non_finite, 0, "{what}: non-finite commands");
        assert!(
            self.max_speed <= SPEED_LIMIT + 1e-9,
            "{what}: a joint commanded at {} rad/s",
            self.max_speed
        );
        assert!(
            self.max_step <= SPEED_LIMIT * DT + 1e-9,
            "{what}: a command stepped {} rad in one cycle",
            self.max_step
        );
        // the acceleration clamp (10 rad/s^2) over one period, twice for the speed clamp's
        // rescaling
        assert!(
            self.max_dqd <= 2.0 * ACCELERATION_LIMIT * DT + 1e-9,
            "{what}: a joint's commanded speed jumped {} rad/s in one cycle",
            self.max_dqd
        );
    }

    /// The largest second difference of x_c over consecutive references (m): a jump in x_c
    /// stands out against a smooth motion's `a dt^2`.
    fn worst_x_c_jump(&self, from_cycle: u64) -> f64 {
        let mut worst: f64 = 0.0;
        for w in self.x_c.windows(3) {
            let (k0, a) = w[0];
            let (k1, b) = w[1];
            let (k2, c) = w[2];
            if k0 < from_cycle || k1 <= k0 || k2 <= k1 || k1 - k0 != k2 - k1 {
                continue;
            }
            let d: f64 = (0..3)
                .map(|i| (c[i] - 2.0 * b[i] + a[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(d);
        }
        worst
    }

    fn fault(&mut self, kind: u32, value: [f64; 6], duration_s: f64) {
        let mut f = SimFault {
            kind,
            value,
            duration_s,
            ..SimFault::default()
        };
        self.faults.publish_stamped(&mut f, true).unwrap();
    }
}

fn watch(c: &mut Client, r: &mut Recorder, d: Duration) {
    let t = Instant::now();
    while t.elapsed() < d {
        c.poll();
        r.poll();
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn until(
    c: &mut Client,
    r: &mut Recorder,
    what: &str,
    timeout: Duration,
    f: impl Fn(&Client) -> bool,
) {
    let t = Instant::now();
    loop {
        c.poll();
        r.poll();
        if f(c) {
            return;
        }
        assert!(
            t.elapsed() < timeout,
            "timed out waiting for: {what}; the supervisor says: {}",
            c.last_status.map_or("nothing".to_string(), |s| format!(
                "{} ({})",
                s.text(),
                s.cause
            ))
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn tracking(c: &Client) -> bool {
    c.running && c.state.is_some_and(|s| s.mode == RobotState::TRACKING)
}

/// Starts a goal move of `dy` m along y over `duration` s from the current x_d.
fn move_along_y(c: &mut Client, dy: f64, duration: f64) -> UnitDualQuat {
    let x0 = pose(&c.reference.unwrap().goal);
    let target = UnitDualQuat::from_rotation_translation(
        &x0.rotation(),
        &(x0.translation() + dq::Vec3::new(0.0, dy, 0.0)),
    );
    let mut g = Goal {
        kind: Goal::KIND_TARGET,
        x: target.to_array(),
        duration_s: duration,
        ..Goal::default()
    };
    c.goal.publish_stamped(&mut g, true).unwrap();
    target
}

/// `kill -9` of the supervisor and of the simulator mid-motion, one after the other, and a
/// stalled (SIGSTOP) admittance: the servo holds each time; restarted (continued), the cell
/// resumes; the commands never pass the speed limit or jump, and x_c never jumps.
#[test]
fn killed_or_stalled_processes_hold_the_servo_and_the_cell_resumes_without_a_jump() {
    let name = unique("faults-kill");
    let cfg = config(&name);
    let mut p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    let mut r = Recorder::open(&name);
    until(
        &mut c,
        &mut r,
        "the cell tracking",
        Duration::from_secs(60),
        tracking,
    );
    let k_start = c.cycle();

    // one slow move all along (15 cm over 60 s of the simulator's time: x_d's acceleration is
    // at most 2.4e-3 m/s^2, so a jump in x_c stands out), the faults one after the other in it
    move_along_y(&mut c, 0.15, 60.0);
    // the supervisor, mid-motion: without its "run" the servo holds (supervisor_timeout_s)
    watch(&mut c, &mut r, Duration::from_millis(300));
    p.kill("supervisor");
    let killed = Instant::now();
    until(
        &mut c,
        &mut r,
        "the servo's hold",
        Duration::from_secs(10),
        |c| c.state.is_some_and(|s| s.mode == RobotState::HOLDING),
    );
    let held_after = killed.elapsed();
    eprintln!("supervisor killed: the servo held after {held_after:?}");
    // the servo's supervisor timeout is 0.2 s; the rest is this test's polling on a loaded
    // machine
    assert!(
        held_after < Duration::from_secs(1),
        "held after {held_after:?}"
    );
    p.restart("supervisor", &cfg);
    until(
        &mut c,
        &mut r,
        "tracking again",
        Duration::from_secs(30),
        tracking,
    );
    r.check_commands("supervisor killed and restarted");

    // the simulator, mid-motion: no measurement, no command; restarted, it resumes the arm
    // where it was and the cycle count goes on
    watch(&mut c, &mut r, Duration::from_millis(300));
    let before = c.state.unwrap();
    p.kill("sim");
    until(
        &mut c,
        &mut r,
        "the supervisor's hold (sim missing)",
        Duration::from_secs(10),
        // the robot state stops (stale, 600), or the simulator's heartbeat (203)
        |c| {
            c.last_status.is_some_and(|s| {
                s.state == CellStatus::HOLDING && (s.cause == 203 || (600..605).contains(&s.cause))
            })
        },
    );
    c.poll();
    let last = c.state.unwrap();
    p.restart("sim", &cfg);
    until(
        &mut c,
        &mut r,
        "tracking again after the sim",
        Duration::from_secs(30),
        tracking,
    );
    // the first state after the restart is where the arm was (one commanded step at most)
    let mut first_after = None;
    let _ = c.states.for_each(|s| {
        if s.header.sequence > last.header.sequence && first_after.is_none() {
            first_after = Some(*s);
        }
    });
    if let Some(s) = first_after {
        let moved = (0..7)
            .map(|i| (s.q[i] - last.q[i]).abs())
            .fold(0.0, f64::max);
        assert!(
            moved <= SPEED_LIMIT * DT * 2.0,
            "the arm jumped {moved} rad at the restart"
        );
    }
    assert!(last.header.sequence >= before.header.sequence);
    r.check_commands("sim killed and restarted");

    // a stalled admittance (SIGSTOP) is a missing one: the servo holds, the supervisor says so
    watch(&mut c, &mut r, Duration::from_millis(300));
    p.signal("admittance", rustix::process::Signal::STOP);
    until(
        &mut c,
        &mut r,
        "the servo's hold (admittance stalled)",
        Duration::from_secs(10),
        |c| c.state.is_some_and(|s| s.mode == RobotState::HOLDING),
    );
    until(
        &mut c,
        &mut r,
        "the supervisor's hold (admittance stalled)",
        Duration::from_secs(10),
        // its topics go stale (601, 602, 604), or its heartbeat (201)
        |c| {
            c.last_status.is_some_and(|s| {
                s.state == CellStatus::HOLDING && (s.cause == 201 || (600..605).contains(&s.cause))
            })
        },
    );
    p.signal("admittance", rustix::process::Signal::CONT);
    until(
        &mut c,
        &mut r,
        "tracking again after SIGCONT",
        Duration::from_secs(30),
        tracking,
    );
    watch(&mut c, &mut r, Duration::from_millis(500));
    r.check_commands("admittance stalled and continued");
    let jump = r.worst_x_c_jump(k_start);
    eprintln!("worst second difference of x_c over the run: {jump:.3e} m");
    assert!(jump < 1e-6, "x_c jumped: second difference {jump} m");

    // the admittance, mid-motion: the servo holds; restarted, its first reference is the
    // measured pose (the arm's, not the dead process's x_c)
    p.kill("admittance");
    until(
        &mut c,
        &mut r,
        "the servo's hold (admittance killed)",
        Duration::from_secs(10),
        |c| c.state.is_some_and(|s| s.mode == RobotState::HOLDING),
    );
    watch(&mut c, &mut r, Duration::from_millis(300));
    let last_before = r.x_c.last().map_or(0, |(k, _)| *k);
    p.restart("admittance", &cfg);
    until(
        &mut c,
        &mut r,
        "tracking after the admittance's restart",
        Duration::from_secs(30),
        tracking,
    );
    let (k_first, x_c_first) = *r
        .x_c
        .iter()
        .find(|(k, _)| *k > last_before)
        .expect("a reference after the restart");
    // the measured pose of the cycle the first reference answered: the arm was at rest, held
    let x = pose(&c.state.unwrap().pose).translation();
    let off = (0..3)
        .map(|i| (x_c_first[i] - x[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    eprintln!("restarted admittance: first x_c (cycle {k_first}) {off:.3e} m from the arm");
    assert!(
        off < 1e-6,
        "the restarted admittance's x_c is {off} m from the arm"
    );
    r.check_commands("admittance killed and restarted");
}

/// The wrench faults of the simulated sensor, one after the other, each ending in its
/// documented reaction; no command is ever non-finite.
#[test]
fn wrench_faults_end_in_their_documented_reactions() {
    let name = unique("faults-wrench");
    let cfg = config(&name);
    let _p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    let mut r = Recorder::open(&name);
    until(
        &mut c,
        &mut r,
        "the cell tracking",
        Duration::from_secs(60),
        tracking,
    );
    let reset = |c: &mut Client| {
        let mut o = OperatorCommand {
            command: OperatorCommand::RESET,
            ..OperatorCommand::default()
        };
        c.operator.publish_stamped(&mut o, true).unwrap();
    };
    let cause = |c: &Client| c.last_status.map_or(0, |s| s.cause);

    // NaN: a non-finite raw sample stops the cell until a reset
    r.fault(SimFault::NAN, [0.0; 6], 0.05);
    until(
        &mut c,
        &mut r,
        "stopped on NaN",
        Duration::from_secs(20),
        |c| {
            c.last_status
                .is_some_and(|s| s.state == CellStatus::STOPPED && s.cause == 303)
        },
    );
    watch(&mut c, &mut r, Duration::from_millis(300));
    reset(&mut c);
    until(
        &mut c,
        &mut r,
        "tracking after the NaN",
        Duration::from_secs(20),
        tracking,
    );

    // infinity: the same
    r.fault(SimFault::INFINITE, [0.0; 6], 0.05);
    until(
        &mut c,
        &mut r,
        "stopped on infinity",
        Duration::from_secs(20),
        |c| {
            c.last_status
                .is_some_and(|s| s.state == CellStatus::STOPPED && s.cause == 303)
        },
    );
    watch(&mut c, &mut r, Duration::from_millis(300));
    reset(&mut c);
    until(
        &mut c,
        &mut r,
        "tracking after infinity",
        Duration::from_secs(20),
        tracking,
    );

    // a 1e6 N spike: beyond the sensor's range, refused by the pipeline; a warning, the cell
    // runs on
    r.fault(SimFault::SPIKE, [1e6, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0);
    until(
        &mut c,
        &mut r,
        "the refused-samples warning",
        Duration::from_secs(20),
        |c| {
            c.last_status
                .is_some_and(|s| s.state == CellStatus::RUNNING && s.cause == 530)
        },
    );
    assert!(tracking(&c), "the cell runs on through a refused spike");

    // a frozen sensor: no new sample, the reference goes invalid, the servo holds; then back
    r.fault(SimFault::FREEZE, [0.0; 6], 1.0);
    until(
        &mut c,
        &mut r,
        "the servo's hold (frozen sensor)",
        Duration::from_secs(20),
        |c| c.state.is_some_and(|s| s.mode == RobotState::HOLDING),
    );
    until(
        &mut c,
        &mut r,
        "tracking after the freeze",
        Duration::from_secs(30),
        tracking,
    );

    // a bias step of 70 N: felt as a push of 70 N, it bends x_c 0.35 m, beyond the 0.2 m the
    // deviation limit allows: the cell holds
    r.fault(SimFault::BIAS_STEP, [70.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0);
    until(
        &mut c,
        &mut r,
        "the deviation hold (bias step)",
        Duration::from_secs(30),
        |c| {
            c.last_status
                .is_some_and(|s| s.state == CellStatus::HOLDING && s.cause == 480)
        },
    );
    eprintln!("bias step: {}", c.last_status.unwrap().text());
    let _ = cause(&c);
    watch(&mut c, &mut r, Duration::from_millis(300));
    r.check_commands("wrench faults");
}

/// Goals: outside the workspace refused, far beyond the speed limit slowed down to it; and a
/// gain change that makes the admittance generate energy stops the cell (passivity).
#[test]
fn bad_goals_are_refused_or_shaped_and_an_energy_generating_gain_change_is_caught() {
    let name = unique("faults-goal");
    let cfg = config(&name);
    let _p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    let mut r = Recorder::open(&name);
    until(
        &mut c,
        &mut r,
        "the cell tracking",
        Duration::from_secs(60),
        tracking,
    );
    let x_d0 = pose(&c.reference.unwrap().goal);

    // outside the workspace box (z beyond 1.5 m): refused, x_d stays
    move_along_y(&mut c, 0.0, 1.0);
    let mut g = Goal {
        kind: Goal::KIND_TARGET,
        duration_s: 2.0,
        ..Goal::default()
    };
    let far =
        UnitDualQuat::from_rotation_translation(&x_d0.rotation(), &dq::Vec3::new(0.3, 0.0, 3.0));
    g.x = far.to_array();
    c.goal.publish_stamped(&mut g, true).unwrap();
    let k0 = c.cycle();
    until(
        &mut c,
        &mut r,
        "1 s of the simulator's time",
        Duration::from_secs(60),
        |c| c.cycle() > k0 + 1000,
    );
    let x_d = pose(&c.reference.unwrap().goal);
    let moved = (x_d.translation() - x_d0.translation()).norm();
    assert!(
        moved < 1e-9,
        "a goal outside the workspace moved x_d by {moved} m"
    );

    // 10 cm in 10 ms (10 m/s asked): slowed down to 0.25 m/s
    let target = move_along_y(&mut c, 0.1, 0.01);
    let k1 = c.cycle();
    let mut worst: f64 = 0.0;
    let mut prev: Option<(u64, dq::Vec3)> = None;
    let t = Instant::now();
    loop {
        c.poll();
        let r0 = c.reference.unwrap();
        let p = pose(&r0.goal).translation();
        if let Some((k, q)) = prev
            && r0.header.sequence > k
        {
            let v = (p - q).norm() / ((r0.header.sequence - k) as f64 * DT);
            worst = worst.max(v);
        }
        prev = Some((r0.header.sequence, p));
        if (p - target.translation()).norm() < 1e-6 {
            break;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "the move never ended"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let took = (c.cycle() - k1) as f64 * DT;
    eprintln!("a 10 cm move asked in 10 ms took {took:.3} s, peak x_d speed {worst:.3} m/s");
    assert!(worst <= 0.25 * 1.02, "x_d moved at {worst} m/s");
    // (the end is seen within 1e-6 m of the target, a little before the move's end)
    assert!(took >= 0.9 * 1.875 * 0.1 / 0.25, "took {took} s");

    // passivity: deflected 5 cm by a 10 N push, the stiffness raised tenfold: the spring's
    // energy rises nine times U = 2.25 J without any work through the port
    let mut push = bus::SimPush {
        wrench: [10.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        duration_s: 30.0,
        ..bus::SimPush::default()
    };
    c.push.publish_stamped(&mut push, true).unwrap();
    let k2 = c.cycle();
    until(&mut c, &mut r, "deflected", Duration::from_secs(60), |c| {
        c.cycle() > k2 + 3000
    });
    assert!(
        c.running,
        "the push alone holds nothing: {}",
        c.last_status.unwrap().text()
    );
    let mut gains = AdmittanceGains {
        law: AdmittanceGains::ACLOG,
        inertia: [1.5; 6],
        damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
        stiffness: [10.0, 10.0, 10.0, 2000.0, 2000.0, 2000.0],
        ..AdmittanceGains::default()
    };
    r.gains.publish_stamped(&mut gains, true).unwrap();
    until(
        &mut c,
        &mut r,
        "the passivity stop",
        Duration::from_secs(30),
        |c| {
            c.last_status
                .is_some_and(|s| s.state == CellStatus::STOPPED && s.cause == 520)
        },
    );
    let s = c.last_status.unwrap();
    eprintln!("passivity: {}", s.text());
    // (the value is the rise seen at the supervisor's first look after the swap: about nine
    // times the spring's energy then, more than the threshold in any case)
    assert!(s.value > s.limit && s.limit == 0.1, "{}", s.text());
    r.check_commands("goals and gains");
}
