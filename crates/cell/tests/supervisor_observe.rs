//! The supervisor's bookkeeping between cycles (`cell::supervisor::Observer`, `SequenceGaps`),
//! without shared memory: the end-effector's speed from successive poses, the wrench's rate,
//! the refused-sample counters' rise, and the raw sequence's gap rule.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::supervisor::{
    HoldReason, LimitKind, Limits, Observer, Process, SequenceGaps, SupervisorCore, Verdict,
    Watched, rotation_angle,
};
use dq::{UnitDualQuat, Vec3};
use nalgebra::Unit;

fn limits() -> Limits {
    Limits {
        joint_position: vec![(-2.0, 2.0); 2],
        joint_speed: vec![1.0; 2],
        joint_torque: vec![],
        workspace: [(-2.0, 2.0), (-2.0, 2.0), (-2.0, 2.0)],
        cartesian_speed: (0.25, 1.0),
        deviation: (0.2, 0.5),
        force: 100.0,
        moment: 10.0,
        wrench_rate: (5000.0, 500.0),
        passivity: (1.0, 0.1),
    }
}

fn core() -> SupervisorCore {
    let mut s = SupervisorCore::new(&[(Process::Servo, 1.0)]).with_limits(limits());
    s.heartbeat(Process::Servo, 0.0);
    s
}

fn pose(x: f64, angle: f64) -> UnitDualQuat {
    UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)),
        angle,
        &Vec3::new(x, 0.0, 0.5),
    )
}

fn limit_of(v: Verdict) -> Option<(LimitKind, f64, f64)> {
    match v.cause() {
        Some(HoldReason::Limit {
            what, limit, value, ..
        }) => Some((what, limit, value)),
        _ => None,
    }
}

const Z: (&[f64], &[f64], &[f64]) = (&[0.0; 2], &[0.0; 2], &[0.0; 2]);

#[test]
fn the_end_effector_speed_is_the_pose_change_over_the_servo_cycles_between_states() {
    // 1 ms servo; states 10 cycles apart: 2 mm in 10 ms is 0.2 m/s (within 0.25)
    let mut s = core();
    let mut o = Observer::new(1e-3);
    o.state(&mut s, 100, Z, &pose(0.0, 0.0));
    o.state(&mut s, 110, Z, &pose(0.002, 0.0));
    assert_eq!(s.verdict(0.01), Verdict::Run);
    // 3 mm in 10 ms is 0.3 m/s: beyond 0.25, the value reported
    o.state(&mut s, 120, Z, &pose(0.005, 0.0));
    let (what, limit, value) = limit_of(s.verdict(0.02)).unwrap();
    assert_eq!((what, limit), (LimitKind::LinearSpeed, 0.25));
    assert!((value - 0.3).abs() < 1e-9, "{value}");
    // a turn of 0.02 rad in 10 ms is 2 rad/s: beyond 1 rad/s
    let mut s = core();
    let mut o = Observer::new(1e-3);
    o.state(&mut s, 0, Z, &pose(0.0, 0.0));
    o.state(&mut s, 10, Z, &pose(0.0, 0.02));
    let (what, _, value) = limit_of(s.verdict(0.0)).unwrap();
    assert_eq!(what, LimitKind::AngularSpeed);
    assert!((value - 2.0).abs() < 1e-9, "{value}");
    // a state that does not advance (the same cycle again) gives no speed
    let mut s = core();
    let mut o = Observer::new(1e-3);
    o.state(&mut s, 5, Z, &pose(0.0, 0.0));
    o.state(&mut s, 5, Z, &pose(1.0, 0.0));
    assert_eq!(s.verdict(0.0), Verdict::Run);
}

#[test]
fn the_rotation_angle_folds_the_double_cover() {
    let a = pose(0.0, 0.3);
    let b = pose(0.0, 0.3 + 0.1);
    assert!((rotation_angle(&a, &b) - 0.1).abs() < 1e-12);
    // -b is the same pose
    let minus_b = UnitDualQuat::new_unchecked(-b.dual_quat());
    assert!((rotation_angle(&a, &minus_b) - 0.1).abs() < 1e-9);
}

#[test]
fn the_wrench_rate_and_refused_samples_are_counted_between_wrench_states() {
    let mut s = core();
    let mut o = Observer::new(1e-3);
    let w0 = [0.0; 6];
    let w1 = [60.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    o.wrench(&mut s, 0, true, &w0, (3, 0));
    // 60 N in 10 cycles (10 ms) is 6000 N/s, beyond 5000 N/s
    o.wrench(&mut s, 10, true, &w1, (3, 0));
    let (what, limit, value) = limit_of(s.verdict(0.0)).unwrap();
    assert_eq!((what, limit), (LimitKind::ForceRate, 5000.0));
    assert!((value - 6000.0).abs() < 1e-6, "{value}");
    // the counters' rise since the last state is what was refused (the first state only sets
    // the baseline)
    let mut s = core();
    let mut o = Observer::new(1e-3);
    o.wrench(&mut s, 0, false, &w0, (40, 2));
    assert_eq!(s.verdict(0.0), Verdict::Run);
    o.wrench(&mut s, 2, false, &w0, (43, 2));
    let (what, _, value) = limit_of(s.verdict(0.0)).unwrap();
    assert_eq!(what, LimitKind::RefusedSamples);
    assert_eq!(value, 3.0);
    // a rise of the non-finite count is a broken sensor
    o.wrench(&mut s, 4, false, &w0, (44, 3));
    assert_eq!(
        s.verdict(0.0).cause(),
        Some(HoldReason::NotFinite(Watched::RawWrench as u32))
    );
    // an invalid state's wrench is not checked against the force limit
    let mut s = core();
    let mut o = Observer::new(1e-3);
    o.wrench(&mut s, 0, false, &[500.0, 0.0, 0.0, 0.0, 0.0, 0.0], (0, 0));
    assert_eq!(s.verdict(0.0), Verdict::Run);
}

#[test]
fn a_gap_inside_a_batch_is_lost_samples_a_gap_after_a_full_buffer_is_not() {
    let mut g = SequenceGaps::default();
    g.begin();
    for s in [1, 2, 3] {
        g.sample(s);
    }
    assert_eq!(g.end(8), 0);
    // inside a batch: 5 and 6 missing
    g.begin();
    for s in [4, 7, 8] {
        g.sample(s);
    }
    assert_eq!(g.end(8), 2);
    // at the boundary of a batch that did not fill the buffer: 9 missing
    g.begin();
    for s in [10, 11] {
        g.sample(s);
    }
    assert_eq!(g.end(8), 1);
    // at the boundary of a batch that filled the buffer: the reader's own loss, not counted
    g.begin();
    for s in 20..28 {
        g.sample(s);
    }
    assert_eq!(g.end(8), 0);
    // but a gap inside that full batch still counts
    g.begin();
    for s in [28, 29, 31, 32, 33, 34, 35, 36] {
        g.sample(s);
    }
    assert_eq!(g.end(8), 1);
}
