//! Property tests of the identities chapter 3 relies on, checked along random smooth
//! trajectories with central finite differences (Richardson-extrapolated, so the difference
//! error is O(h^4)) and on random poses.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::f64::consts::PI;

use dq::differential::{
    a, a_dot, a_inv, e, e_dot, e_inv, g_log, g_log_dot, g_log_inv, g_log_inv_dot, log_rate, q8,
    q8_dot, twist, w, w_dot, w_inv, w_inv_dot,
};
use dq::matrices::{flipper, skew};
use dq::unwinding::{Sheet, switched_argument, switched_log};
use dq::{
    DualQuat, Mat3, Mat6, PureDualQuat, Quat, UnitDualQuat, UnitQuat, Vec3, Vec6, Vec8, adjoint,
};
use nalgebra::{SMatrix, Unit};
use proptest::prelude::*;

/// A smooth trajectory in the log space, `y(t) = y0 + y1 t + y2 t^2`, and the pose `exp(y(t))`.
#[derive(Clone, Debug)]
struct Trajectory {
    y0: Vec6,
    y1: Vec6,
    y2: Vec6,
}

impl Trajectory {
    fn y(&self, t: f64) -> Vec6 {
        self.y0 + self.y1 * t + self.y2 * (t * t)
    }
    fn y_dot(&self, t: f64) -> Vec6 {
        self.y1 + self.y2 * (2.0 * t)
    }
    fn x(&self, t: f64) -> UnitDualQuat {
        UnitDualQuat::exp(&PureDualQuat::from_vec6(&self.y(t)))
    }
}

/// Central difference with one Richardson step: O(h^4).
fn diff<const R: usize, const C: usize>(
    f: impl Fn(f64) -> SMatrix<f64, R, C>,
    t: f64,
    h: f64,
) -> SMatrix<f64, R, C> {
    let d = |h: f64| (f(t + h) - f(t - h)) / (2.0 * h);
    (d(h / 2.0) * 4.0 - d(h)) / 3.0
}

fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

fn vec6_strategy(scale: f64) -> impl Strategy<Value = Vec6> {
    proptest::array::uniform6(-1.0..1.0f64).prop_map(move |a| Vec6::from(a) * scale)
}

fn unit_axis() -> impl Strategy<Value = Unit<Vec3>> {
    proptest::array::uniform3(-1.0..1.0f64)
        .prop_filter("non-zero axis", |a| Vec3::from(*a).norm() > 1e-3)
        .prop_map(|a| Unit::new_normalize(Vec3::from(a)))
}

/// A pose with rotation angle phi in [0, 2 pi - margin] (the log's primary part is phi/2).
fn pose(max_phi: f64) -> impl Strategy<Value = UnitDualQuat> {
    (
        unit_axis(),
        0.0..max_phi,
        proptest::array::uniform3(-2.0..2.0f64),
    )
        .prop_map(|(n, phi, p)| UnitDualQuat::from_axis_angle_translation(&n, phi, &Vec3::from(p)))
}

/// Trajectories of three kinds: general (|u| up to pi - 0.3, so phi up to 2 pi - 0.6), passing
/// near zero rotation (the series branch), and crossing phi = pi.
fn trajectory() -> impl Strategy<Value = Trajectory> {
    let general = (vec6_strategy(1.0), vec6_strategy(1.0), vec6_strategy(0.5));
    let small =
        (vec6_strategy(1.0), vec6_strategy(1.0), vec6_strategy(0.5)).prop_map(|(a, b, c)| {
            let mut a = a;
            let mut b = b;
            let mut c = c;
            for i in 0..3 {
                a[i] *= 1e-6;
                b[i] *= 1e-3;
                c[i] *= 1e-3;
            }
            (a, b, c)
        });
    let across_pi = (unit_axis(), vec6_strategy(1.0), vec6_strategy(0.3)).prop_map(|(n, b, c)| {
        let mut a = Vec6::zeros();
        a.fixed_rows_mut::<3>(0)
            .copy_from(&(n.into_inner() * (PI / 2.0)));
        (a, b, c)
    });
    prop_oneof![general, small, across_pi]
        .prop_map(|(y0, y1, y2)| Trajectory { y0, y1, y2 })
        .prop_filter("stay away from phi = 2 pi", |tr| {
            [-0.102, -0.05, 0.0, 0.05, 0.102]
                .iter()
                .all(|&t| tr.y(t).fixed_rows::<3>(0).norm() < PI - 0.3)
        })
}

fn dual_quat_dot(tr: &Trajectory, t: f64) -> DualQuat {
    DualQuat::from_vec8(&diff(|s| tr.x(s).vec8(), t, 1e-3))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn exp_of_log_is_identity(x in pose(2.0 * PI - 1e-9)) {
        let back = UnitDualQuat::exp(&x.log());
        prop_assert!((back.vec8() - x.vec8()).amax() < 1e-14, "{:?} vs {:?}", back, x);
    }

    #[test]
    fn log_of_exp_is_identity_inside_the_principal_range(g in vec6_strategy(1.0)) {
        // |P(g)| < pi is where log is the inverse of exp.
        let g = PureDualQuat::from_vec6(&g);
        let back = UnitDualQuat::exp(&g).log();
        prop_assert!((back.vec6() - g.vec6()).amax() < 1e-14);
    }

    #[test]
    fn exp_is_unit(g in vec6_strategy(5.0)) {
        let x = UnitDualQuat::exp(&PureDualQuat::from_vec6(&g));
        let (a, b) = x.norm();
        prop_assert!((a - 1.0).abs() < 1e-15);
        prop_assert!(b.abs() < 1e-14);
        // the dual-number norm agrees with x x^* = 1
        let xx = x.dual_quat() * x.conj();
        prop_assert!((xx.vec8() - DualQuat::ONE.vec8()).amax() < 1e-14);
    }

    #[test]
    fn power_scales_angle_and_translation_separately(x in pose(2.0 * PI - 1e-6), l in -2.0..2.0f64) {
        // Definition 3.1: x^{l} = r^{l} + eps (1/2) l p r^{l}
        let xl = x.powf(l);
        let rl = x.rotation().powf(l);
        let expected = UnitDualQuat::from_rotation_translation(&rl, &(x.translation() * l));
        prop_assert!((xl.vec8() - expected.vec8()).amax() < 1e-13);
        // the half power lies exactly halfway: twice its log is the log
        let half = x.powf(0.5);
        prop_assert!((half.log().vec6() * 2.0 - x.log().vec6()).amax() < 1e-13);
    }

    #[test]
    fn q8_maps_log_rate_to_dq_derivative(tr in trajectory(), t in -0.1..0.1f64) {
        // vec8 dx = Q8(x) vec6 dy (3.14)
        let x = tr.x(t);
        let fd = diff(|s| tr.x(s).vec8(), t, 1e-3);
        let an = q8(&x) * tr.y_dot(t);
        prop_assert!(rel(&an, &fd) < 1e-9, "Q8: {an} vs {fd}");
    }

    #[test]
    fn e_maps_log_rate_to_dual_velocity(tr in trajectory(), t in -0.1..0.1f64) {
        // vec6 zeta = E(x) vec6 dy (3.19), zeta = omega + eps dp, omega = 2 dr r^*
        let x = tr.x(t);
        let r_dot = Quat::from_vec4(&diff(|s| tr.x(s).rotation().vec4(), t, 1e-3));
        let omega = (r_dot * x.rotation().conj()).scale(2.0).vec3();
        let p_dot = diff(|s| tr.x(s).translation(), t, 1e-3);
        let zeta = Vec6::from([omega[0], omega[1], omega[2], p_dot[0], p_dot[1], p_dot[2]]);
        let an = e(&x) * tr.y_dot(t);
        prop_assert!(rel(&an, &zeta) < 1e-9, "E: {an} vs {zeta}");
        // (3.23): the twist is A(x) zeta; (3.25): G_log = A E; (3.13): dx = (1/2) xi x.
        let xi = twist(&x, &dual_quat_dot(&tr, t));
        prop_assert!(rel(&(a(&x) * zeta), &xi) < 1e-9);
        prop_assert!(rel(&(g_log(&x) * tr.y_dot(t)), &xi) < 1e-9);
        prop_assert!(rel(&(a(&x) * e(&x)), &g_log(&x)) < 1e-14);
    }

    #[test]
    fn log_rate_inverts_q8(tr in trajectory(), t in -0.1..0.1f64) {
        let x = tr.x(t);
        let dx = DualQuat::from_vec8(&(q8(&x) * tr.y_dot(t)));
        prop_assert!(rel(&log_rate(&x, &dx), &tr.y_dot(t)) < 1e-12);
    }

    #[test]
    fn inverses(x in pose(2.0 * PI - 0.05)) {
        let i6 = Mat6::identity();
        let i3 = Mat3::identity();
        let r = x.rotation();
        // cond(W) grows as 1/sin(phi/2) toward phi = 2 pi; the tolerance follows it.
        let tol = 1e-13 / (x.angle() / 2.0).sin().max(1e-3);
        prop_assert!(rel(&(w(&r) * w_inv(&r)), &i3) < tol);
        prop_assert!(rel(&(w_inv(&r) * w(&r)), &i3) < tol);
        prop_assert!(rel(&(e(&x) * e_inv(&x)), &i6) < tol);
        prop_assert!(rel(&(g_log(&x) * g_log_inv(&x)), &i6) < tol);
        prop_assert!(rel(&(g_log_inv(&x) * g_log(&x)), &i6) < tol);
        prop_assert!(rel(&(a(&x) * a_inv(&x)), &i6) < 1e-15);
        // G_log^-1 = E^-1 A^-1 (Theorem 3.2)
        prop_assert!(rel(&(e_inv(&x) * a_inv(&x)), &g_log_inv(&x)) < 1e-15);
    }

    #[test]
    fn derivatives_of_the_matrices(tr in trajectory(), t in -0.1..0.1f64) {
        let x = tr.x(t);
        let yd = tr.y_dot(t);
        let ud = yd.fixed_rows::<3>(0).into_owned();
        let h = 1e-3;
        let fd_q8 = diff(|s| q8(&tr.x(s)), t, h);
        prop_assert!(rel(&q8_dot(&x, &yd), &fd_q8) < 1e-8, "Q8-dot");
        let fd_e = diff(|s| e(&tr.x(s)), t, h);
        prop_assert!(rel(&e_dot(&x, &yd), &fd_e) < 1e-8, "E-dot");
        let fd_a = diff(|s| a(&tr.x(s)), t, h);
        prop_assert!(rel(&a_dot(&yd), &fd_a) < 1e-8, "A-dot");
        let fd_g = diff(|s| g_log(&tr.x(s)), t, h);
        prop_assert!(rel(&g_log_dot(&x, &yd), &fd_g) < 1e-8, "G_log-dot");
        let fd_gi = diff(|s| g_log_inv(&tr.x(s)), t, h);
        prop_assert!(rel(&g_log_inv_dot(&x, &yd), &fd_gi) < 1e-8, "G_log^-1-dot");
        let fd_w = diff(|s| w(&tr.x(s).rotation()), t, h);
        prop_assert!(rel(&w_dot(&x.rotation(), &ud), &fd_w) < 1e-8, "W-dot");
        // and the closed form of d/dt W^-1 equals -W^-1 W-dot W^-1
        let r = x.rotation();
        let other = -(w_inv(&r) * w_dot(&r, &ud) * w_inv(&r));
        prop_assert!(rel(&w_inv_dot(&r, &ud), &other) < 1e-12, "W^-1-dot two ways");
    }

    #[test]
    fn second_derivative_relation(tr in trajectory(), t in -0.1..0.1f64) {
        // vec8 ddx = Q8-dot vec6 dy + Q8 vec6 ddy (3.18)
        let x = tr.x(t);
        let ydd = tr.y2 * 2.0;
        let an = q8_dot(&x, &tr.y_dot(t)) * tr.y_dot(t) + q8(&x) * ydd;
        let fd = diff(|s| q8(&tr.x(s)) * tr.y_dot(s), t, 1e-3);
        prop_assert!(rel(&an, &fd) < 1e-8);
    }

    #[test]
    fn adjoints_move_wrenches_with_their_lever_arm(
        x in pose(2.0 * PI),
        f in proptest::array::uniform3(-5.0..5.0f64),
        m in proptest::array::uniform3(-5.0..5.0f64),
        om in proptest::array::uniform3(-1.0..1.0f64),
        v in proptest::array::uniform3(-1.0..1.0f64),
    ) {
        let wrench = PureDualQuat::new(Vec3::from(f), Vec3::from(m));
        let tw = PureDualQuat::new(Vec3::from(om), Vec3::from(v));
        let r = x.rotation();
        let rm = r.rotation_matrix();
        // (3.31): Ad(r) rotates both parts, keeping the lever arm
        let wr = adjoint::ad_rotation(&r, &wrench);
        prop_assert!((wr.primary - rm * wrench.primary).amax() < 1e-13);
        prop_assert!((wr.dual - rm * wrench.dual).amax() < 1e-13);
        // (3.32): Ad(x) adds p x f
        let wx = adjoint::ad_pose(&x, &wrench);
        let p = x.translation();
        prop_assert!((wx.dual - (rm * wrench.dual + p.cross(&(rm * wrench.primary)))).amax() < 1e-12);
        // both equal the DQ sandwich x h x^*
        let sandwich = adjoint::ad_dual_quat(&x, &wrench.dual_quat());
        prop_assert!((sandwich.vec8() - wx.dual_quat().vec8()).amax() < 1e-12);
        prop_assert!((adjoint::ad_pose_matrix(&x) * wrench.vec6() - wx.vec6()).amax() < 1e-12);
        prop_assert!((adjoint::ad_rotation_matrix(&r) * wrench.vec6() - wr.vec6()).amax() < 1e-12);
        // power is frame-invariant: (vec6 xi)^T I# vec6 varsigma is the same after Ad(x) of both
        let before = tw.vec6().dot(&(flipper() * wrench.vec6()));
        let after = adjoint::ad_pose(&x, &tw).vec6().dot(&(flipper() * wx.vec6()));
        prop_assert!((before - after).abs() < 1e-11 * before.abs().max(1.0));
    }

    #[test]
    fn rotation_matrix_is_the_sandwich(x in pose(2.0 * PI), v in proptest::array::uniform3(-3.0..3.0f64)) {
        let r = x.rotation();
        let v = Vec3::from(v);
        let sandwich = (r.quat() * Quat::from_vec3(&v) * r.conj()).vec3();
        prop_assert!((r.rotation_matrix() * v - sandwich).amax() < 1e-13);
        prop_assert!((r.rotate(&v) - sandwich).amax() < 1e-13);
        // Lemma C.2 literally: Ī H+4(r) H-4(r^*) Ī^T
        let ibar = dq::matrices::reducing();
        let lemma = ibar * r.hamilton_plus() * r.conj().hamilton_minus() * ibar.transpose();
        prop_assert!((lemma - r.rotation_matrix()).amax() < 1e-15);
        // and the matrix goes back to +-r
        let back = UnitQuat::from_rotation_matrix(&r.rotation_matrix());
        let d = (back.vec4() - r.vec4()).amax().min((back.vec4() + r.vec4()).amax());
        prop_assert!(d < 1e-13);
        // S(v) w = v x w (3.5)
        prop_assert!((skew(&v) * Vec3::x() - v.cross(&Vec3::x())).amax() == 0.0);
    }

    #[test]
    fn switched_log_takes_the_short_way(x in pose(2.0 * PI)) {
        // (4.24): the rotation part of the switched log never exceeds a quarter turn of y
        let y = switched_log(&x);
        prop_assert!(y.primary.norm() <= PI / 2.0 + 1e-15);
        // it is the log of x or of -x, whichever is nearer to 1 in vec8
        let (arg, sheet) = switched_argument(&x);
        let d_minus = (x.vec8() - DualQuat::ONE.vec8()).norm();
        let d_plus = (x.vec8() + DualQuat::ONE.vec8()).norm();
        let expected = if d_minus <= d_plus { Sheet::Positive } else { Sheet::Negative };
        prop_assert_eq!(sheet, expected);
        prop_assert_eq!(arg.log(), y);
        // -x and x give the same switched log (the same pose), except on the boundary
        if x.primary.w.abs() > 1e-12 {
            prop_assert!((switched_log(&-x).vec6() - y.vec6()).amax() < 1e-14);
        }
    }

    #[test]
    fn normalize_repairs_a_perturbed_pose(x in pose(2.0 * PI), e in proptest::array::uniform8(-1e-3..1e-3f64)) {
        let perturbed = DualQuat::from_vec8(&(x.vec8() + Vec8::from(e)));
        let n = UnitDualQuat::new_normalize(perturbed).unwrap();
        let (a, b) = n.norm();
        prop_assert!((a - 1.0).abs() < 1e-15 && b.abs() < 1e-15);
        prop_assert!(UnitDualQuat::try_new(n.dual_quat(), 1e-12).is_ok());
    }
}

#[test]
fn switched_log_is_zero_at_both_identities() {
    assert_eq!(switched_log(&UnitDualQuat::IDENTITY), PureDualQuat::ZERO);
    assert_eq!(switched_log(&-UnitDualQuat::IDENTITY), PureDualQuat::ZERO);
    // the plain log of -1 is a full turn
    assert!((UnitDualQuat::IDENTITY.log().primary.norm()).abs() == 0.0);
    assert!(((-UnitDualQuat::IDENTITY).log().primary.norm() - PI).abs() < 1e-15);
}

#[test]
fn switched_log_goes_the_short_way_near_minus_one() {
    // E7's case: x_cd = cos(pi + 0.1) + k sin(pi + 0.1), a 0.2 rad rotation about -k written
    // in the hemisphere of -1; and x_cd = -1 - eps (1/2) 0.3 i, a pure translation.
    let a = PI + 0.1;
    let x = UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(Quat::new(
        a.cos(),
        0.0,
        0.0,
        a.sin(),
    )));
    let plain = x.log();
    let switched = switched_log(&x);
    // x = -(cos 0.1 + k sin 0.1): the plain log is a rotation of 2 pi - 0.2 about -k
    assert!((plain.primary - Vec3::new(0.0, 0.0, -(PI - 0.1))).amax() < 1e-14);
    // the switched one is 0.2 rad about k: the same pose, the short way
    assert!((switched.primary - Vec3::new(0.0, 0.0, 0.1)).amax() < 1e-15);

    let t = UnitDualQuat::new_unchecked(DualQuat::new(
        Quat::from_real(-1.0),
        Quat::new(0.0, -0.15, 0.0, 0.0),
    ));
    let plain = t.log();
    let switched = switched_log(&t);
    assert!(
        (plain.primary.norm() - PI).abs() < 1e-15,
        "plain log: a 2 pi rotation"
    );
    assert_eq!(switched.primary, Vec3::zeros(), "switched: no rotation");
    assert!((switched.dual - Vec3::new(0.15, 0.0, 0.0)).amax() < 1e-15);
    assert!((t.translation() - Vec3::new(0.3, 0.0, 0.0)).amax() < 1e-15);
}

#[test]
fn unit_checks_name_the_cause() {
    use dq::NotUnitError;
    let bad = DualQuat::new(Quat::new(2.0, 0.0, 0.0, 0.0), Quat::ZERO);
    assert!(matches!(
        UnitDualQuat::try_new(bad, 1e-9),
        Err(NotUnitError::PrimaryNorm { .. })
    ));
    let skewed = DualQuat::new(Quat::ONE, Quat::from_real(0.1));
    assert!(matches!(
        UnitDualQuat::try_new(skewed, 1e-9),
        Err(NotUnitError::DualNotOrthogonal { .. })
    ));
    let nan = DualQuat::new(Quat::new(f64::NAN, 0.0, 0.0, 0.0), Quat::ZERO);
    assert_eq!(
        UnitDualQuat::new_normalize(nan),
        Err(NotUnitError::NotFinite)
    );
    assert_eq!(
        UnitDualQuat::new_normalize(DualQuat::ZERO),
        Err(NotUnitError::Zero)
    );
    assert!(UnitQuat::try_new(Quat::new(0.0, 0.0, 0.0, 1.0), 0.0).is_ok());
}

#[test]
fn near_zero_rotation_has_no_zero_over_zero() {
    for &theta in &[0.0, 1e-300, 1e-200, 1e-20, 1e-9, 1e-5] {
        let r = UnitQuat::exp(&Vec3::new(theta, 0.0, 0.0));
        let x = UnitDualQuat::from_rotation_translation(&r, &Vec3::new(0.1, 0.2, 0.3));
        for m in [q8(&x).amax(), g_log_inv(&x).amax(), g_log(&x).amax()] {
            assert!(m.is_finite(), "theta = {theta}");
        }
        let yd = Vec6::from([1.0, -2.0, 0.5, 0.1, 0.2, 0.3]);
        assert!(q8_dot(&x, &yd).amax().is_finite());
        assert!(g_log_inv_dot(&x, &yd).amax().is_finite());
        // at zero rotation W = 2 I and W^-1 = I / 2, E = 2 I
        if theta < 1e-15 {
            assert!((w(&r) - Mat3::identity() * 2.0).amax() < 1e-15);
            assert!((w_inv(&r) - Mat3::identity() * 0.5).amax() < 1e-15);
        }
        let back = x.log().primary[0];
        assert!(
            (back - theta).abs() <= theta * 1e-15,
            "theta = {theta}: log gives {back}"
        );
    }
}

#[test]
fn w_inv_transpose_mul_is_the_matrix_product_and_finite_at_minus_one() {
    use dq::differential::w_inv_transpose_mul;
    for (axis, angle) in [
        (Vec3::new(1.0, 2.0, -0.5), 0.3),
        (Vec3::new(0.0, 0.0, 1.0), 1e-9),
        (Vec3::new(-1.0, 0.4, 0.2), 3.0),
        (Vec3::new(0.3, -0.2, 0.9), 5.9),
    ] {
        let r = UnitQuat::from_axis_angle(&Unit::new_normalize(axis), angle);
        let v = Vec3::new(0.7, -1.1, 0.4);
        let m = w_inv(&r).transpose() * v;
        assert!((w_inv_transpose_mul(&r, &v) - m).amax() < 1e-12 * m.amax().max(1.0));
    }
    // at r = -1 (log = pi k) a vector along k maps to half itself
    let minus_one = -UnitQuat::IDENTITY;
    let v = Vec3::new(0.0, 0.0, 2.0);
    assert_eq!(
        w_inv_transpose_mul(&minus_one, &v),
        Vec3::new(0.0, 0.0, 1.0)
    );
}
