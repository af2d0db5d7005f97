//! The admittance laws against the properties the thesis proves and the cases it simulates.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::f64::consts::PI;

use control::admittance::free_body::FreeBodyLaw;
use control::admittance::{
    AcIm, AcImParams, AcLog, AcLogOnly, AcLogOnlyParams, AcLogParams, AdmittanceInput,
    PoseTrajectory, aclog_stiffness_matrix, aclog_stiffness_wrench,
};
use control::{Spd3, Spd6};
use dq::{DualQuat, Mat3, PureDualQuat, Quat, UnitDualQuat, UnitQuat, Vec3, Vec6};
use nalgebra::Unit;
use proptest::prelude::*;

fn aclog_params(switch: bool) -> AcLogParams {
    AcLogParams {
        inertia: Spd6::scaled_identity(1.5).unwrap(),
        damping: Spd6::scaled_identity(300.0).unwrap(),
        stiffness_rotation: Spd3::scaled_identity(80.0).unwrap(),
        stiffness_translation: Spd3::scaled_identity(80.0).unwrap(),
        unwinding_switch: switch,
    }
}

fn acim_params() -> AcImParams {
    AcImParams {
        inertia: Spd6::scaled_identity(1.5).unwrap(),
        damping: Spd6::scaled_identity(300.0).unwrap(),
        stiffness_rotation: Spd3::scaled_identity(80.0).unwrap(),
        stiffness_translation: Spd3::scaled_identity(80.0).unwrap(),
    }
}

fn rot_z_half(half: f64) -> UnitDualQuat {
    UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(Quat::new(
        half.cos(),
        0.0,
        0.0,
        half.sin(),
    )))
}

fn zero_wrench(_: f64) -> PureDualQuat {
    PureDualQuat::ZERO
}

// ------------------------------------------------------------------------------ ACLogOnly

#[test]
fn aclog_only_follows_the_linear_ode_and_settles_at_the_static_deflection() {
    // M ddy + B dy + K y = -w with a force-only wrench: w = (I# E)^T sigma = [0; 2 f], constant.
    let (m, b, k) = (2.0, 12.0, 50.0); // underdamped: zeta = 12 / (2 sqrt(100)) = 0.6
    let params = AcLogOnlyParams {
        inertia: Spd6::scaled_identity(m).unwrap(),
        damping: Spd6::scaled_identity(b).unwrap(),
        stiffness: Spd6::scaled_identity(k).unwrap(),
    };
    let f = Vec3::new(3.0, -1.0, 0.5);
    let w = f * 2.0; // on the translation rows of y
    let exact = |t: f64, i: usize| {
        // y(0) = 0, dy(0) = 0: y = -w/k (1 - e^{-a t}(cos wd t + a/wd sin wd t))
        let a = b / (2.0 * m);
        let wd = (k / m - a * a).sqrt();
        -w[i] / k * (1.0 - (-a * t).exp() * ((wd * t).cos() + a / wd * (wd * t).sin()))
    };
    let mut errs = Vec::new();
    for dt in [1e-3, 1e-4] {
        let mut c = AcLogOnly::new(params);
        let wrench = PureDualQuat::new(f, Vec3::zeros());
        let mut worst: f64 = 0.0;
        let steps = (2.0 / dt) as usize;
        for s in 1..=steps {
            c.step_displacement(&wrench, dt).unwrap();
            let t = s as f64 * dt;
            for i in 0..3 {
                worst = worst.max((c.log_displacement()[3 + i] - exact(t, i)).abs());
                assert!(c.log_displacement()[i].abs() < 1e-15, "no rotation");
            }
        }
        errs.push(worst);
        // after 2 s (a = 3/s) it sits at the static deflection y = -K^-1 w
        for i in 0..3 {
            assert!(
                (c.log_displacement()[3 + i] + w[i] / k).abs() < 3e-3 * (w[i] / k).abs().max(1e-3)
            );
        }
    }
    assert!(errs[0] < 2e-3, "dt = 1e-3: {}", errs[0]);
    assert!(errs[1] < errs[0] / 5.0, "first order in dt: {errs:?}");
}

// ------------------------------------------------------------------------------ ACLog energy

fn random_pose(axis: [f64; 3], angle: f64, p: [f64; 3]) -> UnitDualQuat {
    let a = Vec3::from(axis);
    let a = if a.norm() < 1e-6 { Vec3::z() } else { a };
    UnitDualQuat::from_axis_angle_translation(&Unit::new_normalize(a), angle, &Vec3::from(p))
}

fn anisotropic(switch: bool) -> AcLogParams {
    AcLogParams {
        inertia: Spd6::diagonal([0.2, 0.3, 0.25, 1.5, 1.2, 1.8]).unwrap(),
        damping: Spd6::diagonal([3.0, 2.0, 2.5, 20.0, 30.0, 25.0]).unwrap(),
        stiffness_rotation: Spd3::try_new(Mat3::new(
            92.0, 5.0, 0.0, 5.0, 92.0, 3.0, 0.0, 3.0, 90.0,
        ))
        .unwrap(),
        stiffness_translation: Spd3::diagonal([95.0, 95.0, 100.0]).unwrap(),
        unwinding_switch: switch,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn aclog_free_motion_never_gains_energy(
        axis in proptest::array::uniform3(-1.0..1.0f64), angle in 0.0..3.0f64,
        p in proptest::array::uniform3(-0.3..0.3f64), w0 in proptest::array::uniform6(-1.0..1.0f64)
    ) {
        // Theorem 4.1: dE/dt = -zeta^T B zeta <= 0 in free motion. Semi-implicit Euler adds an
        // O(dt) error; the increase allowed per step shrinks with dt.
        let mut gains = Vec::new();
        for dt in [1e-3, 2.5e-4] {
            let mut c = AcLog::new(anisotropic(true));
            c.reset(random_pose(axis, angle, p), Vec6::from(w0));
            let mut e = c.energy();
            let mut worst_gain: f64 = 0.0;
            for _ in 0..((1.0 / dt) as usize) {
                c.step_displacement(&PureDualQuat::ZERO, dt).unwrap();
                let e2 = c.energy();
                worst_gain = worst_gain.max(e2 - e);
                e = e2;
            }
            gains.push(worst_gain);
        }
        prop_assert!(gains[0] < 1e-3, "energy rose by {} in one step at dt = 1e-3", gains[0]);
        prop_assert!(gains[1] <= gains[0] / 2.0 + 1e-12, "the gain does not shrink with dt: {gains:?}");
    }

    #[test]
    fn aclog_energy_balance_holds_along_a_run(
        axis in proptest::array::uniform3(-1.0..1.0f64), angle in 0.0..2.5f64,
        p in proptest::array::uniform3(-0.2..0.2f64), wr in proptest::array::uniform6(-5.0..5.0f64)
    ) {
        // E(T) - E(0) = integral of (-zeta^T I# w - zeta^T B zeta) dt
        let mut residuals = Vec::new();
        for dt in [1e-3, 2.5e-4] {
            let params = anisotropic(true);
            let mut c = AcLog::new(params);
            c.reset(random_pose(axis, angle, p), Vec6::zeros());
            let e0 = c.energy();
            let wrench = PureDualQuat::from_vec6(&Vec6::from(wr));
            let flipped = Vec6::from([wr[3], wr[4], wr[5], wr[0], wr[1], wr[2]]);
            let mut work = 0.0;
            for _ in 0..((0.5 / dt) as usize) {
                let z0 = *c.dual_velocity();
                c.step_displacement(&wrench, dt).unwrap();
                let z = (z0 + c.dual_velocity()) * 0.5;
                work += (-z.dot(&flipped) - z.dot(&(params.damping.matrix() * z))) * dt;
            }
            residuals.push((c.energy() - e0 - work).abs());
        }
        // the residual is the integration error: it shrinks (about linearly) with dt
        // (down to the work estimate's own trapezoid error, about 1e-5 here)
        prop_assert!(residuals[1] < residuals[0] / 2.0 + 1e-5, "{residuals:?}");
    }

    #[test]
    fn potential_rate_is_zeta_times_the_elastic_wrench(
        axis in proptest::array::uniform3(-1.0..1.0f64), angle in 0.0..3.0f64,
        p in proptest::array::uniform3(-0.5..0.5f64), z in proptest::array::uniform6(-1.0..1.0f64)
    ) {
        // dU/dt = zeta^T K'_d y (4.15), by a central difference along the motion dx = (1/2) xi x
        let params = anisotropic(false);
        let x = random_pose(axis, angle, p);
        let zeta = Vec6::from(z);
        let u = |x: &UnitDualQuat| {
            let mut c = AcLog::new(params);
            c.reset(*x, Vec6::zeros());
            c.energy()
        };
        let moved = |h: f64| {
            // zeta = [omega; dp]: r <- exp(omega h / 2) r, p <- p + dp h
            let r = UnitQuat::exp(&(zeta.fixed_rows::<3>(0) * (0.5 * h))) * x.rotation();
            let pp = x.translation() + zeta.fixed_rows::<3>(3) * h;
            UnitDualQuat::from_rotation_translation(&r, &pp)
        };
        let h = 1e-5;
        let fd = (u(&moved(h)) - u(&moved(-h))) / (2.0 * h);
        let k = aclog_stiffness_wrench(&x, params.stiffness_rotation.matrix(), params.stiffness_translation.matrix());
        let an = zeta.dot(&k);
        prop_assert!((fd - an).abs() < 1e-6 * an.abs().max(1.0), "{fd} vs {an}");
        // and K'_d is invertible (Lemma 4.1), the matrix agreeing with the vector form
        let kd = aclog_stiffness_matrix(&x, params.stiffness_rotation.matrix(), params.stiffness_translation.matrix());
        prop_assert!((kd * x.log().vec6() - k).amax() < 1e-9 * k.amax().max(1.0));
        prop_assert!(kd.determinant().abs() > 1e-6);
    }

    #[test]
    fn potential_is_port_symmetric(
        axis in proptest::array::uniform3(-1.0..1.0f64), angle in 0.0..3.1f64,
        p in proptest::array::uniform3(-0.5..0.5f64)
    ) {
        // Lemma C.4: U seen from F_c (x_cd) equals U seen from F_d (x_dc = x_cd^*)
        let params = anisotropic(false);
        let x = random_pose(axis, angle, p);
        let u = |x: UnitDualQuat| {
            let mut c = AcLog::new(params);
            c.reset(x, Vec6::zeros());
            c.energy()
        };
        let (a, b) = (u(x), u(x.inverse()));
        prop_assert!((a - b).abs() < 1e-12 * a.max(1.0), "{a} vs {b}");
    }
}

#[test]
fn example_4_1_rank_five_stiffness() {
    // K_phi = 80 I, K_p = diag(0, 80, 80), r_cd = 1, p_cd = 0.1 i: K'_d of (4.23), rank 5
    let x = UnitDualQuat::from_translation(&Vec3::new(0.1, 0.0, 0.0));
    let kd = aclog_stiffness_matrix(
        &x,
        &(Mat3::identity() * 80.0),
        &Mat3::from_diagonal(&Vec3::new(0.0, 80.0, 80.0)),
    );
    let expected = nalgebra::SMatrix::<f64, 6, 6>::from_row_slice(&[
        160.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
        0.0, 160.0, 0.0, 0.0, 0.0, 8.0, //
        0.0, 0.0, 160.0, 0.0, -8.0, 0.0, //
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 0.0, 0.0, 160.0, 0.0, //
        0.0, 0.0, 0.0, 0.0, 0.0, 160.0,
    ]);
    assert!((kd - expected).amax() < 1e-12, "{kd}");
    assert_eq!(kd.rank(1e-9), 5);
    // and y = eps 0.05 i is an equilibrium: K'_d y = 0 (4.21)
    assert!((kd * x.log().vec6()).amax() < 1e-13);
}

// ------------------------------------------------------------------------------ E7 unwinding

fn run_aclog(
    switch: bool,
    x0: UnitDualQuat,
    seconds: f64,
) -> control::admittance::free_body::FreeBodyRun {
    let mut law = FreeBodyLaw::AcLog(AcLog::new(aclog_params(switch)));
    law.reset(x0, Vec6::zeros());
    law.run(1e-3, seconds, &[], zero_wrench).unwrap()
}

#[test]
fn e7_switched_aclog_takes_the_short_way_and_unswitched_unwinds() {
    // x_cd = cos(pi + 0.1) + k sin(pi + 0.1): a 0.2 rad rotation written in the hemisphere of -1
    let x0 = rot_z_half(PI + 0.1);
    let short = run_aclog(true, x0, 30.0);
    let long = run_aclog(false, x0, 30.0);
    assert!(
        (short.rotation_travelled - 0.2).abs() < 0.01,
        "switched: {}",
        short.rotation_travelled
    );
    assert!(
        (long.rotation_travelled - (2.0 * PI - 0.2)).abs() < 0.05,
        "unswitched: {}",
        long.rotation_travelled
    );
    // both end at the same pose (x_cd = +-1)
    for r in [&short, &long] {
        let a = r.last.x_cd.angle();
        assert!(a.min(2.0 * PI - a) < 5e-3, "not back at the pose: {a}");
    }
    // x_cd = -1 - eps (1/2) 0.3 i: a pure translation written at -1
    let x0 = UnitDualQuat::new_unchecked(DualQuat::new(
        Quat::from_real(-1.0),
        Quat::new(0.0, -0.15, 0.0, 0.0),
    ));
    let short = run_aclog(true, x0, 30.0);
    let long = run_aclog(false, x0, 30.0);
    assert!(
        short.rotation_travelled < 1e-9,
        "switched only translates: {}",
        short.rotation_travelled
    );
    assert!(
        (long.rotation_travelled - 2.0 * PI).abs() < 0.05,
        "unswitched turns 2 pi: {}",
        long.rotation_travelled
    );
    // (B_d / K = 3.75 s time constants: after 30 s, e^-8 of the initial 0.3 m is left)
    assert!(
        short.last.x_cd.translation().norm() < 1e-3 && long.last.x_cd.translation().norm() < 1e-3
    );
}

// ------------------------------------------------------------------------------ obstruction

#[test]
fn acim_is_trapped_at_pi_and_aclog_is_not() {
    // 5.5.4.5: x_cd = cos(pi/2) + k sin(pi/2), a rotation of pi about z, an eigenvector of an
    // isotropic K_phi, at rest: ACIm's error stays; ACLog converges.
    let x0 = rot_z_half(PI / 2.0);
    let mut acim = FreeBodyLaw::AcIm(AcIm::new(acim_params()));
    acim.reset(x0, Vec6::zeros());
    let r = acim.run(1e-3, 10.0, &[], zero_wrench).unwrap();
    assert!(
        (r.last.error_norm - PI).abs() < 1e-9,
        "ACIm trapped at pi: {}",
        r.last.error_norm
    );
    let mut aclog = FreeBodyLaw::AcLog(AcLog::new(aclog_params(true)));
    aclog.reset(x0, Vec6::zeros());
    let r = aclog.run(1e-3, 40.0, &[], zero_wrench).unwrap();
    assert!(
        r.last.error_norm < 1e-3,
        "ACLog converges: {}",
        r.last.error_norm
    );

    // with the constant wrench [4, 0.8, 0.8, 0, 0, 0] from p = 0.05 i + 0.01 j + 0.01 k: ACIm's
    // rotation stays at pi while the translation settles
    let x0 = UnitDualQuat::from_rotation_translation(
        &rot_z_half(PI / 2.0).rotation(),
        &Vec3::new(0.05, 0.01, 0.01),
    );
    let w = PureDualQuat::new(Vec3::new(4.0, 0.8, 0.8), Vec3::zeros());
    let mut acim = FreeBodyLaw::AcIm(AcIm::new(acim_params()));
    acim.reset(x0, Vec6::zeros());
    let r = acim.run(1e-3, 30.0, &[], |_| w).unwrap();
    assert!(
        (r.last.x_cd.angle() - PI).abs() < 1e-9,
        "rotation unchanged: {}",
        r.last.x_cd.angle()
    );
    assert!(r.last.zeta.norm() < 1e-3, "settled: {}", r.last.zeta.norm());
    // at the static deflection K'_p p = -f, K'_p = 80 I for the isotropic K_p
    assert!((r.last.x_cd.translation() + Vec3::new(4.0, 0.8, 0.8) / 80.0).norm() < 1e-3);
    let mut aclog = FreeBodyLaw::AcLog(AcLog::new(aclog_params(true)));
    aclog.reset(x0, Vec6::zeros());
    let r = aclog.run(1e-3, 40.0, &[], |_| w).unwrap();
    let a = r.last.x_cd.angle();
    assert!(a.min(2.0 * PI - a) < 2e-3, "ACLog turns back: {a}");
}

#[test]
fn near_pi_acim_is_much_slower_than_aclog() {
    // from x_cd = cos(pi/2 - 0.002) + k sin(pi/2 - 0.002): time until the rotation is below 0.05 rad
    let x0 = rot_z_half(PI / 2.0 - 0.002);
    let settle = |mut law: FreeBodyLaw| {
        law.reset(x0, Vec6::zeros());
        let dt = 1e-3;
        for k in 0..200_000 {
            law.step_displacement(&PureDualQuat::ZERO, dt).unwrap();
            let a = law.sample(0.0).x_cd.angle();
            if a.min(2.0 * PI - a) < 0.05 {
                return (k + 1) as f64 * dt;
            }
        }
        f64::INFINITY
    };
    let t_log = settle(FreeBodyLaw::AcLog(AcLog::new(aclog_params(true))));
    let t_im = settle(FreeBodyLaw::AcIm(AcIm::new(acim_params())));
    eprintln!(
        "settling below 0.05 rad: ACLog {t_log} s, ACIm {t_im} s, ratio {}",
        t_im / t_log
    );
    assert!(
        t_log.is_finite() && t_im > 2.0 * t_log,
        "ACLog {t_log} s, ACIm {t_im} s"
    );
}

// ------------------------------------------------------------------------------ trajectory

#[test]
fn compliant_trajectory_derivatives_match_finite_differences_and_stay_unit() {
    let mut c = AcLog::new(anisotropic(true));
    c.reset(
        random_pose([0.3, -0.2, 0.9], 1.2, [0.1, -0.05, 0.2]),
        Vec6::from([0.3, -0.1, 0.2, 0.05, 0.0, -0.02]),
    );
    let dt = 1e-4;
    // a moving desired pose: x_d(t) = exp(t g) (3.10), whose derivatives are Q8 g and
    // Q8-dot g g (3.14), (3.18) (the exp of (3.10) is not the series exponential: dx_d != g x_d)
    let g = PureDualQuat::new(Vec3::new(0.2, -0.1, 0.3), Vec3::new(0.05, 0.02, -0.01));
    let desired = |t: f64| {
        let x = UnitDualQuat::exp(&g.scale(t));
        let gv = g.vec6();
        PoseTrajectory {
            x,
            dx: DualQuat::from_vec8(&(dq::differential::q8(&x) * gv)),
            ddx: DualQuat::from_vec8(&(dq::differential::q8_dot(&x, &gv) * gv)),
        }
    };
    let wrench = PureDualQuat::new(Vec3::new(1.0, 2.0, -1.0), Vec3::new(0.1, -0.2, 0.05));
    let mut out = Vec::new();
    for k in 0..100_000 {
        let t = k as f64 * dt;
        // the desired trajectory at the end of the step, the time the output is for
        let input = AdmittanceInput {
            desired: desired(t + dt),
            wrench,
            r_eff: UnitQuat::IDENTITY,
        };
        let o = c.step(&input, dt).unwrap();
        let (a, b) = o.x.norm();
        assert!(
            (a - 1.0).abs() < 1e-12 && b.abs() < 1e-12,
            "x_c off the unit sphere at step {k}"
        );
        if (50_000..50_003).contains(&k) {
            out.push(o);
        }
    }
    // the step's outputs are at t + dt; differences over consecutive steps
    let fd = (out[2].x.vec8() - out[0].x.vec8()) / (2.0 * dt);
    assert!(
        (out[1].dx.vec8() - fd).amax() < 1e-5,
        "dx_c: {} vs {}",
        out[1].dx.vec8(),
        fd
    );
    let fdd = (out[2].dx.vec8() - out[0].dx.vec8()) / (2.0 * dt);
    assert!(
        (out[1].ddx.vec8() - fdd).amax() < 1e-3 * fdd.amax().max(1.0),
        "ddx_c"
    );
}

#[test]
fn bad_inputs_are_refused_and_leave_the_state() {
    let mut c = AcLog::new(aclog_params(true));
    let before = *c.displacement();
    let nan = PureDualQuat::new(Vec3::new(f64::NAN, 0.0, 0.0), Vec3::zeros());
    assert!(c.step_displacement(&nan, 1e-3).is_err());
    assert!(c.step_displacement(&PureDualQuat::ZERO, 0.0).is_err());
    assert!(
        c.step_displacement(&PureDualQuat::ZERO, f64::INFINITY)
            .is_err()
    );
    assert_eq!(*c.displacement(), before);
    assert!(Spd3::try_new(Mat3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_err());
    assert!(Spd3::try_new(Mat3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_err());
    assert!(Spd6::scaled_identity(f64::NAN).is_err());
}

// ------------------------------------------------------------------------------ twist ACLog

#[test]
fn twist_aclog_is_aclog_under_the_transformed_wrench() {
    // M_dxi dxi + B_dxi xi + K_dxi y = -I# psi with xi = A zeta is M_d dzeta + B_d zeta + K'_d y
    // = -A^T I# psi: ACLog under the wrench [f; m - p_cd x f]. Both integrate the same way.
    use control::admittance::AcLogTwist;
    let params = anisotropic(true);
    let x0 = random_pose([0.2, -0.5, 0.7], 1.1, [0.1, 0.05, -0.08]);
    let zeta0 = Vec6::from([0.1, -0.2, 0.05, 0.02, 0.0, -0.03]);
    let psi = PureDualQuat::new(Vec3::new(2.0, -1.0, 0.5), Vec3::new(0.1, 0.3, -0.2));
    // both integrate zeta the same way: the trajectories agree to rounding, at any dt
    let gap = |dt: f64| {
        let mut tw = AcLogTwist::new(params);
        tw.reset(x0, dq::differential::a(&x0) * zeta0);
        let mut al = AcLog::new(params);
        al.reset(x0, zeta0);
        let mut worst: f64 = 0.0;
        for _ in 0..((0.5 / dt) as usize) {
            let p = al.displacement().translation();
            let equivalent = PureDualQuat::new(psi.primary, psi.dual - p.cross(&psi.primary));
            tw.step_displacement(&psi, dt).unwrap();
            al.step_displacement(&equivalent, dt).unwrap();
            worst = worst.max((tw.displacement().vec8() - al.displacement().vec8()).amax());
        }
        assert!((tw.energy() - al.energy()).abs() < 1e-2 * al.energy().max(1.0));
        worst
    };
    let (g1, g2) = (gap(1e-3), gap(2.5e-4));
    eprintln!("twist law vs ACLog: {g1:.2e} at dt = 1e-3, {g2:.2e} at dt = 2.5e-4");
    assert!(g1 < 1e-12 && g2 < 1e-12, "{g1} {g2}");
}

#[test]
fn twist_aclog_feels_the_lever_arm_of_a_force() {
    // a pure force at an end-effector 0.2 m from the compliant frame: the twist law turns (the
    // lever arm makes a moment), ACLog, which only rotates the wrench (3.31), does not
    use control::admittance::{AcLogTwist, TwistAdmittanceInput};
    let params = aclog_params(true);
    let desired = PoseTrajectory::at_rest(UnitDualQuat::IDENTITY);
    let x_eff = UnitDualQuat::from_translation(&Vec3::new(0.0, 0.0, 0.2));
    let force = PureDualQuat::new(Vec3::new(5.0, 0.0, 0.0), Vec3::zeros());
    let mut tw = AcLogTwist::new(params);
    let mut al = AcLog::new(params);
    for _ in 0..2000 {
        tw.step(
            &TwistAdmittanceInput {
                desired,
                wrench: force,
                x_eff,
            },
            1e-3,
        )
        .unwrap();
        al.step(
            &AdmittanceInput {
                desired,
                wrench: force,
                r_eff: x_eff.rotation(),
            },
            1e-3,
        )
        .unwrap();
    }
    assert!(
        tw.displacement().angle() > 1e-3,
        "the twist law turned: {}",
        tw.displacement().angle()
    );
    assert!(
        al.displacement().angle() < 1e-12,
        "ACLog did not: {}",
        al.displacement().angle()
    );
}

#[test]
fn whole_body_admittance_moves_the_absolute_pose_and_keeps_the_relative_one() {
    // E10's idea: a wrench that is purely external moves the absolute compliant pose away and
    // back; the relative compliant pose, driven by the (zero) internal wrench, stays
    use control::admittance::{WholeBodyAdmittance, WholeBodyAdmittanceInput};
    let p = aclog_params(true);
    let mut wb = WholeBodyAdmittance::new(p, p);
    let abs_d = PoseTrajectory::at_rest(random_pose([0.0, 0.0, 1.0], 0.3, [0.5, 0.0, 1.0]));
    let rel_d = PoseTrajectory::at_rest(random_pose([0.0, 1.0, 0.0], PI, [0.0, 0.4, 0.0]));
    let push = PureDualQuat::new(Vec3::new(20.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.0));
    let mut max_dev: f64 = 0.0;
    let mut rel_dev: f64 = 0.0;
    let mut last = None;
    for k in 0..50_000 {
        let external = if k < 25_000 { push } else { PureDualQuat::ZERO };
        let input = WholeBodyAdmittanceInput {
            absolute: abs_d,
            relative: rel_d,
            external,
            internal: PureDualQuat::ZERO,
        };
        let out = wb.step(&input, 1e-3).unwrap();
        max_dev = max_dev.max((out.absolute.x.translation() - abs_d.x.translation()).norm());
        rel_dev = rel_dev.max((out.relative.x.vec8() - rel_d.x.vec8()).amax());
        last = Some(out);
    }
    let last = last.unwrap();
    assert!(max_dev > 0.05, "the absolute pose moved away: {max_dev}");
    assert!(
        (last.absolute.x.translation() - abs_d.x.translation()).norm() < 1e-3,
        "and came back"
    );
    assert!(rel_dev < 1e-15, "the relative pose stayed: {rel_dev}");
}
