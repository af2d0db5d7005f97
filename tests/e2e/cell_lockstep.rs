//! The cell's four real processes (`dqcell servo | admittance | supervisor | sim`) against the
//! simulator over iceoryx2, in lockstep (every number a function of the configuration):
//! - under a constant simulated push the compliant pose settles at the static deflection the
//!   admittance stiffness predicts (within 2 %), the end-effector tracks it, and after the push
//!   it returns within 1 mm and 0.5 deg of x_d;
//! - killing the admittance process makes the servo hold within 3 cycles;
//! - a restarted admittance starts at the measured pose (no jump in x_c) and takes up the goal
//!   the goal topic still holds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::time::{Duration, Instant};

use bus::{CellStatus, Goal, RobotState, SimPush};
use dq::UnitDualQuat;

use e2e::{Client, Processes, config, pose, unique};

#[test]
fn a_push_settles_x_c_at_f_over_k_and_the_arm_returns_after_it() {
    let name = unique("push");
    let cfg = config(&name);
    let _p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    c.until("the cell tracking", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == 1)
    });
    let (_, x_d) = {
        let r = c.reference.unwrap();
        (pose(&r.x), pose(&r.goal))
    };
    // 10 N along x for 8 s of the simulator's time (B_d / K_p = 0.75 s: settled after 8 s)
    let f = 10.0;
    let k0 = c.cycle();
    let mut p = SimPush {
        wrench: [f, 0.0, 0.0, 0.0, 0.0, 0.0],
        duration_s: 8.0,
        ..SimPush::default()
    };
    c.push.publish_stamped(&mut p, true).unwrap();
    c.until("7.5 s of pushing", Duration::from_secs(240), |c| {
        c.cycle() > k0 + 7500
    });
    let (x, x_c) = (pose(&c.state.unwrap().pose), pose(&c.reference.unwrap().x));
    let deflection = x_c.translation()[0] - x_d.translation()[0];
    let expected = f / 200.0;
    assert!(
        (deflection - expected).abs() < 0.02 * expected,
        "x_c moved {deflection} m along the push, K_p predicts {expected} m"
    );
    let lag = (x.translation() - x_c.translation()).norm();
    eprintln!("deflection {deflection} m (predicted {expected} m), tracking {lag} m");
    assert!(lag < 2e-3, "the arm tracks x_c: {lag} m");
    // released at 8 s; back after 8 s more
    c.until("the return", Duration::from_secs(240), |c| {
        c.cycle() > k0 + 16_000
    });
    let x = pose(&c.state.unwrap().pose);
    let back = (x.translation() - x_d.translation()).norm();
    let rel = (x.inverse() * x_d).rotation().angle();
    let angle = rel.min(2.0 * core::f64::consts::PI - rel);
    eprintln!("back within {back} m, {angle} rad");
    assert!(back < 1e-3, "returns within 1 mm: {back} m");
    assert!(angle < 0.5f64.to_radians(), "and 0.5 deg: {angle} rad");
}

#[test]
fn killing_the_admittance_makes_the_servo_hold_within_three_cycles() {
    let name = unique("kill");
    let cfg = config(&name);
    let mut p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    c.until("the cell tracking", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == 1)
    });
    c.until("some cycles", Duration::from_secs(30), |c| c.cycle() > 500);
    p.kill("admittance");
    // every state from now on, to find the first hold
    let mut last_ref = c.reference.map_or(0, |r| r.header.sequence);
    let mut first_hold = None;
    let t = Instant::now();
    while first_hold.is_none() && t.elapsed() < Duration::from_secs(30) {
        let _ = c
            .refs
            .for_each(|r| last_ref = last_ref.max(r.header.sequence));
        let _ = c.states.for_each(|s| {
            if s.mode == 2 && first_hold.is_none() && s.header.sequence > last_ref {
                first_hold = Some(s.header.sequence);
            }
        });
        std::thread::sleep(Duration::from_millis(1));
    }
    let first_hold = first_hold.expect("the servo never held");
    let _ = c
        .refs
        .for_each(|r| last_ref = last_ref.max(r.header.sequence));
    // a state carries the mode of the cycle before it: the hold began one cycle earlier
    let cycles = first_hold - 1 - last_ref;
    eprintln!(
        "last reference of cycle {last_ref}, hold from cycle {}",
        first_hold - 1
    );
    assert!(
        cycles <= 3,
        "the last reference was of cycle {last_ref}; the servo held from cycle {}",
        first_hold - 1
    );
}

/// A restarted admittance rejoins without a jump: its first valid reference is the measured pose
/// (to 1e-6), the goal the topic still holds is taken up from there, and the arm reaches it.
#[test]
fn a_restarted_admittance_starts_at_the_measured_pose() {
    let name = unique("restart");
    let cfg = config(&name);
    let mut p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    c.until("the cell tracking", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == 1)
    });
    let x0 = pose(&c.reference.unwrap().goal);
    let target = UnitDualQuat::from_rotation_translation(
        &x0.rotation(),
        &(x0.translation() + dq::Vec3::new(0.0, 0.04, 0.0)),
    );
    let mut g = Goal {
        kind: Goal::KIND_TARGET,
        x: target.to_array(),
        duration_s: 2.0,
        ..Goal::default()
    };
    c.goal.publish_stamped(&mut g, true).unwrap();
    let k0 = c.cycle();
    c.until("half the move", Duration::from_secs(60), |c| {
        c.cycle() > k0 + 1000
    });
    p.kill("admittance");
    let k_kill = c.cycle();
    c.until("the hold", Duration::from_secs(60), |c| {
        c.state.is_some_and(|s| s.mode == 2) && c.cycle() > k_kill + 5
    });
    p.restart("admittance", &cfg);
    let mut states: std::collections::HashMap<u64, [f64; 8]> = std::collections::HashMap::new();
    let mut first = None;
    let t = Instant::now();
    while first.is_none() && t.elapsed() < Duration::from_secs(60) {
        let _ = c.states.for_each(|s| {
            states.insert(s.header.sequence, s.pose);
        });
        let _ = c.refs.for_each(|r| {
            if first.is_none() && r.header.is_valid() && r.header.sequence > k_kill + 5 {
                first = Some(*r);
            }
        });
        std::thread::sleep(Duration::from_millis(1));
    }
    let first = first.expect("the restarted admittance never sent a valid reference");
    let _ = c.states.for_each(|s| {
        states.insert(s.header.sequence, s.pose);
    });
    let k = first.header.sequence;
    let nearest = states
        .keys()
        .copied()
        .min_by_key(|s| s.abs_diff(k))
        .expect("states received");
    assert!(
        nearest.abs_diff(k) <= 50,
        "state {nearest} for reference {k}"
    );
    let x = pose(&states[&nearest]);
    let jump = (pose(&first.x).translation() - x.translation()).norm();
    let xd = (pose(&first.goal).translation() - x.translation()).norm();
    eprintln!(
        "restart: x_c starts {jump} m from the measured pose (reference {k}, state {nearest}); x_d {xd} m from it"
    );
    assert!(jump < 1e-6, "x_c jumps by {jump} m on the restart");
    let k1 = c.cycle();
    c.until("the target", Duration::from_secs(120), |c| {
        c.cycle() > k1 + 8000
    });
    let x = pose(&c.state.unwrap().pose);
    let off = (x.translation() - target.translation()).norm();
    let r = c.reference.unwrap();
    eprintln!(
        "restart: {off} m from the target after 8 s; x_d {} m from the target",
        (pose(&r.goal).translation() - target.translation()).norm()
    );
    assert!(off < 1e-3, "reaches the goal again: {off} m away");
}

/// A wrench beyond the supervisor's force limit (150 N by default) stops the cell (a hold that
/// lasts until an operator's reset, even after the force has gone), and the
/// status says which limit, with the limit and the value.
#[test]
fn a_force_beyond_the_limit_stops_the_cell_with_its_cause_until_a_reset() {
    let name = unique("force");
    let cfg = config(&name);
    let _p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    c.until("the cell tracking", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == 1)
    });
    let mut push = SimPush {
        wrench: [0.0, 0.0, -200.0, 0.0, 0.0, 0.0],
        duration_s: 5.0,
        ..SimPush::default()
    };
    let k_push = c.cycle();
    c.push.publish_stamped(&mut push, true).unwrap();
    // a force beyond its limit stops the cell (docs/safety.md): hold until an operator's reset
    c.until("the supervisor's stop", Duration::from_secs(60), |c| {
        c.last_status
            .is_some_and(|s| s.state == CellStatus::STOPPED && (430..440).contains(&s.cause))
    });
    let s = c.last_status.unwrap();
    assert_eq!(s.limit, 150.0, "{}", s.text());
    assert!(
        s.value > 150.0 && s.text().contains("force"),
        "{}",
        s.text()
    );
    c.until("the servo's hold", Duration::from_secs(60), |c| {
        c.state.is_some_and(|s| s.mode == RobotState::HOLDING)
    });
    // the push is over (5 s of the simulator's time): still stopped, until the operator resets
    c.until("the push's end", Duration::from_secs(120), |c| {
        c.cycle() > k_push + 6000
    });
    std::thread::sleep(Duration::from_millis(300));
    c.poll();
    let s = c.last_status.unwrap();
    assert_eq!(s.state, CellStatus::STOPPED, "{}", s.text());
    let mut reset = bus::OperatorCommand {
        command: bus::OperatorCommand::RESET,
        ..bus::OperatorCommand::default()
    };
    c.operator.publish_stamped(&mut reset, true).unwrap();
    c.until("running after the reset", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == RobotState::TRACKING)
    });
}
