//! A move within the supervisor's limits (`GoalTrajectory::move_to_within`): a target outside
//! the workspace box is refused and the goal in effect stays; a move too fast is slowed down so
//! that the sampled trajectory never passes the linear and angular speed limits, whichever way
//! round the target's dual quaternion is given.
#![allow(clippy::unwrap_used, missing_docs)]

use cell::goal::{GoalError, GoalLimits, GoalTrajectory};
use dq::{UnitDualQuat, UnitQuat, Vec3};

fn pose(p: [f64; 3], r: [f64; 3]) -> UnitDualQuat {
    let r = Vec3::new(r[0], r[1], r[2]);
    UnitDualQuat::from_rotation_translation(
        &UnitQuat::exp(&(r / 2.0)),
        &Vec3::new(p[0], p[1], p[2]),
    )
}

const LIMITS: GoalLimits = GoalLimits {
    workspace: [(-1.0, 1.0), (-1.0, 1.0), (0.0, 1.5)],
    linear_speed: 0.25,
    angular_speed: 1.0,
};

/// The largest linear (m/s) and angular (rad/s) speed of the trajectory, by finite differences
/// of its sampled poses (independent of the trajectory's own derivatives), and where it ends.
fn peak_speeds(g: &mut GoalTrajectory, duration: f64) -> (f64, f64, UnitDualQuat) {
    let h = 1e-3;
    let (mut v, mut w) = (0.0f64, 0.0f64);
    let mut prev = g.sample().x;
    let steps = (duration / h).ceil() as usize + 10;
    for _ in 0..steps {
        g.advance(h);
        let x = g.sample().x;
        v = v.max((x.translation() - prev.translation()).norm() / h);
        let dr = prev.rotation().inverse() * x.rotation();
        // the angle of a unit quaternion (either sign)
        let c = dr.quat().w.abs().min(1.0);
        w = w.max(2.0 * c.acos() / h);
        prev = x;
    }
    (v, w, prev)
}

#[test]
fn a_target_outside_the_workspace_is_refused_and_the_goal_stays() {
    let start = pose([0.3, 0.0, 0.6], [0.0, 0.0, 0.0]);
    let mut g = GoalTrajectory::hold(start);
    let before = g.sample();
    for (p, axis) in [
        ([1.2, 0.0, 0.6], 0),
        ([0.3, -1.5, 0.6], 1),
        ([0.3, 0.0, -0.1], 2),
    ] {
        let e = g
            .move_to_within(&pose(p, [0.0; 3]).dual_quat(), 10.0, &LIMITS)
            .unwrap_err();
        assert!(
            matches!(e, GoalError::OutsideWorkspace { axis: a, .. } if a == axis),
            "{e:?}"
        );
        g.advance(1.0);
        assert_eq!(g.sample(), before);
    }
}

#[test]
fn a_fast_translation_is_slowed_to_the_linear_speed_limit() {
    let start = pose([0.3, 0.0, 0.6], [3.0, 0.0, 0.0]);
    let target = pose([0.3, 0.5, 0.6], [3.0, 0.0, 0.0]);
    let mut g = GoalTrajectory::hold(start);
    let used = g.move_to_within(&target.dual_quat(), 1.0, &LIMITS).unwrap();
    // minimum jerk: peak speed 1.875 d / T, so T >= 1.875 * 0.5 / 0.25 = 3.75 s
    assert!((3.75..3.75 * 1.05).contains(&used), "{used}");
    let (v, _, end) = peak_speeds(&mut g, used);
    assert!(v <= LIMITS.linear_speed * 1.001, "peak {v} m/s");
    assert!(
        v >= LIMITS.linear_speed * 0.9,
        "peak {v} m/s: slowed more than needed"
    );
    assert!((end.translation() - target.translation()).norm() < 1e-9);
    // a duration long enough is kept as given
    let mut g = GoalTrajectory::hold(start);
    assert_eq!(
        g.move_to_within(&target.dual_quat(), 8.0, &LIMITS).unwrap(),
        8.0
    );
    let (v, _, _) = peak_speeds(&mut g, 8.0);
    assert!((v - 1.875 * 0.5 / 8.0).abs() < 1e-3, "{v}");
}

#[test]
fn a_fast_rotation_is_slowed_the_short_way_whichever_sign_the_target_has() {
    let start = pose([0.3, 0.0, 0.6], [0.0, 0.0, 0.0]);
    // 2 rad about z: the short way is 2 rad, the long way 2 pi - 2 = 4.28 rad
    let target = pose([0.3, 0.0, 0.6], [0.0, 0.0, 2.0]);
    let mut plus = GoalTrajectory::hold(start);
    let used_plus = plus
        .move_to_within(&target.dual_quat(), 0.5, &LIMITS)
        .unwrap();
    let mut minus = GoalTrajectory::hold(start);
    let used_minus = minus
        .move_to_within(&target.dual_quat().scale(-1.0), 0.5, &LIMITS)
        .unwrap();
    // T >= 1.875 * 2 / 1 = 3.75 s, for both representatives of the same pose
    assert!((3.75..3.75 * 1.05).contains(&used_plus), "{used_plus}");
    assert!(
        (used_minus - used_plus).abs() < 1e-12,
        "{used_minus} vs {used_plus}"
    );
    for g in [&mut plus, &mut minus] {
        let (_, w, end) = peak_speeds(g, used_plus);
        assert!(w <= LIMITS.angular_speed * 1.001, "peak {w} rad/s");
        assert!(w >= LIMITS.angular_speed * 0.9, "peak {w} rad/s");
        let dr = end.rotation().inverse() * target.rotation();
        assert!(dr.quat().w.abs() > 1.0 - 1e-12, "did not end at the target");
    }
}
