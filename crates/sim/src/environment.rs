//! Contact environments: the wrench the world applies at the end-effector, in the reference
//! frame, acting at the end-effector point (vec6 `[f; m]`), from the end-effector's pose and
//! twist and the time.

use dq::{PureDualQuat, UnitDualQuat, Vec3};

/// A wrench source.
#[derive(Clone, Debug, PartialEq)]
pub enum Environment {
    /// Nothing touches the arm.
    Free,
    /// An object of `mass` (kg) carried at the end-effector from `placed` to `removed` (s):
    /// its weight `mass * gravity` acts at the end-effector point (E5: 0.44 kg, E11: 0.74 kg).
    CarriedMass {
        /// kg, positive.
        mass: f64,
        /// Gravity in the reference frame (m/s^2).
        gravity: Vec3,
        /// When it is placed (s).
        placed: f64,
        /// When it is removed (s).
        removed: f64,
    },
    /// A plane through `point` with unit outward `normal`: when the end-effector point is
    /// behind it by `d > 0`, it pushes back along the normal with `stiffness d - damping
    /// v_n` (never pulling).
    Wall {
        /// A point of the plane.
        point: Vec3,
        /// The unit outward normal.
        normal: Vec3,
        /// N/m.
        stiffness: f64,
        /// N s/m.
        damping: f64,
    },
    /// A scripted push, like a person pushing: force and moment (reference frame) versus time,
    /// linearly interpolated between the rows `(t, [f; m])`, zero before the first row and after
    /// the last.
    Push(Vec<(f64, [f64; 6])>),
    /// The sum of several.
    Sum(Vec<Environment>),
}

impl Environment {
    /// The wrench at time `t` on an end-effector at `x_eff` moving with the linear velocity
    /// `v_eff` (reference frame).
    #[must_use]
    pub fn wrench(&self, t: f64, x_eff: &UnitDualQuat, v_eff: &Vec3) -> PureDualQuat {
        match self {
            Environment::Free => PureDualQuat::ZERO,
            Environment::CarriedMass {
                mass,
                gravity,
                placed,
                removed,
            } => {
                if t >= *placed && t < *removed {
                    PureDualQuat::new(gravity * *mass, Vec3::zeros())
                } else {
                    PureDualQuat::ZERO
                }
            }
            Environment::Wall {
                point,
                normal,
                stiffness,
                damping,
            } => {
                let depth = -(x_eff.translation() - point).dot(normal);
                if depth <= 0.0 {
                    return PureDualQuat::ZERO;
                }
                let push = (stiffness * depth - damping * v_eff.dot(normal)).max(0.0);
                PureDualQuat::new(normal * push, Vec3::zeros())
            }
            Environment::Push(rows) => {
                let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
                    return PureDualQuat::ZERO;
                };
                if t < first.0 || t > last.0 {
                    return PureDualQuat::ZERO;
                }
                let i = rows.partition_point(|(ti, _)| *ti <= t);
                let w = if i == 0 || i == rows.len() {
                    last.1
                } else {
                    let (t0, w0) = rows[i - 1];
                    let (t1, w1) = rows[i];
                    let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                    core::array::from_fn(|k| w0[k] + (w1[k] - w0[k]) * s)
                };
                PureDualQuat::new(Vec3::new(w[0], w[1], w[2]), Vec3::new(w[3], w[4], w[5]))
            }
            Environment::Sum(parts) => parts
                .iter()
                .map(|p| p.wrench(t, x_eff, v_eff))
                .fold(PureDualQuat::ZERO, |a, b| a + b),
        }
    }
}
