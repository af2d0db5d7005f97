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

fn mat_of(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(q in q_strategy(7), which in 0..3usize) {
        let name = ["lwr4plus.toml", "lbr4plus.toml", "bazar_right_arm.toml"][which];
        let chain = arm(name);
        let mut data = ChainData::new(&chain);
        for motor in [MotorInertia::Exclude, MotorInertia::Include] {
            let m = mass_matrix(&chain, &mut data, &q, motor).unwrap().clone();
            prop_assert!((&m - m.transpose()).amax() == 0.0, "not symmetric");
            let s = mass_matrix_singular_values(&chain, &mut data, &q, motor).unwrap();
            prop_assert!(s[s.len() - 1] > 0.0, "not positive definite: {}", s);
            // the eigenvalues agree with nalgebra's
            let mut ev: Vec<f64> = m.clone().symmetric_eigenvalues().iter().copied().collect();
            ev.sort_by(|a, b| b.total_cmp(a));
            for (a, b) in s.iter().zip(&ev) {
                prop_assert!((a - b).abs() <= 1e-12 * ev[0]);
            }
        }
        // adding Mm improves the conditioning (it raises every eigenvalue by at least min Mm)
        let c0 = model::dynamics::mass_matrix_condition_number(&chain, &mut data, &q, MotorInertia::Exclude).unwrap();
        let c1 = model::dynamics::mass_matrix_condition_number(&chain, &mut data, &q, MotorInertia::Include).unwrap();
        prop_assert!(c1 < c0);
    }

    #[test]
    fn mass_matrix_derivative_minus_twice_coriolis_is_skew(
        q in q_strategy(7), qd in proptest::collection::vec(-1.5..1.5f64, 7), which in 0..3usize
    ) {
        let name = ["lwr4plus.toml", "lbr4plus.toml", "bazar_right_arm.toml"][which];
        let chain = arm(name);
        let mut data = ChainData::new(&chain);
        let mut f = |t: f64| mass_matrix(&chain, &mut data, &add(&q, &qd, t), MotorInertia::Exclude).unwrap().clone();
        let m_dot = diff(&mut f, 1e-3);
        let mut c = DMatrix::zeros(7, 7);
        for k in 0..7 {
            let mut e = vec![0.0; 7];
            e[k] = 1.0;
            let col = coriolis(&chain, &mut data, &q, &qd, &e).unwrap();
            c.set_column(k, col);
        }
        let n = &m_dot - &c * 2.0;
        let skew_err = (&n + n.transpose()).amax() / m_dot.amax().max(1.0);
        prop_assert!(skew_err < 1e-8, "dM/dt - 2C is not skew: {skew_err:e}");
        // and C qd is the Coriolis torque of inverse dynamics: rnea(q, qd, 0) - g
        let cqd = mat_of(&coriolis(&chain, &mut data, &q, &qd, &qd).unwrap().clone());
        let nle = mat_of(&nonlinear_effects(&chain, &mut data, &q, &qd).unwrap().clone());
        let g = mat_of(&model::dynamics::gravity(&chain, &mut data, &q).unwrap().clone());
        prop_assert!(rel(&cqd, &(nle - g)) < 1e-12);
        // C v is linear in v: C (a + b) = C a + C b
        let a: Vec<f64> = (0..7).map(|i| (i as f64 * 0.7).sin()).collect();
        let ca = mat_of(&coriolis(&chain, &mut data, &q, &qd, &a).unwrap().clone());
        prop_assert!(rel(&ca, &(&c * mat_of(&DVector::from_vec(a.clone())))) < 1e-12);
    }

    #[test]
    fn jacobian_and_derivative_against_finite_differences(
        q in q_strategy(7), qd in proptest::collection::vec(-1.5..1.5f64, 7), which in 0..3usize
    ) {
        let name = ["lwr4plus.toml", "lbr4plus.toml", "bazar_right_arm.toml"][which];
        let chain = arm(name);
        let mut data = ChainData::new(&chain);
        let (j, jd) = pose_jacobian_derivative(&chain, &mut data, &q, &qd).unwrap();
        let (j, jd) = (j.clone(), jd.clone());
        // J qd = d/dt vec8 x(q + t qd)
        let mut fx = |t: f64| {
            let x = forward_kinematics(&chain, &mut data, &add(&q, &qd, t)).unwrap();
            DMatrix::from_column_slice(8, 1, x.vec8().as_slice())
        };
        let fd = diff(&mut fx, 1e-3);
        prop_assert!(rel(&(&j * mat_of(&DVector::from_vec(qd.clone()))), &fd) < 1e-9);
        // every column: d vec8 x / d q_k
        for k in 0..7 {
            let mut e = vec![0.0; 7];
            e[k] = 1.0;
            let mut fk = |t: f64| {
                let x = forward_kinematics(&chain, &mut data, &add(&q, &e, t)).unwrap();
                DMatrix::from_column_slice(8, 1, x.vec8().as_slice())
            };
            let fd = diff(&mut fk, 1e-3);
            let col = DMatrix::from_column_slice(8, 1, j.column(k).into_owned().as_slice());
            prop_assert!(rel(&col, &fd) < 1e-9, "column {k}");
        }
        // dJ/dt = d/dt J(q + t qd)
        let mut fj = |t: f64| pose_jacobian(&chain, &mut data, &add(&q, &qd, t)).unwrap().clone();
        let fd = diff(&mut fj, 1e-3);
        prop_assert!(rel(&jd, &fd) < 1e-9, "dJ/dt");
        // the geometric Jacobian gives the end-effector's angular and linear velocity
        let jg = geometric_jacobian(&chain, &mut data, &q).unwrap().clone();
        let tw = &jg * mat_of(&DVector::from_vec(qd.clone()));
        let mut fp = |t: f64| {
            let x = forward_kinematics(&chain, &mut data, &add(&q, &qd, t)).unwrap();
            DMatrix::from_column_slice(3, 1, x.translation().as_slice())
        };
        let p_dot = diff(&mut fp, 1e-3);
        prop_assert!(rel(&tw.rows(3, 3).into_owned(), &p_dot) < 1e-9, "linear velocity");
        let x = *forward_kinematics(&chain, &mut data, &q).unwrap();
        let xd = dq::DualQuat::from_vec8(&dq::Vec8::from_column_slice((&j * mat_of(&DVector::from_vec(qd.clone()))).as_slice()));
        let omega = dq::differential::twist(&x, &xd);
        prop_assert!(rel(&tw.rows(0, 3).into_owned(), &DMatrix::from_column_slice(3, 1, &omega.as_slice()[0..3])) < 1e-12, "angular velocity");
    }

    #[test]
    fn forward_dynamics_inverts_inverse_dynamics(
        q in q_strategy(7), qd in proptest::collection::vec(-1.5..1.5f64, 7),
        qdd in proptest::collection::vec(-3.0..3.0f64, 7), motor in proptest::bool::ANY
    ) {
        let chain = arm("lwr4plus.toml");
        let mut data = ChainData::new(&chain);
        let motor = if motor { MotorInertia::Include } else { MotorInertia::Exclude };
        let tau = inverse_dynamics(&chain, &mut data, &q, &qd, &qdd, motor).unwrap().clone();
        let back = forward_dynamics(&chain, &mut data, &q, &qd, tau.as_slice(), motor).unwrap();
        let err = back.iter().zip(&qdd).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        // cond(M) reaches 1e4 here; the solve loses that much
        prop_assert!(err < 1e-9, "qdd back off by {err:e}");
    }

    #[test]
    fn whole_body_jacobian_derivative_against_finite_differences(
        q in proptest::collection::vec(-2.0..2.0f64, 17), qd in proptest::collection::vec(-1.0..1.0f64, 17)
    ) {
        let robot = bazar();
        let mut data = BimanualMobileData::new(&robot);
        let d = whole_body_kinematics_derivative(&robot, &mut data, &q, &qd).unwrap();
        let (ja_dot, jr_dot) = (d.absolute_jacobian_dot.clone(), d.relative_jacobian_dot.clone());
        let mut fa = |t: f64| whole_body_kinematics(&robot, &mut data, &add(&q, &qd, t)).unwrap().absolute_jacobian.clone();
        // h = 2.5e-4: the absolute Jacobian's fifth derivative is large at some configurations
        let fd = diff(&mut fa, 2.5e-4);
        prop_assert!(rel(&ja_dot, &fd) < 1e-8, "absolute: {:e}", rel(&ja_dot, &fd));
        let mut fr = |t: f64| whole_body_kinematics(&robot, &mut data, &add(&q, &qd, t)).unwrap().relative_jacobian.clone();
        let fd = diff(&mut fr, 1e-3);
        prop_assert!(rel(&jr_dot, &fd) < 1e-8, "relative");
    }

    #[test]
    fn base_jacobian_is_the_thesis_matrix_and_the_derivative(
        x in -3.0..3.0f64, y in -3.0..3.0f64, phi in -7.0..7.0f64,
        vx in -1.0..1.0f64, vy in -1.0..1.0f64, w in -1.0..1.0f64
    ) {
        let qb = [x, y, phi];
        let j = base_jacobian(&qb);
        let (s, c) = (phi / 2.0).sin_cos();
        // (3.45) as printed, with j73 = (1/4)(-x cos - y sin): the printed j73 has the sign of x
        // flipped (it is the bug dqrobotics fixed in 2020); the derivative decides.
        let mut t = nalgebra::SMatrix::<f64, 8, 3>::zeros();
        t[(0, 2)] = -0.5 * s;
        t[(3, 2)] = 0.5 * c;
        t[(5, 0)] = 0.5 * c;
        t[(5, 1)] = 0.5 * s;
        t[(5, 2)] = 0.25 * (-x * s + y * c);
        t[(6, 0)] = -0.5 * s;
        t[(6, 1)] = 0.5 * c;
        t[(6, 2)] = 0.25 * (-x * c - y * s);
        prop_assert!((j - t).amax() < 1e-15, "{j} vs {t}");
        let qd = [vx, vy, w];
        let jd = base_jacobian_derivative(&qb, &qd);
        let d = |h: f64| (base_jacobian(&[x + h * vx, y + h * vy, phi + h * w]) - base_jacobian(&[x - h * vx, y - h * vy, phi - h * w])) / (2.0 * h);
        let fd = (d(5e-4) * 4.0 - d(1e-3)) / 3.0;
        prop_assert!((jd - fd).amax() < 1e-10);
        for k in 0..3 {
            let at = |h: f64| {
                let mut v = qb;
                v[k] += h;
                base_pose(&v).vec8()
            };
            let d = |h: f64| (at(h) - at(-h)) / (2.0 * h);
            let fd = (d(5e-4) * 4.0 - d(1e-3)) / 3.0;
            prop_assert!((j.column(k) - fd).amax() < 1e-10, "column {k}");
        }
    }
}

#[test]
fn locked_joints_give_the_submatrix_and_drop_columns() {
    let full = arm("lbr4plus.toml");
    let locked = full.with_locked(&[(5, 0.0), (6, 0.0)]).unwrap();
    assert_eq!(locked.dof(), 5);
    let mut df = ChainData::new(&full);
    let mut dl = ChainData::new(&locked);
    let q5 = [0.3207, -2.2062, 0.3014, 0.2, -0.4];
    let q7 = [0.3207, -2.2062, 0.3014, 0.2, -0.4, 0.0, 0.0];
    let mf = mass_matrix(&full, &mut df, &q7, MotorInertia::Exclude)
        .unwrap()
        .clone();
    let ml = mass_matrix(&locked, &mut dl, &q5, MotorInertia::Exclude)
        .unwrap()
        .clone();
    assert!((ml - mf.view((0, 0), (5, 5))).amax() < 1e-15);
    let jf = pose_jacobian(&full, &mut df, &q7).unwrap().clone();
    let jl = pose_jacobian(&locked, &mut dl, &q5).unwrap().clone();
    assert!((jl - jf.columns(0, 5)).amax() < 1e-15);
    // wrong lengths are refused, naming the argument
    let e = forward_kinematics(&locked, &mut dl, &q7).unwrap_err();
    assert_eq!((e.argument, e.expected, e.got), ("q", 5, 7));
    assert!(full.with_locked(&[(7, 0.0)]).is_err());
    assert!(
        full.with_locked(&(0..7).map(|i| (i, 0.0)).collect::<Vec<_>>())
            .is_err()
    );
}

#[test]
fn squeezing_an_object_is_internal_and_pushing_it_is_external() {
    use dq::{PureDualQuat, UnitDualQuat, UnitQuat, Vec3};
    use model::cooperative::{absolute_pose, external_internal_wrenches, relative_pose};
    use nalgebra::Unit;
    // Two tools 0.4 m apart on the world x axis, facing each other along x: the right tool's z
    // axis points to +x, the left tool's to -x.
    let right = UnitDualQuat::from_rotation_translation(
        &UnitQuat::from_axis_angle(
            &Unit::new_normalize(Vec3::y()),
            core::f64::consts::FRAC_PI_2,
        ),
        &Vec3::new(-0.2, 0.1, 0.8),
    );
    let left = UnitDualQuat::from_rotation_translation(
        &UnitQuat::from_axis_angle(
            &Unit::new_normalize(Vec3::y()),
            -core::f64::consts::FRAC_PI_2,
        ),
        &Vec3::new(0.2, 0.1, 0.8),
    );
    let abs = absolute_pose(&right, &relative_pose(&right, &left));
    assert!((abs.translation() - Vec3::new(0.0, 0.1, 0.8)).norm() < 1e-15);
    // each tool feels 5 N along its own z (the object pushing back on both): a squeeze
    let w = PureDualQuat::new(Vec3::new(0.0, 0.0, 5.0), Vec3::zeros());
    let (ext, int) = external_internal_wrenches(&abs, &right, &left, &w, &w);
    assert!(
        ext.vec6().norm() < 1e-14,
        "a squeeze has no external wrench: {ext:?}"
    );
    assert!((int.primary.norm() - 5.0).abs() < 1e-14);
    // the same 5 N along world +x on both tools: a push, all external, with no moment about the
    // midpoint's line of action
    let push_r = PureDualQuat::new(
        right.rotation().inverse().rotate(&Vec3::new(5.0, 0.0, 0.0)),
        Vec3::zeros(),
    );
    let push_l = PureDualQuat::new(
        left.rotation().inverse().rotate(&Vec3::new(5.0, 0.0, 0.0)),
        Vec3::zeros(),
    );
    let (ext, int) = external_internal_wrenches(&abs, &right, &left, &push_r, &push_l);
    assert!((ext.primary - Vec3::new(10.0, 0.0, 0.0)).norm() < 1e-13);
    assert!(
        int.primary.norm() < 1e-13,
        "equal forces have no internal force"
    );
    // the moment is about the reference origin: p x f summed, p the tools' points
    let expected = Vec3::new(-0.2, 0.1, 0.8).cross(&Vec3::new(5.0, 0.0, 0.0))
        + Vec3::new(0.2, 0.1, 0.8).cross(&Vec3::new(5.0, 0.0, 0.0));
    assert!((ext.dual - expected).norm() < 1e-13);
}

/// A two-joint planar arm, to pair with data of the seven-joint ones.
fn two_joint_arm() -> SerialChain {
    let text = r#"
name = "two joints"
[kinematics]
convention = "modified"
theta = [0.0, 0.0]
d = [0.0, 0.0]
a = [0.0, 0.5]
alpha_deg = [0.0, 0.0]
[dynamics]
mass = [1.0, 1.0]
com = [[0.25, 0.0, 0.0], [0.25, 0.0, 0.0]]
inertia = [
  [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
  [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
]
motor_inertia = [0.0, 0.0]
[limits]
position_min_deg = [-170.0, -170.0]
position_max_deg = [170.0, 170.0]
velocity_deg = [100.0, 100.0]
torque = [10.0, 10.0]
"#;
    let mut src = common::Strings(vec![("two.toml", text.to_string())]);
    match model::description::load(&mut src, "two.toml")
        .unwrap()
        .robot
    {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

#[test]
fn data_made_for_another_chain_is_refused_not_indexed() {
    let full = arm("lbr4plus.toml");
    let locked = full.with_locked(&[(6, 0.0)]).unwrap();
    let two = two_joint_arm();
    let (q7, q6, q2) = ([0.1; 7], [0.1; 6], [0.1; 2]);
    // data with the right joint count but another number of degrees of freedom
    let mut d_locked = ChainData::new(&locked);
    let e = pose_jacobian(&full, &mut d_locked, &q7).unwrap_err();
    assert_eq!((e.argument, e.expected, e.got), ("data dof", 7, 6));
    let e =
        inverse_dynamics(&full, &mut d_locked, &q7, &q7, &q7, MotorInertia::Exclude).unwrap_err();
    assert_eq!(e.argument, "data dof");
    let mut d_full = ChainData::new(&full);
    let e = model::dynamics::gravity(&locked, &mut d_full, &q6).unwrap_err();
    assert_eq!((e.argument, e.expected, e.got), ("data dof", 6, 7));
    // data for a chain with another joint count, in either direction
    let mut d_two = ChainData::new(&two);
    let e = forward_kinematics(&full, &mut d_two, &q7).unwrap_err();
    assert_eq!((e.argument, e.expected, e.got), ("data joints", 7, 2));
    let e = mass_matrix(&two, &mut d_full, &q2, MotorInertia::Exclude).unwrap_err();
    assert_eq!((e.argument, e.expected, e.got), ("data joints", 2, 7));
    assert!(pose_jacobian_derivative(&full, &mut d_two, &q7, &q7).is_err());
    assert!(model::kinematics::dh_frame(&full, &d_two, 5).is_none());
    // each data still works for its own chain afterwards
    assert!(pose_jacobian(&locked, &mut d_locked, &q6).is_ok());
    assert!(mass_matrix(&two, &mut d_two, &q2, MotorInertia::Exclude).is_ok());
}
