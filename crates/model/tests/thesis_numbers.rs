//! The numbers the thesis reports for its models (section 5.1, Fig. 5.10), recomputed from
//! `config/robots/lbr4plus.toml`. They also pin down a reading of Table A.4: its "x 10^-3"
//! belongs to link 7 alone.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use core::f64::consts::PI;

use common::load;
use model::dynamics::{mass_matrix, mass_matrix_condition_number};
use model::{ChainData, MotorInertia, Robot, SerialChain};

fn lbr4plus() -> SerialChain {
    match load("lbr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

const E1_Q0: [f64; 7] = [0.3207, -2.2062, 0.3014, 0.0, 0.0, 0.0, 0.0];

#[test]
fn e1_frobenius_norm_of_the_inverse_mass_matrix() {
    // "||M(q[0])^-1||_F = 3.8901 x 10^3" (section 5.1.1)
    let chain = lbr4plus();
    let mut data = ChainData::new(&chain);
    let m = mass_matrix(&chain, &mut data, &E1_Q0, MotorInertia::Exclude)
        .unwrap()
        .clone();
    let inv = m.try_inverse().unwrap();
    let f = inv.norm();
    assert!((f - 3890.1).abs() < 0.5, "|M^-1|_F = {f}");
}

#[test]
fn e3_goal_condition_number_is_the_figure_5_10_value() {
    // Fig. 5.10: cond(M) = 7677 at E3's goal q = [0, pi/2, -pi/2, -5 pi/9, 0, 0, 0]
    let chain = lbr4plus();
    let mut data = ChainData::new(&chain);
    let q = [0.0, PI / 2.0, -PI / 2.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];
    let c = mass_matrix_condition_number(&chain, &mut data, &q, MotorInertia::Exclude).unwrap();
    assert!((c - 7677.0).abs() < 1.0, "cond(M) = {c}");
}

#[test]
fn e1_fewer_links_are_better_conditioned() {
    // section 5.1.2: locking the last joints (5 and 3 free joints) lowers cond(M), and 3 links
    // are better than 5; E1's q0 reaches cond(M) of the order of 1e4 with all 7.
    let chain = lbr4plus();
    let five = chain.with_locked(&[(5, 0.0), (6, 0.0)]).unwrap();
    let three = chain
        .with_locked(&[(3, 0.0), (4, 0.0), (5, 0.0), (6, 0.0)])
        .unwrap();
    let cond = |c: &SerialChain, q: &[f64]| {
        let mut d = ChainData::new(c);
        mass_matrix_condition_number(c, &mut d, q, MotorInertia::Exclude).unwrap()
    };
    let c7 = cond(&chain, &E1_Q0);
    let c5 = cond(&five, &E1_Q0[..5]);
    let c3 = cond(&three, &E1_Q0[..3]);
    assert!(c7 > 1e4 && c7 < 1.6e4, "cond with 7 links: {c7}");
    assert!(c3 < c5 && c5 < c7, "7: {c7}, 5: {c5}, 3: {c3}");
}
