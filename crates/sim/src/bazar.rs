//! The two-arm BAZAR: a holonomic base driven by velocity `[vx, vy, wz]` (in the base's own
//! frame, as the MPO-700's controller takes it) within its speed limits, and two
//! position-actuated LWR4+ arms (E10).

use model::BimanualMobile;

use crate::arm::{PositionArm, PositionArmParams, SimStepError};

/// The simulated BAZAR; `q_wb = [x, y, phi, q_right, q_left]`.
#[derive(Clone, Debug)]
pub struct Bazar {
    base: [f64; 3],
    base_velocity: [f64; 3],
    limits: [f64; 3],
    right: PositionArm,
    left: PositionArm,
    q_wb: Vec<f64>,
}

impl Bazar {
    /// At `q_wb` (17 values), at rest.
    pub fn new(
        robot: &BimanualMobile,
        params: PositionArmParams,
        q_wb: &[f64],
    ) -> Result<Bazar, SimStepError> {
        if q_wb.len() != robot.dof() || !q_wb.iter().all(|v| v.is_finite()) {
            return Err(SimStepError::BadInput);
        }
        let nr = robot.right().dof();
        let l = robot.base_velocity_limits();
        Ok(Bazar {
            base: [q_wb[0], q_wb[1], q_wb[2]],
            base_velocity: [0.0; 3],
            limits: [l[0], l[1], l[2]],
            right: PositionArm::new(robot.right(), params.clone(), &q_wb[3..3 + nr])?,
            left: PositionArm::new(robot.left(), params, &q_wb[3 + nr..])?,
            q_wb: q_wb.to_vec(),
        })
    }

    /// `q_wb`.
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q_wb
    }

    /// The base's velocity of the last step, `[vx, vy, wz]` in the base frame.
    #[must_use]
    pub fn base_velocity(&self) -> [f64; 3] {
        self.base_velocity
    }

    /// Advances by `dt`: the base at `base_velocity` (base frame, clamped to its limits), each
    /// arm toward its commanded positions.
    pub fn step(
        &mut self,
        base_velocity: &[f64; 3],
        q_right: &[f64],
        q_left: &[f64],
        dt: f64,
    ) -> Result<(), SimStepError> {
        if !(base_velocity.iter().all(|v| v.is_finite()) && dt.is_finite() && dt > 0.0) {
            return Err(SimStepError::BadInput);
        }
        // both arms or neither
        let (r0, l0) = (self.right.clone(), self.left.clone());
        if let Err(e) = self
            .right
            .step(q_right, dt)
            .and_then(|()| self.left.step(q_left, dt))
        {
            self.right = r0;
            self.left = l0;
            return Err(e);
        }
        let v: [f64; 3] =
            core::array::from_fn(|k| base_velocity[k].clamp(-self.limits[k], self.limits[k]));
        let (s, c) = self.base[2].sin_cos();
        self.base[0] += dt * (c * v[0] - s * v[1]);
        self.base[1] += dt * (s * v[0] + c * v[1]);
        self.base[2] += dt * v[2];
        self.base_velocity = v;
        let nr = self.right.q().len();
        self.q_wb[..3].copy_from_slice(&self.base);
        self.q_wb[3..3 + nr].copy_from_slice(self.right.q());
        self.q_wb[3 + nr..].copy_from_slice(self.left.q());
        Ok(())
    }
}
