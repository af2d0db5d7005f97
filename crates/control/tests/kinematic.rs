//! The kinematic controllers on the LWR4+: exponential decay of the log error (first order),
//! the second-order error dynamics, and the dissipative term stopping self-motion.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use control::Spd6;
use control::admittance::PoseTrajectory;
use control::kinematic::{
    FirstOrderKinematic, FirstOrderParams, SecondOrderKinematic, SecondOrderParams,
};
use dq::Vec6;
use model::kinematics::{forward_kinematics, pose_jacobian};
use model::{ChainData, Robot, SerialChain};
use nalgebra::DVector;

fn lwr() -> SerialChain {
    match common::load("lwr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

const Q0: [f64; 7] = [0.0, 0.5, 0.0, -1.4, 0.0, 0.9, 0.0];
const QG: [f64; 7] = [0.3, 0.7, -0.2, -1.1, 0.3, 0.6, 0.4];

fn goal(chain: &SerialChain) -> PoseTrajectory {
    let mut d = ChainData::new(chain);
    PoseTrajectory::at_rest(*forward_kinematics(chain, &mut d, &QG).unwrap())
}

#[test]
fn first_order_error_decays_as_exp_minus_kp_t() {
    let chain = lwr();
    let k = 2.0;
    let mut c = FirstOrderKinematic::new(
        FirstOrderParams {
            gain: Spd6::scaled_identity(k).unwrap(),
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    let reference = goal(&chain);
    let dt = 1e-4;
    let mut q = Q0.to_vec();
    let mut y0 = Vec6::zeros();
    for step in 0..=20_000 {
        let qd = c.step(&chain, &q, &reference, dt).unwrap().to_vec();
        let y = *c.error();
        if step == 0 {
            y0 = y;
            assert!(y0.norm() > 0.1);
        }
        let t = step as f64 * dt;
        // ydot = -K_P y: y(t) = y(0) e^{-k t}, up to the O(dt) of the joint integration
        let expected = y0 * (-k * t).exp();
        assert!(
            (y - expected).norm() < 2e-3 * y0.norm(),
            "t = {t}: {y} vs {expected}"
        );
        for (qi, v) in q.iter_mut().zip(&qd) {
            *qi += dt * v;
        }
    }
}

#[test]
fn second_order_follows_its_error_dynamics_and_converges() {
    let chain = lwr();
    let (kp, kd) = (25.0, 10.0);
    let mut c = SecondOrderKinematic::new(
        SecondOrderParams {
            gain_p: Spd6::scaled_identity(kp).unwrap(),
            gain_d: Spd6::scaled_identity(kd).unwrap(),
            dissipation: 0.0,
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    let reference = goal(&chain);
    let dt = 1e-4;
    let (mut q, mut qd) = (Q0.to_vec(), vec![0.0; 7]);
    let mut y0 = Vec6::zeros();
    for step in 0..=30_000 {
        let qdd = c.step(&chain, &q, &qd, &reference, dt).unwrap().to_vec();
        let y = *c.error();
        if step == 0 {
            y0 = y;
        }
        // critically damped: y(t) = y0 (1 + 5 t) e^{-5 t}
        let t = step as f64 * dt;
        let expected = y0 * ((1.0 + 5.0 * t) * (-5.0 * t).exp());
        assert!(
            (y - expected).norm() < 5e-3 * y0.norm(),
            "t = {t}: {} vs {}",
            y.norm(),
            expected.norm()
        );
        for i in 0..7 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
    }
    assert!(c.error().norm() < 1e-4 * y0.norm());
}

/// A joint velocity that does not move the end-effector (the arm is redundant).
fn self_motion(chain: &SerialChain, q: &[f64]) -> Vec<f64> {
    let mut d = ChainData::new(chain);
    let j = pose_jacobian(chain, &mut d, q).unwrap().clone();
    let svd = j.svd(false, true);
    let vt = svd.v_t.unwrap();
    let (i, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    let v: DVector<f64> = vt.row(i).transpose().into_owned();
    v.iter().map(|x| x * 0.3).collect()
}

#[test]
fn dissipation_stops_self_motion_at_the_goal() {
    let chain = lwr();
    let run = |k_dis: f64| {
        let mut c = SecondOrderKinematic::new(
            SecondOrderParams {
                gain_p: Spd6::scaled_identity(25.0).unwrap(),
                gain_d: Spd6::scaled_identity(10.0).unwrap(),
                dissipation: k_dis,
                unwinding_switch: true,
                rank_tolerance: 1e-9,
            },
            &chain,
        )
        .unwrap();
        let reference = goal(&chain);
        // at the goal, moving in the null space: the task error is zero from the start
        let mut q = QG.to_vec();
        let mut qd = self_motion(&chain, &q);
        let dt = 1e-3;
        for _ in 0..5000 {
            let qdd = c.step(&chain, &q, &qd, &reference, dt).unwrap().to_vec();
            for i in 0..7 {
                qd[i] += dt * qdd[i];
                q[i] += dt * qd[i];
            }
        }
        (
            qd.iter().map(|v| v * v).sum::<f64>().sqrt(),
            c.error().norm(),
        )
    };
    let (speed_without, err_without) = run(0.0);
    let (speed_with, err_with) = run(1.0);
    eprintln!(
        "after 5 s: |qd| = {speed_without:.4} without k_dis, {speed_with:.2e} with k_dis = 1"
    );
    assert!(
        speed_without > 0.1,
        "without dissipation the self-motion goes on: {speed_without}"
    );
    assert!(
        speed_with < 0.01 * 0.3,
        "with k_dis = 1 it stops: {speed_with}"
    );
    assert!(
        err_without < 1e-3 && err_with < 1e-3,
        "the end-effector stays at the goal"
    );
}

#[test]
fn wrong_sizes_and_non_finite_inputs_are_refused() {
    let chain = lwr();
    let mut c = FirstOrderKinematic::new(
        FirstOrderParams {
            gain: Spd6::scaled_identity(1.0).unwrap(),
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    let reference = goal(&chain);
    assert!(c.step(&chain, &[0.0; 6], &reference, 1e-3).is_err());
    assert!(
        c.step(
            &chain,
            &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &reference,
            1e-3
        )
        .is_err()
    );
}

#[test]
fn whole_body_second_order_brings_both_tasks_to_their_goals() {
    use control::kinematic::WholeBodyKinematic;
    use model::whole_body::whole_body_kinematics;
    use model::{BimanualMobile, BimanualMobileData};
    let robot: BimanualMobile = match common::load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!(),
    };
    let mut q: Vec<f64> = [0.0, 0.0, 0.0]
        .iter()
        .chain(&[0.0, 0.8726, 0.0, -2.0, 0.0, 0.0, 0.0])
        .chain(&[0.0, 0.8726, 0.0, -2.0, 0.0, 0.0, 0.0])
        .copied()
        .collect();
    let mut goal_q = q.clone();
    for (i, v) in goal_q.iter_mut().enumerate() {
        *v += 0.15 * ((i as f64) * 1.7).sin();
    }
    let mut d = BimanualMobileData::new(&robot);
    let g = whole_body_kinematics(&robot, &mut d, &goal_q).unwrap();
    let (abs_goal, rel_goal) = (
        PoseTrajectory::at_rest(g.absolute_pose),
        PoseTrajectory::at_rest(g.relative_pose),
    );
    let mut c = WholeBodyKinematic::new(
        SecondOrderParams {
            gain_p: Spd6::scaled_identity(25.0).unwrap(),
            gain_d: Spd6::scaled_identity(10.0).unwrap(),
            dissipation: 1.0,
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &robot,
    )
    .unwrap();
    let mut qd = vec![0.0; 17];
    let dt = 1e-3;
    let mut e0 = [0.0; 2];
    for step in 0..5000 {
        let qdd = c
            .step(&robot, &q, &qd, &abs_goal, &rel_goal, dt)
            .unwrap()
            .to_vec();
        let e = c.error();
        if step == 0 {
            e0 = [e[0].norm(), e[1].norm()];
            assert!(e0[0] > 0.05 && e0[1] > 0.05);
        }
        for i in 0..17 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
    }
    let e = c.error();
    assert!(
        e[0].norm() < 1e-3 * e0[0] && e[1].norm() < 1e-3 * e0[1],
        "absolute {}, relative {}",
        e[0].norm(),
        e[1].norm()
    );
}
