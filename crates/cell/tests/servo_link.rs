//! The servo over a robot link that drops commands (FRI under load): it goes on from where
//! the robot is commanded, so a dropped command is never made up for by a double step; and
//! while the link does not take commands it holds at rest where the robot is.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::servo::{HoldCause, InnerLoop, ServoCore, ServoInput, ServoMode};
use control::admittance::PoseTrajectory;
use model::ChainData;
use model::kinematics::forward_kinematics;

mod common;
use common::lwr;

const Q0: [f64; 7] = [0.0, 0.5, 1.2, -1.4, 0.0, 0.6, 0.0];
const SPEED: f64 = 0.2;
const DT: f64 = 1e-3;

#[test]
fn a_dropped_command_is_not_made_up_for_and_monitor_mode_holds_where_the_robot_is() {
    let chain = lwr();
    let mut data = ChainData::new(&chain);
    let x0 = *forward_kinematics(&chain, &mut data, &Q0).unwrap();
    // a reference 10 cm away: the servo runs at its speed limit
    let target = dq::UnitDualQuat::from_rotation_translation(
        &x0.rotation(),
        &(x0.translation() + dq::Vec3::new(0.1, 0.0, 0.0)),
    );
    let reference = Some((PoseTrajectory::at_rest(target), true));
    let mut servo = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 2.0)
        .unwrap()
        .with_hold_time(0.2)
        .unwrap();
    // the robot: applies a command unless it is dropped (every 7th here)
    let mut robot = Q0.to_vec();
    let mut worst_step: f64 = 0.0;
    for k in 0..2000 {
        let commanded = robot.clone();
        let cmd = servo
            .step(
                &ServoInput {
                    q: &robot,
                    reference,
                    hold: false,
                    link_hold: None,
                    commanded: Some(&commanded),
                },
                DT,
            )
            .unwrap()
            .clone();
        for (c, r) in cmd.q.iter().zip(&robot) {
            worst_step = worst_step.max((c - r).abs());
        }
        if k % 7 != 3 {
            robot.copy_from_slice(&cmd.q);
        }
    }
    assert_eq!(servo.mode(), ServoMode::Tracking);
    assert!(
        worst_step <= SPEED * DT + 1e-12,
        "a command {worst_step} rad from where the robot is, beyond one step"
    );
    // the robot stops taking commands: the servo holds where the robot commands, at rest
    let held = robot.clone();
    let cmd = servo
        .step(
            &ServoInput {
                q: &robot,
                reference,
                hold: false,
                link_hold: Some(&held),
                commanded: Some(&held),
            },
            DT,
        )
        .unwrap()
        .clone();
    assert_eq!(servo.hold_cause(), Some(HoldCause::Link));
    assert_eq!(cmd.q, held);
    assert!(cmd.qd.iter().all(|v| *v == 0.0));
    // and commanding resumes from there, within one step
    let cmd = servo
        .step(
            &ServoInput {
                q: &robot,
                reference,
                hold: false,
                link_hold: None,
                commanded: Some(&held),
            },
            DT,
        )
        .unwrap()
        .clone();
    for (c, h) in cmd.q.iter().zip(&held) {
        assert!((c - h).abs() <= SPEED * DT + 1e-12);
    }
}

#[test]
fn a_reference_that_jumps_is_shaped_by_the_speed_and_acceleration_clamps() {
    let chain = lwr();
    let mut data = ChainData::new(&chain);
    let x0 = *forward_kinematics(&chain, &mut data, &Q0).unwrap();
    let mut servo = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 2.0)
        .unwrap()
        .with_hold_time(0.2)
        .unwrap();
    let here = Some((PoseTrajectory::at_rest(x0), true));
    // at rest on the reference, then the reference jumps 10 cm and 0.5 rad
    let jumped = x0
        * dq::UnitDualQuat::from_rotation_translation(
            &dq::UnitQuat::from_axis_angle(&dq::Vec3::z_axis(), 0.5),
            &dq::Vec3::new(0.1, 0.0, 0.0),
        );
    let there = Some((PoseTrajectory::at_rest(jumped), true));
    let mut q = Q0.to_vec();
    let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
    let (mut max_speed, mut max_step, mut max_dqd) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..8000 {
        let reference = if k < 100 { here } else { there };
        let cmd = servo
            .step(
                &ServoInput {
                    q: &q,
                    reference,
                    hold: false,
                    link_hold: None,
                    commanded: None,
                },
                DT,
            )
            .unwrap()
            .clone();
        assert!(cmd.q.iter().chain(&cmd.qd).all(|v| v.is_finite()));
        for (i, v) in cmd.qd.iter().enumerate() {
            max_speed = max_speed.max(v.abs());
            if let Some((pq, pqd)) = &prev {
                max_step = max_step.max((cmd.q[i] - pq[i]).abs());
                max_dqd = max_dqd.max((v - pqd[i]).abs());
            }
        }
        prev = Some((cmd.q.clone(), cmd.qd.clone()));
        q.copy_from_slice(&cmd.q);
    }
    // never passed through: at most the speed clamp, one step a cycle, and the acceleration
    // clamp (10 rad/s^2, twice over one period for the speed clamp's rescaling)
    assert!(max_speed <= SPEED + 1e-12, "{max_speed} rad/s");
    assert!(max_step <= SPEED * DT + 1e-12, "{max_step} rad in a cycle");
    assert!(
        max_dqd <= 2.0 * 10.0 * DT + 1e-12,
        "{max_dqd} rad/s in a cycle"
    );
    // and it gets there
    let x = *forward_kinematics(&chain, &mut data, &q).unwrap();
    let off = (x.translation() - jumped.translation()).norm();
    assert!(off < 1e-3, "{off} m from the jumped reference after 7.9 s");
}
