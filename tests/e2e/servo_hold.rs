//! The simulated robot refusing commands in the middle of a push (issue 16: the status tells the
//! truth, no wind-up while held), against the cell's real processes, over FRI (the shipped
//! configuration on loopback: the simulated cabinet's drives off, it leaves command mode) and in
//! lockstep over shared memory (the simulator's measurements marked invalid):
//!
//! - while it refuses, the cell's status says HOLDING with the servo's cause 906 (never
//!   "running"), and x_c stays at the standing arm (re-anchored: `|x - x_c|` measured);
//! - once it takes commands again, the status runs again, `|x - x_c|` at the resume is under
//!   1 mm, the first commands are within the servo's clamps, the passivity monitor saw no
//!   generation, and the push goes on deflecting x_c to f / K;
//! - over FRI, `cellctl status` during the refusal says so (holding, 906, its words) and
//!   `cellctl stats` shows the servo's answer time and its link (`target/<profile>/cellctl`
//!   built, as `cellctl_tools.rs` needs it).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{
    AdmittanceEnergy, Cell, CellStatus, CompliantReference, JointCommand, Process, RobotState,
    ServoStatus, SimFault, SimPush,
};
use e2e::{Processes, free_ports, fri_config, pose, unique};

/// The servo's clamps in the shipped configuration: joint speed (rad/s), acceleration
/// (rad/s^2), and its period (s).
const SPEED_LIMIT: f64 = 0.2;
const ACCELERATION_LIMIT: f64 = 10.0;
const DT: f64 = 1e-3;
/// The push (N along x) and the stiffness (N/m): f / K = 5 cm.
const PUSH_N: f64 = 10.0;
const K_P: f64 = 200.0;

/// `target/<profile>/cellctl`, beside this test's own executable, started on `args` with its
/// output piped.
fn cellctl(args: &[&str]) -> Child {
    let me = std::env::current_exe().unwrap();
    let exe = me.parent().unwrap().parent().unwrap().join("cellctl");
    assert!(
        exe.is_file(),
        "{} is not built: `cargo build -p cellctl`",
        exe.display()
    );
    Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Everything the cell publishes while the test watches, kept.
struct Record {
    states: bus::Subscriber<RobotState>,
    refs: bus::Subscriber<CompliantReference>,
    statuses: bus::Subscriber<CellStatus>,
    servo: bus::Subscriber<ServoStatus>,
    commands: bus::Subscriber<JointCommand>,
    energy: bus::Subscriber<AdmittanceEnergy>,
    push: bus::Publisher<SimPush>,
    fault: bus::Publisher<SimFault>,
    /// `(cycle, mode, x)`.
    state: Vec<(u64, u32, [f64; 3])>,
    /// `(cycle, valid, x_c, x_d)`.
    reference: Vec<(u64, bool, [f64; 3], [f64; 3])>,
    /// `(stamp, state, cause, text)`.
    status: Vec<(u64, u32, u32, String)>,
    /// `(stamp, hold, link_state)`.
    servo_status: Vec<(u64, u32, u32)>,
    command: Vec<JointCommand>,
    /// `(stamp, generated)`.
    generated: Vec<(u64, f64)>,
    _cell: Cell,
}

fn xyz(v: &[f64; 8]) -> [f64; 3] {
    let p = pose(v).translation();
    [p[0], p[1], p[2]]
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

impl Record {
    fn open(name: &str) -> Record {
        let cell = Cell::open(name, Process::Client).unwrap();
        Record {
            states: cell.subscriber().unwrap(),
            refs: cell.subscriber().unwrap(),
            statuses: cell.subscriber().unwrap(),
            servo: cell.subscriber().unwrap(),
            commands: cell.subscriber().unwrap(),
            energy: cell.subscriber().unwrap(),
            push: cell.publisher().unwrap(),
            fault: cell.publisher().unwrap(),
            state: Vec::new(),
            reference: Vec::new(),
            status: Vec::new(),
            servo_status: Vec::new(),
            command: Vec::new(),
            generated: Vec::new(),
            _cell: cell,
        }
    }

    fn poll(&mut self) {
        let (state, reference) = (&mut self.state, &mut self.reference);
        let _ = self.states.for_each(|s| {
            if s.mode != RobotState::STARTING {
                state.push((s.header.sequence, s.mode, xyz(&s.pose)));
            }
        });
        let _ = self.refs.for_each(|r| {
            reference.push((
                r.header.sequence,
                r.header.is_valid(),
                xyz(&r.x),
                xyz(&r.goal),
            ));
        });
        let status = &mut self.status;
        let _ = self.statuses.for_each(|s| {
            status.push((
                s.header.timestamp_ns,
                s.state,
                s.cause,
                s.text().to_string(),
            ));
        });
        let servo = &mut self.servo_status;
        let _ = self.servo.for_each(|s| {
            servo.push((s.header.timestamp_ns, s.hold, s.link_state));
        });
        let command = &mut self.command;
        let _ = self.commands.for_each(|c| command.push(*c));
        let generated = &mut self.generated;
        let _ = self.energy.for_each(|e| {
            generated.push((e.header.timestamp_ns, e.generated));
        });
    }

    fn cycle(&self) -> u64 {
        self.state.last().map_or(0, |s| s.0)
    }

    fn running(&self) -> bool {
        self.status
            .last()
            .is_some_and(|s| s.1 == CellStatus::RUNNING)
    }

    fn until(&mut self, what: &str, timeout: Duration, f: impl Fn(&Record) -> bool) {
        let t = Instant::now();
        loop {
            self.poll();
            if f(self) {
                return;
            }
            assert!(
                t.elapsed() < timeout,
                "timed out waiting for: {what}; the status says: {:?}",
                self.status.last()
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The run: tracking, a 10 N push for 5 s, the robot refusing commands from 1 s into it for
/// 1 s, 2.5 s more; then every assertion, on what was recorded. With `tools`, `cellctl status`
/// and `cellctl stats` are asked during the refusal.
fn push_while_refused(name: &str, config: &PathBuf, tools: bool) {
    let _p = Processes::start(config, name);
    let mut r = Record::open(name);
    r.until("the cell tracking", Duration::from_secs(90), |r| {
        r.running()
            && r.state.last().is_some_and(|s| s.1 == RobotState::TRACKING)
            && r.reference.last().is_some_and(|x| x.1)
    });
    let k_push = r.cycle();
    let mut push = SimPush {
        wrench: [PUSH_N, 0.0, 0.0, 0.0, 0.0, 0.0],
        duration_s: 5.0,
        ..SimPush::default()
    };
    r.push.publish_stamped(&mut push, true).unwrap();
    r.until("1 s of the push", Duration::from_secs(60), |r| {
        r.cycle() >= k_push + 1000
    });
    let mut fault = SimFault {
        kind: SimFault::DRIVES_OFF,
        duration_s: 1.0,
        ..SimFault::default()
    };
    r.fault.publish_stamped(&mut fault, true).unwrap();
    let t_fault = fault.header.timestamp_ns;
    let k_fault = r.cycle();
    r.until("the servo's hold", Duration::from_secs(30), |r| {
        r.state
            .iter()
            .any(|s| s.0 > k_fault && s.1 == RobotState::HOLDING)
    });
    // the operator's tools, asked while it refuses (they run beside the recording)
    let asked = tools.then(|| {
        std::thread::sleep(Duration::from_millis(50));
        (
            cellctl(&["status", "--json", "--cell", name]),
            cellctl(&["stats", "--cell", name]),
        )
    });
    r.until("the servo tracking again", Duration::from_secs(60), |r| {
        let held = r
            .state
            .iter()
            .position(|s| s.0 > k_fault && s.1 == RobotState::HOLDING);
        held.is_some_and(|h| r.state[h..].iter().any(|s| s.1 == RobotState::TRACKING))
    });
    r.until("the status running again", Duration::from_secs(30), |r| {
        r.running()
    });
    r.until("2.5 s after the resume", Duration::from_secs(60), |r| {
        r.cycle() >= k_fault + 1000 + 2600
    });

    // the hold, in the servo's cycles: from the first held state to the first tracking one
    let h0 = r
        .state
        .iter()
        .position(|s| s.0 > k_fault && s.1 == RobotState::HOLDING)
        .unwrap();
    let k_hold = r.state[h0].0;
    let k_resume = r.state[h0..]
        .iter()
        .find(|s| s.1 == RobotState::TRACKING)
        .unwrap()
        .0;
    let held_cycles = k_resume - k_hold;
    // (a state carries the mode before its cycle's step: the servo tracked from k_resume - 1)
    assert!(
        (900..=1200).contains(&held_cycles),
        "the servo held {held_cycles} cycles for a 1 s refusal"
    );

    // the status while the servo said it held for the link (stamps): HOLDING, cause 906,
    // never running, from two of the supervisor's cycles after the servo's first such word
    // (over FRI the link holds at start too, until the cabinet is in command mode)
    let link_hold: Vec<&(u64, u32, u32)> = r
        .servo_status
        .iter()
        .filter(|s| s.0 > t_fault && s.1 == ServoStatus::HOLD_LINK)
        .collect();
    let (t0, t1) = (link_hold[0].0, link_hold.last().unwrap().0);
    assert!(
        link_hold
            .iter()
            .all(|s| s.2 != ServoStatus::LINK_COMMANDING),
        "the link's state while it refuses"
    );
    let during: Vec<&(u64, u32, u32, String)> = r
        .status
        .iter()
        .filter(|s| s.0 > t0 + 20_000_000 && s.0 < t1)
        .collect();
    assert!(during.len() >= 10, "{} statuses while held", during.len());
    for s in &during {
        assert_eq!(
            (s.1, s.2),
            (CellStatus::HOLDING, 906),
            "the status while the robot refuses: {s:?}"
        );
    }
    let text = &during[0].3;
    eprintln!("while refused the status says: {text:?}");
    assert!(
        text.starts_with("holding: the servo holds: the robot does not take commands (")
            && text.contains("quality"),
        "{text}"
    );
    assert!(
        r.status.iter().all(|s| s.1 != CellStatus::STOPPED),
        "stopped: {:?}",
        r.status.iter().find(|s| s.1 == CellStatus::STOPPED)
    );
    let running_again = r
        .status
        .iter()
        .find(|s| s.0 > t1 && s.1 == CellStatus::RUNNING)
        .expect("running again");
    eprintln!(
        "status running {:.0} ms after the servo's last link hold",
        (running_again.0 - t1) as f64 * 1e-6
    );

    // what the operator's tools said while it refused
    if let Some((status, stats)) = asked {
        let status = status.wait_with_output().unwrap();
        let stats = stats.wait_with_output().unwrap();
        assert!(status.status.success(), "{status:?}");
        assert!(stats.status.success(), "{stats:?}");
        let v: serde_json::Value =
            serde_json::from_str(String::from_utf8_lossy(&status.stdout).trim()).unwrap();
        let stamp = v["header"]["timestamp_ns"].as_u64().unwrap();
        eprintln!(
            "cellctl status (at {:.0} ms into the refusal): {} {} ({}): {}",
            stamp.saturating_sub(t0) as f64 * 1e-6,
            v["state_name"],
            v["cause"],
            v["cause_text"],
            v["text"]
        );
        if stamp > t0 + 20_000_000 && stamp < t1 {
            assert_eq!(v["state_name"], "holding", "{v}");
            assert_eq!(v["cause"], 906, "{v}");
            assert!(
                v["cause_text"]
                    .as_str()
                    .unwrap()
                    .contains("the servo holds: the robot does not take commands"),
                "{v}"
            );
        } else {
            eprintln!("(cellctl status came outside the refusal on this machine: not checked)");
        }
        let stats = String::from_utf8_lossy(&stats.stdout).into_owned();
        eprintln!("cellctl stats:\n{stats}");
        assert!(
            stats.contains("servo       (status   ) answer ")
                && stats.contains("servo link  (status   ) "),
            "{stats}"
        );
    }

    // |x - x_c|: each reference against the state of its cycle
    let poses: std::collections::HashMap<u64, [f64; 3]> =
        r.state.iter().map(|s| (s.0, s.2)).collect();
    let x_at = |k: u64| poses.get(&k).copied();
    let gap = |(k, _, x_c, _): &(u64, bool, [f64; 3], [f64; 3])| x_at(*k).map(|x| dist(&x, x_c));
    // from two admittance cycles into the hold (it sees the hold a cycle late) to the resume
    let held: Vec<f64> = r
        .reference
        .iter()
        .filter(|x| x.0 >= k_hold + 4 && x.0 < k_resume)
        .filter_map(gap)
        .collect();
    let onset = r
        .reference
        .iter()
        .filter(|x| x.0 >= k_hold.saturating_sub(2) && x.0 < k_hold + 4)
        .filter_map(gap)
        .fold(0.0f64, f64::max);
    let held_worst = held.iter().copied().fold(0.0f64, f64::max);
    let held_mean = held.iter().sum::<f64>() / held.len().max(1) as f64;
    // at the resume: the reference the first tracking cycle followed, against the arm then
    let last_ref = r.reference.iter().rfind(|x| x.0 < k_resume).unwrap();
    let x_resume = x_at(k_resume - 1)
        .or_else(|| x_at(k_resume))
        .expect("the state at the resume");
    let at_resume = dist(&x_resume, &last_ref.2).max(gap(last_ref).unwrap_or(0.0));
    eprintln!(
        "held {held_cycles} cycles: |x - x_c| {:.3} mm at the onset, at most {:.3} mm (mean \
         {:.3} mm, {} references) while held, {:.3} mm at the resume",
        onset * 1e3,
        held_worst * 1e3,
        held_mean * 1e3,
        held.len(),
        at_resume * 1e3
    );
    assert!(held.len() > 100, "{} references while held", held.len());
    assert!(
        held_worst < 1e-3,
        "x_c left the standing arm by {held_worst} m"
    );
    assert!(at_resume < 1e-3, "|x - x_c| at the resume: {at_resume} m");

    // the first commands after the resume (and every command of the run) within the clamps;
    // not those the robot did not take (FRI's link publishes the servo's hold commands for its
    // observers while the cabinet echoes its own position; the shared-memory links publish
    // none): from the cycle of the first held state's step to the first tracking one's
    let carried = |k: u64| !(k + 1 >= k_hold && k + 1 < k_resume);
    for w in r.command.windows(2) {
        assert!(w[1].all_finite(), "a non-finite command");
    }
    let (mut step, mut speed, mut dqd) = (0.0f64, 0.0f64, 0.0f64);
    let (mut first_step, mut first_speed) = (0.0f64, 0.0f64);
    let mut first_seen = 0;
    for w in r.command.windows(2) {
        let (p, c) = (&w[0], &w[1]);
        if !carried(c.header.sequence) {
            continue;
        }
        let n = c.n as usize;
        let first =
            c.header.sequence >= k_resume.saturating_sub(1) && c.header.sequence < k_resume + 200;
        for i in 0..n {
            speed = speed.max(c.qd[i].abs());
            if first {
                first_speed = first_speed.max(c.qd[i].abs());
            }
        }
        if c.header.sequence == p.header.sequence + 1 && carried(p.header.sequence) {
            for i in 0..n {
                step = step.max((c.q[i] - p.q[i]).abs());
                dqd = dqd.max((c.qd[i] - p.qd[i]).abs());
                if first {
                    first_step = first_step.max((c.q[i] - p.q[i]).abs());
                }
            }
            first_seen += usize::from(first);
        }
    }
    eprintln!(
        "first 200 commands after the resume ({first_seen} pairs seen): step at most {:.2e} rad, \
         speed {:.4} rad/s; the whole run: step {:.2e} rad, speed {:.4} rad/s, speed change \
         {:.2e} rad/s",
        first_step, first_speed, step, speed, dqd
    );
    assert!(
        first_seen > 20,
        "{first_seen} consecutive commands seen after the resume"
    );
    assert!(
        speed <= SPEED_LIMIT + 1e-9,
        "a joint commanded at {speed} rad/s"
    );
    assert!(
        step <= SPEED_LIMIT * DT + 1e-9,
        "a command stepped {step} rad in one cycle"
    );
    assert!(
        dqd <= 2.0 * ACCELERATION_LIMIT * DT + 1e-9,
        "a joint's commanded speed jumped {dqd} rad/s in one cycle"
    );

    // the passivity monitor's account: its rise from its lowest (what the monitor checks over
    // its window), while held, and from the hold to 1 s after it
    let (mut lowest, mut held_rise, mut rise) = (f64::INFINITY, 0.0f64, 0.0f64);
    for &(t, g) in r.generated.iter().filter(|g| g.0 > t0) {
        lowest = lowest.min(g);
        if t <= t1 {
            held_rise = held_rise.max(g - lowest);
        }
        if t <= t1 + 1_000_000_000 {
            rise = rise.max(g - lowest);
        }
    }
    eprintln!(
        "generated: rose {held_rise:.2e} J while held, {rise:.2e} J until 1 s after (the \
         monitor's threshold 0.1 J)"
    );
    assert!(
        held_rise < 1e-9 && rise < 1e-3,
        "the admittance generated {held_rise} J while held, {rise} J across the hold"
    );

    // the push deflects x_c on once commanding resumes: toward f / K
    let defl = |k: u64| {
        r.reference
            .iter()
            .rfind(|x| x.1 && x.0 <= k)
            .map(|x| x.2[0] - x.3[0])
            .unwrap()
    };
    let (d_resume, d_after) = (defl(k_resume), defl(k_resume + 2500));
    eprintln!(
        "deflection of x_c: {:.2} mm at the resume, {:.2} mm 2.5 s later (f / K = {:.1} mm)",
        d_resume * 1e3,
        d_after * 1e3,
        PUSH_N / K_P * 1e3
    );
    assert!(
        d_after > d_resume + 5e-3,
        "the push did not deflect x_c on: {d_resume} m, then {d_after} m"
    );
    let expected = PUSH_N / K_P;
    assert!(
        (d_after - expected).abs() < 0.05 * expected,
        "x_c deflected {d_after} m, f / K = {expected} m"
    );
}

#[test]
fn over_fri_the_cabinet_refusing_commands_mid_push_holds_the_status_and_x_c_at_the_arm() {
    let name = format!("e2e-hold-fri-{}", std::process::id());
    let cfg = fri_config(&name, free_ports());
    push_while_refused(&name, &cfg, true);
}

#[test]
fn in_lockstep_the_simulator_refusing_commands_mid_push_holds_the_status_and_x_c_at_the_arm() {
    let name = unique("hold-lock");
    let cfg = e2e::config(&name);
    push_while_refused(&name, &cfg, false);
}
