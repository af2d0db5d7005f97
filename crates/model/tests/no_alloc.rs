//! Every hot-path algorithm runs without touching the heap once its data exists: a counting
//! global allocator counts this thread's allocations around each call.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]
// The counting allocator (common/counting_alloc.rs) is the only unsafe code in the tests; see
// its SAFETY note.

mod common;

use common::load;
use model::dynamics::{
    coriolis, forward_dynamics, gravity, inverse_dynamics, mass_matrix,
    mass_matrix_condition_number, nonlinear_effects,
};
use model::kinematics::{
    forward_kinematics, geometric_jacobian, pose_jacobian, pose_jacobian_derivative,
};
use model::whole_body::{whole_body_kinematics, whole_body_kinematics_derivative};
use model::{BimanualMobileData, ChainData, MotorInertia, Robot};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::count;

#[test]
fn counting_allocator_sees_allocations() {
    let (n, v) = count(|| vec![1.0_f64; 16]);
    assert!(n >= 1 && v.len() == 16);
}

#[test]
fn serial_chain_algorithms_do_not_allocate() {
    let chain = match load("lwr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    };
    let mut data = ChainData::new(&chain);
    let q = [0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2];
    let qd = [0.3, 0.1, -0.2, 0.4, -0.5, 0.2, 0.1];
    let tau = [1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 0.05];
    let m = MotorInertia::Include;
    type Call<'a> = Box<dyn Fn(&mut ChainData) + 'a>;
    let calls: Vec<(&str, Call)> = vec![
        (
            "forward_kinematics",
            Box::new(|d| {
                forward_kinematics(&chain, d, &q).unwrap();
            }),
        ),
        (
            "pose_jacobian",
            Box::new(|d| {
                pose_jacobian(&chain, d, &q).unwrap();
            }),
        ),
        (
            "pose_jacobian_derivative",
            Box::new(|d| {
                pose_jacobian_derivative(&chain, d, &q, &qd).unwrap();
            }),
        ),
        (
            "geometric_jacobian",
            Box::new(|d| {
                geometric_jacobian(&chain, d, &q).unwrap();
            }),
        ),
        (
            "mass_matrix",
            Box::new(|d| {
                mass_matrix(&chain, d, &q, m).unwrap();
            }),
        ),
        (
            "gravity",
            Box::new(|d| {
                gravity(&chain, d, &q).unwrap();
            }),
        ),
        (
            "coriolis",
            Box::new(|d| {
                coriolis(&chain, d, &q, &qd, &tau).unwrap();
            }),
        ),
        (
            "nonlinear_effects",
            Box::new(|d| {
                nonlinear_effects(&chain, d, &q, &qd).unwrap();
            }),
        ),
        (
            "inverse_dynamics",
            Box::new(|d| {
                inverse_dynamics(&chain, d, &q, &qd, &tau, m).unwrap();
            }),
        ),
        (
            "forward_dynamics",
            Box::new(|d| {
                forward_dynamics(&chain, d, &q, &qd, &tau, m).unwrap();
            }),
        ),
        (
            "condition_number",
            Box::new(|d| {
                mass_matrix_condition_number(&chain, d, &q, m).unwrap();
            }),
        ),
    ];
    for (name, call) in &calls {
        call(&mut data); // warm-up
        let (n, ()) = count(|| call(&mut data));
        assert_eq!(n, 0, "{name} allocated {n} times");
    }
}

#[test]
fn whole_body_kinematics_does_not_allocate() {
    let robot = match load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!(),
    };
    let mut data = BimanualMobileData::new(&robot);
    let q: Vec<f64> = (0..17).map(|i| (i as f64 * 0.37).sin()).collect();
    let qd: Vec<f64> = (0..17).map(|i| (i as f64 * 0.11).cos()).collect();
    whole_body_kinematics_derivative(&robot, &mut data, &q, &qd).unwrap();
    let (n, _) = count(|| {
        whole_body_kinematics(&robot, &mut data, &q).unwrap();
    });
    assert_eq!(n, 0, "whole_body_kinematics allocated {n} times");
    let (n, _) = count(|| {
        whole_body_kinematics_derivative(&robot, &mut data, &q, &qd).unwrap();
    });
    assert_eq!(n, 0, "whole_body_kinematics_derivative allocated {n} times");
}
