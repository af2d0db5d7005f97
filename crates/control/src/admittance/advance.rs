//! A trajectory sample advanced in time along its own velocity and acceleration: the servo
//! follows the newest compliant reference at its measurement's time rather than at the time
//! the admittance computed it (docs/math.md, "The reference's extrapolation").
//!
//! With the thesis's pose `x = r + eps (1/2) p r` (3.9) and `dx`, `ddx` the first and second
//! time derivatives of `x` itself (not a twist; [`PoseTrajectory`]), the sample is split into
//! the rotation's and the translation's motion,
//!
//! - `omega = 2 dr r^*` (3.12), `omega-dot = 2 (ddr r^* + dr dr^*)`, with `r = P(x)`,
//!   `dr = P(dx)`, `ddr = P(ddx)`: the angular velocity and acceleration in the base frame;
//! - `p = 2 D(x) r^*`, `dp = 2 (D(dx) r^* + D(x) dr^*)`,
//!   `ddp = 2 (D(ddx) r^* + 2 D(dx) dr^* + D(x) ddr^*)`,
//!
//! (the dual velocity `zeta = omega + eps dp` of docs/math.md and its derivative), each
//! advanced to second order over `tau`,
//!
//! - `r(tau) = exp((1/2)(omega tau + (1/2) omega-dot tau^2)) r` (the quaternion `exp` of (3.11):
//!   a unit quaternion by construction, normalized once more),
//! - `p(tau) = p + dp tau + (1/2) ddp tau^2`,
//! - `x(tau) = r(tau) + eps (1/2) p(tau) r(tau)`, a unit dual quaternion by construction,
//!
//! and the velocity and acceleration rebuilt at `x(tau)` from `omega + omega-dot tau`,
//! `dp + ddp tau` and the accelerations kept, so that the sample stays a consistent one (its
//! `dx` tangent to its `x`).
//!
//! Error: `r(tau)` is exact when `omega-dot` is constant along a fixed axis (a constant angular
//! velocity in particular), `p(tau)` exact for a constant `ddp`; otherwise the pose is off by
//! the third-order terms, `|p(tau) - p_true| <= |dddp|max tau^3 / 6` and the rotation by about
//! `|d/dt omega-dot| tau^3 / 6` plus the commutator term `|omega x omega-dot| tau^3 / 12`. For a
//! constant twist `xi = 2 dx x^*` (3.13), a screw motion, the rotation is exact and
//! `dddp = omega x (omega x dp)`: `|p(tau) - p_true| <= |omega|^2 |dp| tau^3 / 6`. The
//! velocity is first order (off by `|dddp| tau^2 / 2`).

use dq::{DualQuat, POSE_TOLERANCE, Quat, UnitDualQuat, UnitQuat};

use super::PoseTrajectory;

impl PoseTrajectory {
    /// This sample advanced by `tau` seconds along its own `dx` and `ddx`, to second order
    /// (the module's formula). `tau <= 0`, `tau` or a part of the sample not finite, or a
    /// result that is not finite or not a pose within [`POSE_TOLERANCE`]: the sample as it is.
    #[must_use]
    pub fn advanced(&self, tau: f64) -> PoseTrajectory {
        if !(tau.is_finite() && tau > 0.0 && self.is_finite()) {
            return *self;
        }
        let r = self.x.rotation().quat();
        let d = self.x.dual_quat().dual;
        let (dr, dd) = (self.dx.primary, self.dx.dual);
        let (ddr, ddd) = (self.ddx.primary, self.ddx.dual);
        let (rc, drc) = (r.conj(), dr.conj());
        // the dual velocity and its derivative (their pure parts: a derivative off the unit
        // sphere has no other)
        let omega = (dr * rc * 2.0).vec3();
        let omega_dot = ((ddr * rc + dr * drc) * 2.0).vec3();
        let p = (d * rc * 2.0).vec3();
        let dp = ((dd * rc + d * drc) * 2.0).vec3();
        let ddp = ((ddd * rc + dd * drc * 2.0 + d * ddr.conj()) * 2.0).vec3();
        let half_tau2 = 0.5 * tau * tau;
        let turn = UnitQuat::exp(&((omega * tau + omega_dot * half_tau2) * 0.5));
        let Ok(r1) = UnitQuat::new_normalize((turn * self.x.rotation()).quat()) else {
            return *self;
        };
        let p1 = p + dp * tau + ddp * half_tau2;
        let omega1 = omega + omega_dot * tau;
        let dp1 = dp + ddp * tau;
        let x1 = UnitDualQuat::from_rotation_translation(&r1, &p1);
        // dx = dr + eps (1/2)(dp r + p dr), dr = (1/2) omega r; ddx by the product rule
        let rq = r1.quat();
        let (wq, pq, vq, aq) = (
            Quat::from_vec3(&omega1),
            Quat::from_vec3(&p1),
            Quat::from_vec3(&dp1),
            Quat::from_vec3(&ddp),
        );
        let dr1 = wq * rq * 0.5;
        let ddr1 = Quat::from_vec3(&omega_dot) * rq * 0.5 + wq * dr1 * 0.5;
        let out = PoseTrajectory {
            x: x1,
            dx: DualQuat::new(dr1, (vq * rq + pq * dr1) * 0.5),
            ddx: DualQuat::new(ddr1, (aq * rq + vq * dr1 * 2.0 + pq * ddr1) * 0.5),
        };
        // a pose out, as strictly as one read off the bus
        match UnitDualQuat::try_new(x1.dual_quat(), POSE_TOLERANCE) {
            Ok(_) if out.is_finite() => out,
            _ => *self,
        }
    }

    /// [`PoseTrajectory::advanced`] by `tau` clamped to `[0, horizon]` (seconds): never
    /// beyond the reference's validity horizon, never backwards. A `tau` or `horizon` that is
    /// not finite advances nothing.
    #[must_use]
    pub fn advanced_within(&self, tau: f64, horizon: f64) -> PoseTrajectory {
        if !(tau.is_finite() && horizon.is_finite()) {
            return *self;
        }
        self.advanced(tau.min(horizon).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dq::{PureDualQuat, Vec3};
    use nalgebra::Unit;

    /// A screw motion (a constant twist): rotation at `w` rad/s about the axis `n` through
    /// `c`, sliding along it at `s` m/s, from `(r0, p0)` at t = 0.
    struct Screw {
        n: Unit<Vec3>,
        w: f64,
        c: Vec3,
        s: f64,
        r0: UnitQuat,
        p0: Vec3,
    }

    impl Screw {
        fn omega(&self) -> Vec3 {
            self.n.into_inner() * self.w
        }

        fn pose(&self, t: f64) -> UnitDualQuat {
            let turn = UnitQuat::from_axis_angle(&self.n, self.w * t);
            let p = self.c + turn.rotate(&(self.p0 - self.c)) + self.n.into_inner() * (self.s * t);
            UnitDualQuat::from_rotation_translation(&(turn * self.r0), &p)
        }

        /// `xi = omega + eps (dp + p x omega)`, the same at every t (docs/math.md, (3.13)).
        fn twist(&self, t: f64) -> DualQuat {
            let x = self.pose(t);
            let p = x.translation();
            let dp = self.omega().cross(&(p - self.c)) + self.n.into_inner() * self.s;
            PureDualQuat::new(self.omega(), dp + p.cross(&self.omega())).dual_quat()
        }

        /// The sample at t: `dx = (1/2) xi x`, `ddx = (1/4) xi^2 x` (xi constant).
        fn sample(&self, t: f64) -> PoseTrajectory {
            let x = self.pose(t);
            let xi = self.twist(t);
            let dx = (xi * x.dual_quat()).scale(0.5);
            PoseTrajectory {
                x,
                dx,
                ddx: (xi * dx).scale(0.5),
            }
        }

        /// `|omega|^2 |omega x (p - c)|`: the norm of `dddp` along the motion (constant).
        fn jerk(&self) -> f64 {
            self.w * self.w * self.omega().cross(&(self.p0 - self.c)).norm()
        }
    }

    fn screw() -> Screw {
        Screw {
            n: Unit::new_normalize(Vec3::new(1.0, 2.0, 2.0)),
            w: 1.2,
            c: Vec3::new(0.3, -0.1, 0.5),
            s: 0.05,
            r0: UnitQuat::from_axis_angle(&Unit::new_normalize(Vec3::new(0.0, 1.0, 1.0)), 2.0),
            p0: Vec3::new(0.55, 0.2, 0.4),
        }
    }

    fn rotation_error(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
        let phi = (a.rotation().inverse() * b.rotation()).angle();
        phi.min(2.0 * core::f64::consts::PI - phi)
    }

    #[test]
    fn a_constant_twist_is_followed_to_the_third_order_error_of_its_translation() {
        let m = screw();
        let t0 = 0.37;
        let s = m.sample(t0);
        // the twist of the sample is the screw's, (3.13)
        let xi = (s.dx * s.x.inverse().dual_quat()).scale(2.0);
        assert!((xi - m.twist(t0)).vec8().norm() < 1e-12);
        for tau in [1e-4, 5e-4, 1e-3, 2e-3, 3e-3, 1e-2] {
            let a = s.advanced(tau);
            let exact = m.pose(t0 + tau);
            // a unit pose, as strictly as one read off the bus
            assert!(UnitDualQuat::try_from_array(&a.x.to_array()).is_ok());
            // the rotation of a constant angular velocity is exact
            let rot = rotation_error(&a.x, &exact);
            assert!(rot < 1e-12, "tau {tau}: rotation off by {rot} rad");
            // the translation: the stated error, |dddp| tau^3 / 6 ...
            let err = (a.x.translation() - exact.translation()).norm();
            let third = m.jerk() * tau.powi(3) / 6.0;
            let bound = m.w * m.w * s_dp(&s).norm() * tau.powi(3) / 6.0;
            assert!(third <= bound * (1.0 + 1e-9));
            eprintln!(
                "tau {tau:e} s: translation off by {err:.3e} m, |dddp| tau^3/6 {third:.3e} m"
            );
            assert!(
                err <= third * 1.01 + 1e-14,
                "tau {tau}: {err} m beyond |dddp| tau^3/6 = {third} m"
            );
            // ... and it is that term (the method is no better than second order), above the
            // rounding
            if tau >= 1e-3 {
                assert!(
                    err >= third * 0.99,
                    "tau {tau}: {err} m, {third} m expected"
                );
            }
            // the velocity: first order, the twist still the screw's within |dddp| tau^2 / 2
            // (plus the translation's error times omega)
            let xi1 = (a.dx * a.x.inverse().dual_quat()).scale(2.0);
            let dxi = (xi1 - m.twist(t0 + tau)).vec8().norm();
            assert!(
                dxi <= m.jerk() * tau * tau / 2.0 * 1.01 + m.w * err + 1e-12,
                "tau {tau}: twist off by {dxi}"
            );
        }
        // not advancing: the sample itself
        assert_eq!(s.advanced(0.0), s);
    }

    fn s_dp(s: &PoseTrajectory) -> Vec3 {
        let r = s.x.rotation().quat();
        ((s.dx.dual * r.conj() + s.x.dual_quat().dual * s.dx.primary.conj()) * 2.0).vec3()
    }

    #[test]
    fn a_constant_acceleration_from_rest_is_followed_exactly() {
        // angular acceleration about a fixed axis and a linear acceleration, from rest
        let n = Unit::new_normalize(Vec3::new(-1.0, 0.5, 3.0));
        let (alpha, a) = (4.0, Vec3::new(0.3, -0.2, 0.9));
        let (r0, p0) = (
            UnitQuat::from_axis_angle(&Unit::new_normalize(Vec3::new(1.0, 0.0, 0.0)), 0.4),
            Vec3::new(0.4, 0.1, 0.6),
        );
        let pose = |t: f64| {
            let turn = UnitQuat::from_axis_angle(&n, 0.5 * alpha * t * t);
            UnitDualQuat::from_rotation_translation(&(turn * r0), &(p0 + a * (0.5 * t * t)))
        };
        // at rest: dx = 0, ddx = (1/2) omega-dot r + eps (1/2)(ddp r) (the product rule)
        let x = pose(0.0);
        let r = x.rotation().quat();
        let ddr = Quat::from_vec3(&(n.into_inner() * alpha)) * r * 0.5;
        let s = PoseTrajectory {
            x,
            dx: DualQuat::ZERO,
            ddx: DualQuat::new(
                ddr,
                (Quat::from_vec3(&a) * r + Quat::from_vec3(&p0) * ddr) * 0.5,
            ),
        };
        for tau in [1e-3, 1e-2, 0.1] {
            let adv = s.advanced(tau);
            let exact = pose(tau);
            assert!(rotation_error(&adv.x, &exact) < 1e-12, "tau {tau}");
            assert!(
                (adv.x.translation() - exact.translation()).norm() < 1e-12,
                "tau {tau}"
            );
        }
    }

    #[test]
    fn it_never_leaves_the_horizon_nor_goes_back() {
        let s = screw().sample(0.1);
        let h = 3e-3;
        assert_eq!(s.advanced_within(0.5, h), s.advanced(h));
        assert_eq!(s.advanced_within(h, h), s.advanced(h));
        assert_eq!(s.advanced_within(1e-3, h), s.advanced(1e-3));
        assert_eq!(s.advanced_within(-1e-3, h), s);
        assert_eq!(s.advanced_within(f64::INFINITY, h), s);
        assert_eq!(s.advanced_within(1e-3, f64::NAN), s);
        assert_eq!(s.advanced(f64::NAN), s);
        assert_eq!(s.advanced(-1.0), s);
        // how far the horizon lets it go: |xi| h at most, to first order
        let moved = (s.advanced_within(10.0, h).x.translation() - s.x.translation()).norm();
        assert!(moved <= 1.01 * s_dp(&s).norm() * h, "{moved}");
    }

    #[test]
    fn whatever_comes_in_a_pose_comes_out() {
        let x = screw().pose(0.2);
        for (dx, ddx) in [
            // a derivative off the unit sphere (not tangent), and huge ones
            (
                DualQuat::from_array(&[3.0, -1.0, 2.0, 0.5, 7.0, -3.0, 1.0, 9.0]),
                DualQuat::ZERO,
            ),
            (
                DualQuat::from_array(&[0.0, 1e6, -1e6, 3e5, 0.0, 1e7, 2e6, -5e6]),
                DualQuat::from_array(&[1e9, 1e9, -1e9, 0.0, 1e10, 0.0, 3e9, 1e9]),
            ),
        ] {
            let s = PoseTrajectory { x, dx, ddx };
            for tau in [1e-3, 0.01, 1.0] {
                let a = s.advanced(tau);
                assert!(UnitDualQuat::try_from_array(&a.x.to_array()).is_ok());
                assert!(a.dx.is_finite() && a.ddx.is_finite());
            }
        }
        // not finite in: as it is
        let s = PoseTrajectory {
            x,
            dx: DualQuat::from_array(&[f64::NAN; 8]),
            ddx: DualQuat::ZERO,
        };
        let a = s.advanced(1e-3);
        assert_eq!(a.x, s.x);
        assert!(a.dx.to_array().iter().all(|v| v.is_nan()));
    }
}
