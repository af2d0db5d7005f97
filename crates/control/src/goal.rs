//! The desired trajectory `(x_d, dx_d, ddx_d)` the admittance bends: a pose held at rest, a
//! trajectory sample given by a client, or a move to a target pose over a duration.
//!
//! A move from `x_0` to `x_g` follows the geometric power (Definition 3.1) `x_d = x_0 a(s)`,
//! `a(s) = exp(s y)`, `y = log(x_0^* x_g)`, with the minimum-jerk timing `s(tau) = 10 tau^3 -
//! 15 tau^4 + 6 tau^5`, `tau = t / T`, which starts and ends at rest. Its derivatives are exact:
//! `vec8 da = Q8(a) y s'` and `vec8 dda = Q8(a) y s'' + Q8-dot(a, y s') y s'` (3.14), (3.19).

use dq::differential::{q8, q8_dot};
use dq::{DualQuat, UnitDualQuat};

use crate::admittance::PoseTrajectory;

/// The goal in effect.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// A sample given as is (held until the next one).
    Sample(PoseTrajectory),
    /// A move from `from` along `y = log(from^* to)` over `duration` seconds, started at
    /// `start` (the goal's own clock).
    Move {
        from: UnitDualQuat,
        to: UnitDualQuat,
        duration: f64,
        start: f64,
    },
}

/// Why a goal was refused; the goal in effect stays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalError {
    /// A value is not finite.
    NotFinite,
    /// The pose is not a unit DQ.
    NotUnit,
    /// The duration is not positive (or not finite).
    BadDuration,
    /// The pose is outside the workspace box along `axis` (0, 1, 2 = x, y, z).
    OutsideWorkspace {
        /// The axis.
        axis: usize,
        /// The coordinate (m).
        value: f64,
    },
    /// A trajectory sample moves faster than the limit (m/s or rad/s).
    TooFast {
        /// Its speed.
        speed: f64,
        /// The limit.
        limit: f64,
    },
}

/// What a goal may ask for (the supervisor's workspace box and end-effector speeds): a target
/// outside the box is refused; a move too fast for the speeds is slowed down to them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalLimits {
    /// `(min, max)` per axis of the position (m).
    pub workspace: [(f64, f64); 3],
    /// The largest linear speed (m/s).
    pub linear_speed: f64,
    /// The largest angular speed (rad/s).
    pub angular_speed: f64,
}

impl GoalLimits {
    fn check_inside(&self, x: &UnitDualQuat) -> Result<(), GoalError> {
        let p = x.translation();
        for (axis, &(lo, hi)) in self.workspace.iter().enumerate() {
            if !(p[axis] >= lo && p[axis] <= hi) {
                return Err(GoalError::OutsideWorkspace {
                    axis,
                    value: p[axis],
                });
            }
        }
        Ok(())
    }
}

/// `to`, or `-to` (the same pose) when that is nearer `from`: the representative on the side
/// of `from`, so that a move along `log(from^* to)` takes the short way.
fn short_way(from: &UnitDualQuat, to: UnitDualQuat) -> UnitDualQuat {
    if (from.vec8() - to.vec8()).norm() > (from.vec8() + to.vec8()).norm() {
        UnitDualQuat::new_unchecked(to.dual_quat().scale(-1.0))
    } else {
        to
    }
}

/// The minimum-jerk timing's peak of `ds/dt` is `1.875 / T`.
const MIN_JERK_PEAK: f64 = 1.875;

impl core::fmt::Display for GoalError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GoalError::NotFinite => write!(f, "goal refused: a value is not finite"),
            GoalError::NotUnit => write!(f, "goal refused: the pose is not a unit dual quaternion"),
            GoalError::BadDuration => write!(f, "goal refused: the duration must be > 0 s"),
            GoalError::OutsideWorkspace { axis, value } => write!(
                f,
                "goal refused: {} = {value:.3} m is outside the workspace box",
                ["x", "y", "z"].get(*axis).unwrap_or(&"?")
            ),
            GoalError::TooFast { speed, limit } => write!(
                f,
                "goal refused: the sample moves at {speed:.3}, beyond the limit {limit:.3}"
            ),
        }
    }
}

impl std::error::Error for GoalError {}

/// The desired trajectory, advanced by `dt` each cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalTrajectory {
    kind: Kind,
    t: f64,
}

/// Minimum-jerk timing `(s, s', s'')` at `t` of a move of `duration`.
fn timing(t: f64, duration: f64) -> (f64, f64, f64) {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if t >= duration {
        return (1.0, 0.0, 0.0);
    }
    let u = t / duration;
    let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
    let ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration;
    let dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u * u) / (duration * duration);
    (s, ds, dds)
}

fn unit(x: &DualQuat) -> Result<UnitDualQuat, GoalError> {
    if !x.is_finite() {
        return Err(GoalError::NotFinite);
    }
    UnitDualQuat::try_new(*x, 1e-6).map_err(|_| GoalError::NotUnit)
}

impl GoalTrajectory {
    /// Holds `x` at rest.
    #[must_use]
    pub fn hold(x: UnitDualQuat) -> GoalTrajectory {
        GoalTrajectory {
            kind: Kind::Sample(PoseTrajectory::at_rest(x)),
            t: 0.0,
        }
    }

    /// The desired trajectory now.
    #[must_use]
    pub fn sample(&self) -> PoseTrajectory {
        match self.kind {
            Kind::Sample(p) => p,
            Kind::Move {
                from,
                to,
                duration,
                start,
            } => {
                let y = (from.inverse() * to).log();
                let yv = y.vec6();
                let (s, ds, dds) = timing(self.t - start, duration);
                let a = UnitDualQuat::exp(&y.scale(s));
                let q = q8(&a);
                let da = q * (yv * ds);
                let dda = q * (yv * dds) + q8_dot(&a, &(yv * ds)) * (yv * ds);
                let (da, dda) = (DualQuat::from_vec8(&da), DualQuat::from_vec8(&dda));
                let f = from.dual_quat();
                PoseTrajectory {
                    x: from * a,
                    dx: f * da,
                    ddx: f * dda,
                }
            }
        }
    }

    /// Advances the goal's clock by `dt`.
    pub fn advance(&mut self, dt: f64) {
        if dt.is_finite() && dt > 0.0 {
            self.t += dt;
        }
    }

    /// Replaces the goal by a trajectory sample `(x, dx, ddx)` (validated first).
    pub fn set_sample(
        &mut self,
        x: &DualQuat,
        dx: &DualQuat,
        ddx: &DualQuat,
    ) -> Result<(), GoalError> {
        let x = unit(x)?;
        if !(dx.is_finite() && ddx.is_finite()) {
            return Err(GoalError::NotFinite);
        }
        self.kind = Kind::Sample(PoseTrajectory {
            x,
            dx: *dx,
            ddx: *ddx,
        });
        Ok(())
    }

    /// Replaces the goal by a move from the desired pose now to `target` over `duration` s.
    pub fn move_to(&mut self, target: &DualQuat, duration: f64) -> Result<(), GoalError> {
        let to = unit(target)?;
        if !(duration.is_finite() && duration > 0.0) {
            return Err(GoalError::BadDuration);
        }
        // a move starts from the desired pose now, at rest (the minimum-jerk timing starts at
        // rest; clients send targets when the goal is at rest, or trajectory samples)
        let now = self.sample();
        let to = short_way(&now.x, to);
        self.kind = Kind::Move {
            from: now.x,
            to,
            duration,
            start: self.t,
        };
        Ok(())
    }

    /// [`GoalTrajectory::move_to`] within `limits`: a target outside the workspace is refused;
    /// a duration too short for the end-effector's speed limits is lengthened to the shortest
    /// that keeps them along the whole path (the peak of `|dp/ds|` and of the angle's rate,
    /// sampled along the geometric power, times the minimum-jerk peak `1.875 / T`). Returns the
    /// duration used.
    pub fn move_to_within(
        &mut self,
        target: &DualQuat,
        duration: f64,
        limits: &GoalLimits,
    ) -> Result<f64, GoalError> {
        let to = unit(target)?;
        if !(duration.is_finite() && duration > 0.0) {
            return Err(GoalError::BadDuration);
        }
        limits.check_inside(&to)?;
        let from = self.sample().x;
        // the path move_to takes: the short way
        let to = short_way(&from, to);
        let y = (from.inverse() * to).log();
        // the path's largest |dp/ds| (m) and rotation rate (rad), by central differences
        let n = 64;
        let mut dp_ds: f64 = 0.0;
        let pose = |s: f64| from * UnitDualQuat::exp(&y.scale(s));
        let mut prev = pose(0.0);
        for k in 1..=n {
            let next = pose(f64::from(k) / f64::from(n));
            dp_ds = dp_ds.max((next.translation() - prev.translation()).norm() * f64::from(n));
            prev = next;
        }
        // the rotation angle grows linearly along the geometric power
        let angle = 2.0 * y.primary.norm();
        let needed =
            MIN_JERK_PEAK * (dp_ds / limits.linear_speed).max(angle / limits.angular_speed) * 1.01;
        let used = duration.max(needed);
        self.move_to(target, used)?;
        Ok(used)
    }

    /// [`GoalTrajectory::set_sample`] within `limits`: refused outside the workspace or when
    /// the sample's own velocity passes the speed limits.
    pub fn set_sample_within(
        &mut self,
        x: &DualQuat,
        dx: &DualQuat,
        ddx: &DualQuat,
        limits: &GoalLimits,
    ) -> Result<(), GoalError> {
        let u = unit(x)?;
        limits.check_inside(&u)?;
        if !(dx.is_finite() && ddx.is_finite()) {
            return Err(GoalError::NotFinite);
        }
        // the body twist of the sample: xi = 2 x^* dx (angular part, linear part)
        let twist = dq::differential::body_twist(&u, dx);
        let w = twist.fixed_rows::<3>(0).norm();
        let v = twist.fixed_rows::<3>(3).norm();
        if v > limits.linear_speed * 1.0001 {
            return Err(GoalError::TooFast {
                speed: v,
                limit: limits.linear_speed,
            });
        }
        if w > limits.angular_speed * 1.0001 {
            return Err(GoalError::TooFast {
                speed: w,
                limit: limits.angular_speed,
            });
        }
        self.set_sample(x, dx, ddx)
    }
}
