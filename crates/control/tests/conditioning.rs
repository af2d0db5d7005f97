//! `control::conditioning` against nalgebra's SVD of the matrices it stands for: cond(M(q)),
//! cond(M(q) + U diag(a) U^T) built explicitly, and sqrt(det(J J^T)) of the geometric Jacobian as
//! the product of its singular values; the thesis's figure for the LBR4+ at E3's goal.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use core::f64::consts::PI;

use control::conditioning::Conditioning;
use model::dynamics::mass_matrix;
use model::kinematics::geometric_jacobian;
use model::{ChainData, MotorInertia, Robot, SerialChain};
use nalgebra::DMatrix;

fn lbr() -> SerialChain {
    match common::load("lbr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

fn cond(m: &DMatrix<f64>) -> f64 {
    let s = m.clone().svd(false, false).singular_values;
    s.max() / s.min()
}

#[test]
fn the_values_are_the_svds_of_the_matrices_they_stand_for() {
    let chain = lbr();
    let mut data = ChainData::new(&chain);
    let mut c = Conditioning::new(&chain);
    let goal = [0.0, PI / 2.0, -PI / 2.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];
    for q in [
        goal,
        [0.3, 0.5, -0.2, -1.4, 0.4, 0.6, -0.1],
        [0.0, PI / 6.0, 0.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0],
    ] {
        let m = mass_matrix(&chain, &mut data, &q, MotorInertia::Exclude)
            .unwrap()
            .clone();
        let (cm, same) = c.torque(&chain, &q, None).unwrap();
        assert!(
            ((cm - cond(&m)) / cond(&m)).abs() < 1e-9,
            "{cm} {}",
            cond(&m)
        );
        assert_eq!(cm, same);
        // D = U diag(a) U^T, U M's eigenvectors by descending eigenvalue, built here
        let e = m.clone().symmetric_eigen();
        let mut order: Vec<usize> = (0..7).collect();
        order.sort_by(|&i, &j| e.eigenvalues[j].total_cmp(&e.eigenvalues[i]));
        let a = [0.02, 0.05, 0.08, 0.1, 0.2, 0.3, 0.4];
        let mut d = DMatrix::zeros(7, 7);
        for (k, &i) in order.iter().enumerate() {
            let u = e.eigenvectors.column(i);
            d += u * u.transpose() * a[k];
        }
        let (_, cd) = c.torque(&chain, &q, Some(&a)).unwrap();
        let expected = cond(&(&m + &d));
        assert!(((cd - expected) / expected).abs() < 1e-9, "{cd} {expected}");
        assert!(cd < cm);
        // manipulability
        let j = geometric_jacobian(&chain, &mut data, &q).unwrap().clone();
        let w: f64 = j.svd(false, false).singular_values.iter().product();
        let got = c.manipulability(&chain, &q).unwrap();
        assert!(((got - w) / w).abs() < 1e-9, "{got} {w}");
    }
    // the thesis's Fig. 5.10 value at E3's goal (GUIDE.md): cond(M) = 7677
    let (cm, _) = c.torque(&chain, &goal, None).unwrap();
    assert!((cm - 7677.0).abs() < 1.0, "{cm}");
    // a singular arm: the manipulability is 0 (the stretched-out LBR4+)
    let w = c.manipulability(&chain, &[0.0; 7]).unwrap();
    assert!(w.abs() < 1e-9, "{w}");
    // the wrong size is refused
    assert!(c.torque(&chain, &[0.0; 3], None).is_err());
}
