//! Structural properties of the models: M symmetric positive definite, dM/dt - 2C
//! skew-symmetric, Jacobians and their derivatives against finite differences, the whole-body
//! Jacobian against finite differences of the whole-body pose, forward dynamics inverting
//! inverse dynamics, locked joints.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use common::load;
use model::dynamics::{
    coriolis, forward_dynamics, inverse_dynamics, mass_matrix, mass_matrix_singular_values,
    nonlinear_effects,
};
use model::kinematics::{
    forward_kinematics, geometric_jacobian, pose_jacobian, pose_jacobian_derivative,
};
use model::mobile::{base_jacobian, base_jacobian_derivative, base_pose};
use model::whole_body::{whole_body_kinematics, whole_body_kinematics_derivative};
use model::{BimanualMobile, BimanualMobileData, ChainData, MotorInertia, Robot, SerialChain};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

fn arm(name: &str) -> SerialChain {
    match load(name).robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

fn bazar() -> BimanualMobile {
    match load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!(),
    }
}

fn add(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + s * y).collect()
}

/// Richardson-extrapolated central difference of a matrix-valued function of one scalar.
fn diff(f: &mut dyn FnMut(f64) -> DMatrix<f64>, h: f64) -> DMatrix<f64> {
    let mut d = |h: f64| (f(h) - f(-h)) / (2.0 * h);
    let a = d(h);
    let b = d(h / 2.0);
    (b * 4.0 - a) / 3.0
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

fn q_strategy(n: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-2.5..2.5f64, n)
}

#[test]
fn whole_body_jacobian_is_the_derivative_of_the_whole_body_pose() {
    let robot = bazar();
    let mut data = BimanualMobileData::new(&robot);
    let q: Vec<f64> = (0..17)
        .map(|i| ((i * 7919) % 13) as f64 * 0.31 - 1.7)
        .collect();
    whole_body_kinematics(&robot, &mut data, &q).unwrap();
    let ja = data.absolute_jacobian.clone();
    let jr = data.relative_jacobian.clone();
    for k in 0..17 {
        let mut dir = vec![0.0; 17];
        dir[k] = 1.0;
        let mut fa = |t: f64| {
            let d = whole_body_kinematics(&robot, &mut data, &add(&q, &dir, t)).unwrap();
            DMatrix::from_column_slice(8, 1, d.absolute_pose.vec8().as_slice())
        };
        let fd = diff(&mut fa, 1e-4);
        let an = ja.column(k).into_owned();
        let an = DMatrix::from_column_slice(8, 1, an.as_slice());
        assert!(rel(&an, &fd) < 1e-8, "absolute, column {k}: {an} vs {fd}");
        let mut fr = |t: f64| {
            let d = whole_body_kinematics(&robot, &mut data, &add(&q, &dir, t)).unwrap();
            DMatrix::from_column_slice(8, 1, d.relative_pose.vec8().as_slice())
        };
        let fd = diff(&mut fr, 1e-4);
        let an = DMatrix::from_column_slice(8, 1, jr.column(k).into_owned().as_slice());
        assert!(rel(&an, &fd) < 1e-8, "relative, column {k}");
    }
}
