//! The simulated arms: E1's blow-up under zero torque and the better conditioning of the locked
//! variants, RK4's fourth order against the semi-implicit Euler's first, the position servo.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use dq::PureDualQuat;
use model::{MotorInertia, Robot, SerialChain};
use sim::{Integrator, PositionArm, PositionArmParams, SimStepError, TorqueArm, TorqueArmParams};

fn chain(name: &str) -> SerialChain {
    match common::load(name).robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

const E1_Q0: [f64; 7] = [0.3207, -2.2062, 0.3014, 0.0, 0.0, 0.0, 0.0];

/// E1 (5.1): zero torque, friction 0.01 qd, T = 25 ms, the plant M alone (3.52); the largest
/// joint speed over each second.
fn e1_speeds(chain: &SerialChain, q0: &[f64]) -> Vec<f64> {
    let n = chain.dof();
    let mut arm = TorqueArm::new(
        chain,
        TorqueArmParams {
            motor_inertia: MotorInertia::Exclude,
            friction: vec![0.01; n],
            integrator: Integrator::SemiImplicitEuler,
        },
        q0,
    )
    .unwrap();
    let zeros = vec![0.0; n];
    let mut per_second = Vec::new();
    let mut worst: f64 = 0.0;
    for k in 1..=(20.0_f64 / 0.025) as usize {
        match arm.step(chain, &zeros, &PureDualQuat::ZERO, 0.025) {
            Ok(()) => worst = worst.max(arm.qd().iter().map(|v| v.abs()).fold(0.0, f64::max)),
            Err(SimStepError::Diverged) => worst = f64::INFINITY,
            Err(e) => panic!("{e}"),
        }
        if k % 40 == 0 {
            per_second.push(worst);
            worst = 0.0;
            if per_second.last().is_some_and(|v| !v.is_finite()) {
                break;
            }
        }
    }
    per_second
}

#[test]
fn e1_zero_torque_blows_up_and_fewer_links_last_longer() {
    let lbr = chain("lbr4plus.toml");
    let full = e1_speeds(&lbr, &E1_Q0);
    eprintln!("E1, 7 links, max |qd| per second: {full:.3?}");
    // a physical arm under zero torque and friction only ever falls and swings: its speed
    // stays of the order of a few rad/s. The simulated one, ill-conditioned, blows up.
    let blown = full.iter().position(|v| !v.is_finite() || *v > 100.0);
    assert!(blown.is_some(), "the 7-link arm did not blow up: {full:?}");
    assert!(
        blown.unwrap() >= 3,
        "it should run a few seconds first (thesis: about 5 s): {full:?}"
    );
    let five = lbr.with_locked(&[(5, 0.0), (6, 0.0)]).unwrap();
    let three = lbr
        .with_locked(&[(3, 0.0), (4, 0.0), (5, 0.0), (6, 0.0)])
        .unwrap();
    // the locked variants are better conditioned (crates/model/tests/thesis_numbers.rs): in
    // the same simulation they stay sane longer, the 3-link one for the whole 20 s
    let first_blow = |s: &[f64]| {
        s.iter()
            .position(|v| !v.is_finite() || *v > 100.0)
            .unwrap_or(usize::MAX)
    };
    let s5 = e1_speeds(&five, &E1_Q0[..5]);
    let s3 = e1_speeds(&three, &E1_Q0[..3]);
    eprintln!("E1, 5 links: {s5:.3?}\nE1, 3 links: {s3:.3?}");
    assert!(
        first_blow(&s5) > blown.unwrap(),
        "5 links should last longer than 7"
    );
    assert!(
        first_blow(&s3) > first_blow(&s5).min(19),
        "3 links should last longer than 5"
    );
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let lwr = chain("lwr4plus.toml");
    let q0 = [0.2, 0.6, -0.3, -1.1, 0.4, 0.7, 0.1];
    let tau = [1.0, -2.0, 0.5, 1.5, 0.2, -0.1, 0.05];
    let end = |integrator: Integrator, dt: f64| {
        let mut arm = TorqueArm::new(
            &lwr,
            TorqueArmParams {
                motor_inertia: MotorInertia::Include,
                friction: vec![0.1; 7],
                integrator,
            },
            &q0,
        )
        .unwrap();
        for _ in 0..((0.2 / dt).round() as usize) {
            arm.step(&lwr, &tau, &PureDualQuat::ZERO, dt).unwrap();
        }
        arm.q().to_vec()
    };
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    for (integrator, order) in [(Integrator::Rk4, 4.0), (Integrator::SemiImplicitEuler, 1.0)] {
        let fine = end(integrator, 0.2 / 4096.0);
        let e1 = dist(&end(integrator, 0.2 / 32.0), &fine);
        let e2 = dist(&end(integrator, 0.2 / 64.0), &fine);
        let ratio = e1 / e2;
        eprintln!("{integrator:?}: error ratio for half the step {ratio:.2}");
        assert!(
            (ratio.log2() - order).abs() < 0.5,
            "{integrator:?}: ratio {ratio}"
        );
    }
}

#[test]
fn an_external_force_pushes_the_arm_along_it() {
    let lwr = chain("lwr4plus.toml");
    let q0 = [0.0, 0.6, 0.0, -1.2, 0.0, 0.6, 0.0];
    let gravity_hold = {
        let mut d = model::ChainData::new(&lwr);
        model::dynamics::gravity(&lwr, &mut d, &q0)
            .unwrap()
            .as_slice()
            .to_vec()
    };
    let mut arm = TorqueArm::new(
        &lwr,
        TorqueArmParams {
            motor_inertia: MotorInertia::Include,
            friction: vec![1.0; 7],
            integrator: Integrator::Rk4,
        },
        &q0,
    )
    .unwrap();
    let mut d = model::ChainData::new(&lwr);
    let p0 = model::kinematics::forward_kinematics(&lwr, &mut d, &q0)
        .unwrap()
        .translation();
    let push = PureDualQuat::new(dq::Vec3::new(0.0, 10.0, 0.0), dq::Vec3::zeros());
    for _ in 0..100 {
        // hold gravity at q0 (a short push: the arm barely moves, gravity barely changes)
        arm.step(&lwr, &gravity_hold, &push, 1e-3).unwrap();
    }
    let p1 = model::kinematics::forward_kinematics(&lwr, &mut d, arm.q())
        .unwrap()
        .translation();
    let moved = p1 - p0;
    assert!(
        moved[1] > 1e-4 && moved[1] > 5.0 * moved[0].abs().max(moved[2].abs()),
        "moved {moved:?}"
    );
}

#[test]
fn the_position_servo_respects_the_speed_limits() {
    let lwr = chain("lwr4plus.toml");
    let mut arm = PositionArm::new(&lwr, PositionArmParams { lag: 0.01 }, &[0.0; 7]).unwrap();
    let target = [1.0; 7];
    let limits: Vec<f64> = lwr.active_limits().map(|l| l.velocity).collect();
    for _ in 0..5000 {
        arm.step(&target, 1e-3).unwrap();
        for (v, l) in arm.qd().iter().zip(&limits) {
            assert!(v.abs() <= l + 1e-12);
        }
    }
    assert!(arm.q().iter().all(|q| (q - 1.0).abs() < 1e-9));
    assert!(arm.step(&[f64::NAN; 7], 1e-3).is_err());
}

#[test]
fn bazar_base_moves_in_its_own_frame_within_its_limits() {
    let robot = match common::load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!(),
    };
    let mut q0 = vec![0.0; 17];
    q0[2] = core::f64::consts::FRAC_PI_2; // facing +y
    let mut b = sim::Bazar::new(&robot, PositionArmParams { lag: 0.0 }, &q0).unwrap();
    let arms = [0.0; 7];
    for _ in 0..1000 {
        // forward at 5 m/s, far above the 0.9 m/s limit
        b.step(&[5.0, 0.0, 0.0], &arms, &arms, 1e-3).unwrap();
    }
    let q = b.q();
    assert!(
        (q[1] - 0.9).abs() < 1e-9 && q[0].abs() < 1e-9,
        "moved 0.9 m along +y: {:?}",
        &q[..3]
    );
    assert_eq!(b.base_velocity(), [0.9, 0.0, 0.0]);
    assert!(
        b.step(&[0.0; 3], &[0.0; 6], &arms, 1e-3).is_err(),
        "a wrong arm command is refused"
    );
    assert!((b.q()[1] - 0.9).abs() < 1e-9, "and nothing moved");
}
