//! Task-space dynamic controllers (section 4.3.2) on the DQ pose error `x_e = x - x_d`
//! (vec8), with the joint-space gains mapped to the task space (section 5.4.1), and the joint
//! filter of section 5.3.
//!
//! The gains are the equivalent joint-space ones `K_q` (diagonal, one per joint), mapped every
//! step: `K = J K_q J^+` for the laws that use the pseudo-inverse, TIDFL (4.57)-(4.59) and TPID
//! (4.60) (the text prints (5.3) as `J^+ K_q J`, whose sizes do not compose; `J K_q J^+` is the
//! 8 x 8 map with `J^+ K = (J^+ J) K_q J^+`), and `K = J^+T K_q J^+` (5.4) for TAC (4.61), which
//! uses the transpose.

use model::dynamics::{gravity, inverse_dynamics};
use model::kinematics::pose_jacobian_derivative;
use model::{ChainData, MotorInertia, SerialChain};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::admittance::PoseTrajectory;
use crate::dynamic::{DynamicStepError, JointGains};
use crate::linalg::Pinv;
use crate::params::ParamError;

/// The parameters common to the task-space laws.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskGains {
    /// The equivalent joint-space gains `K_Pq`, `K_Dq`, `K_Iq` (E5: 25, 10, 10); their
    /// `integral_limit` is not used: the task-space integral has its own limits.
    pub joint: JointGains,
    /// Limits of the integral of `vec8 x_e`, one per coefficient (E5: 1 for the rotation part,
    /// 0.06 for the translation part).
    pub integral_limits: [f64; 8],
}

impl TaskGains {
    fn validate(&self, n: usize) -> Result<(), ParamError> {
        self.joint.validate(n)?;
        for &l in &self.integral_limits {
            crate::params::positive(l)?;
        }
        Ok(())
    }
}

/// Which task-space law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskLaw {
    /// TIDFL: `tau = M a_q + C qd + g`, `a_q = J^+ (a_x - dJ qd)` (4.57)-(4.59).
    Tidfl,
    /// TPID: `tau = J^+ a_x + g` (4.60).
    Tpid,
}

/// TIDFL or TPID.
#[derive(Clone, Debug)]
pub struct TaskSpaceController {
    law: TaskLaw,
    gains: TaskGains,
    data: ChainData,
    pinv: Pinv,
    integral: [f64; 8],
    tau: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
}

/// `out = (J^+ J) K_q J^+ v` for an 8-vector `v`, given `J` factorized in `pinv`.
fn mapped(
    pinv: &mut Pinv,
    j: &DMatrix<f64>,
    kq: &[f64],
    v: &[f64; 8],
    tmp: &mut [f64],
    out: &mut [f64],
) {
    pinv.solve(v, tmp);
    for (t, k) in tmp.iter_mut().zip(kq) {
        *t *= k;
    }
    let mut jv = [0.0; 8];
    for (r, o) in jv.iter_mut().enumerate() {
        *o = (0..j.ncols()).map(|c| j[(r, c)] * tmp[c]).sum();
    }
    pinv.solve(&jv, out);
}

fn inputs_ok(
    q: &[f64],
    qd: &[f64],
    reference: &PoseTrajectory,
    dt: f64,
) -> Result<(), DynamicStepError> {
    if q.iter().chain(qd).all(|v| v.is_finite())
        && reference.x.is_finite()
        && reference.dx.is_finite()
        && reference.ddx.is_finite()
        && dt.is_finite()
        && dt > 0.0
    {
        Ok(())
    } else {
        Err(DynamicStepError::BadInput)
    }
}

/// `int vec8 x_e` advanced by `dt`, each coefficient clamped (anti-windup).
/// The pose error `x_e = vec8(x - x_d)` and its rate `dx_e = J qd - vec8(dx_d)`, both in
/// `vec8` coordinates, as the task-space laws (4.57)-(4.62) use them.
fn pose_errors(data: &ChainData, qd: &[f64], reference: &PoseTrajectory) -> ([f64; 8], [f64; 8]) {
    let j = data.jacobian();
    let (x, xd, dxd) = (
        data.end_effector().vec8(),
        reference.x.vec8(),
        reference.dx.vec8(),
    );
    let (mut x_e, mut dx_e) = ([0.0; 8], [0.0; 8]);
    for r in 0..8 {
        let mut v = 0.0;
        for (c, qd_c) in qd.iter().enumerate() {
            v += j[(r, c)] * qd_c;
        }
        x_e[r] = x[r] - xd[r];
        dx_e[r] = v - dxd[r];
    }
    (x_e, dx_e)
}

fn advanced_integral(integral: &[f64; 8], x_e: &[f64; 8], limits: &[f64; 8], dt: f64) -> [f64; 8] {
    let mut out = *integral;
    for r in 0..8 {
        out[r] = (out[r] + dt * x_e[r]).clamp(-limits[r], limits[r]);
    }
    out
}

impl TaskSpaceController {
    /// The controller for `chain`.
    pub fn new(law: TaskLaw, gains: TaskGains, chain: &SerialChain) -> Result<Self, ParamError> {
        let n = chain.dof();
        gains.validate(n)?;
        Ok(TaskSpaceController {
            law,
            gains,
            data: ChainData::new(chain),
            pinv: Pinv::new(8, n, 1e-9),
            integral: [0.0; 8],
            tau: vec![0.0; n],
            work: vec![0.0; n],
            work2: vec![0.0; n],
        })
    }

    /// Which law, TIDFL or TPID.
    #[must_use]
    pub fn law(&self) -> TaskLaw {
        self.law
    }

    /// Back to the state it was built in: the integral of `vec8 x_e` at zero.
    pub fn reset(&mut self) {
        self.integral = [0.0; 8];
    }

    /// The joint torques at `(q, qd)` tracking the pose trajectory.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &PoseTrajectory,
        dt: f64,
    ) -> Result<&[f64], DynamicStepError> {
        let n = chain.dof();
        inputs_ok(q, qd, reference, dt)?;
        pose_jacobian_derivative(chain, &mut self.data, q, qd)?;
        let (x_e, dx_e) = pose_errors(&self.data, qd, reference);
        let (j, jd) = (self.data.jacobian(), self.data.jacobian_dot());
        let ddxd = reference.ddx.vec8();
        let mut feed = [0.0; 8];
        for r in 0..8 {
            let mut a = 0.0;
            for c in 0..n {
                a += jd[(r, c)] * qd[c];
            }
            // TIDFL linearizes with dJ qd (4.58); TPID has no such term (4.60)
            feed[r] = match self.law {
                TaskLaw::Tidfl => ddxd[r] - a,
                TaskLaw::Tpid => ddxd[r],
            };
        }
        let integral = advanced_integral(&self.integral, &x_e, &self.gains.integral_limits, dt);
        self.pinv.factor(j);
        // J^+ a_x = J^+ feed - (J^+ J)(K_Dq J^+ dx_e + K_Pq J^+ x_e + K_Iq J^+ int x_e), (5.3)
        self.pinv.solve(&feed, &mut self.tau);
        let g = &self.gains.joint;
        for (gains, v) in [(&g.kd, &dx_e), (&g.kp, &x_e), (&g.ki, &integral)] {
            mapped(&mut self.pinv, j, gains, v, &mut self.work, &mut self.work2);
            for i in 0..n {
                self.tau[i] -= self.work2[i];
            }
        }
        match self.law {
            TaskLaw::Tidfl => {
                self.work.copy_from_slice(&self.tau);
                let t = inverse_dynamics(
                    chain,
                    &mut self.data,
                    q,
                    qd,
                    &self.work,
                    MotorInertia::Exclude,
                )?;
                self.tau.copy_from_slice(t.as_slice());
            }
            TaskLaw::Tpid => {
                let gq = gravity(chain, &mut self.data, q)?;
                for i in 0..n {
                    self.tau[i] += gq[i];
                }
            }
        }
        if !self.tau.iter().all(|v| v.is_finite()) {
            return Err(DynamicStepError::Singular);
        }
        self.integral = integral;
        Ok(&self.tau)
    }
}

/// TAC, the task-space adaptive controller (4.61): `tau = J^T a_x + v(q, qd, qd_r, qdd_r) +
/// Y a_hat`, with `a_x` of (4.59) mapped by (5.4), `qd_r = J^+ vec8 dx_r`, `qdd_r = J^+ (vec8
/// ddx_r - dJ qd_r)`, `dx_r = dx_d - alpha x_e`, `ddx_r = ddx_d - alpha dx_e`, and the adaptation
/// of the joint-space law (4.51) or (4.56), chosen by `adaptive.kind`.
#[derive(Clone, Debug)]
pub struct TaskAdaptive {
    gains: TaskGains,
    adaptive: crate::dynamic::Adaptive,
    alpha: f64,
    data: ChainData,
    pinv: Pinv,
    integral: [f64; 8],
    work: Vec<f64>,
    work2: Vec<f64>,
}

impl TaskAdaptive {
    /// The controller for `chain`; `adaptive.gains` are not used (the task gains are).
    pub fn new(
        gains: TaskGains,
        adaptive: crate::dynamic::AdaptiveParams,
        chain: &SerialChain,
    ) -> Result<Self, ParamError> {
        let n = chain.dof();
        gains.validate(n)?;
        let alpha = adaptive.alpha;
        Ok(TaskAdaptive {
            adaptive: crate::dynamic::Adaptive::new(adaptive, chain)?,
            gains,
            alpha,
            data: ChainData::new(chain),
            pinv: Pinv::new(8, n, 1e-9),
            integral: [0.0; 8],
            work: vec![0.0; n],
            work2: vec![0.0; n],
        })
    }

    /// The adaptive part (its estimates, bounds).
    #[must_use]
    pub fn adaptive(&self) -> &crate::dynamic::Adaptive {
        &self.adaptive
    }

    /// Back to the state it was built in: the integral of `vec8 x_e` at zero and the
    /// estimates at their initial values.
    pub fn reset(&mut self) {
        self.integral = [0.0; 8];
        self.adaptive.reset();
    }

    /// The joint torques at `(q, qd)` tracking the pose trajectory, then the adaptation step.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &PoseTrajectory,
        dt: f64,
    ) -> Result<&[f64], DynamicStepError> {
        let n = chain.dof();
        inputs_ok(q, qd, reference, dt)?;
        pose_jacobian_derivative(chain, &mut self.data, q, qd)?;
        let (x_e, dx_e) = pose_errors(&self.data, qd, reference);
        let (j, jd) = (self.data.jacobian(), self.data.jacobian_dot());
        let (dxd, ddxd) = (reference.dx.vec8(), reference.ddx.vec8());
        let mut dx_r = [0.0; 8];
        for r in 0..8 {
            dx_r[r] = dxd[r] - self.alpha * x_e[r];
        }
        let integral = advanced_integral(&self.integral, &x_e, &self.gains.integral_limits, dt);
        self.pinv.factor(j);
        // qd_r = J^+ dx_r, qdd_r = J^+ (ddx_r - dJ qd_r)
        self.pinv.solve(&dx_r, &mut self.work);
        let mut ddx_r = [0.0; 8];
        for r in 0..8 {
            let jdq: f64 = (0..n).map(|c| jd[(r, c)] * self.work[c]).sum();
            ddx_r[r] = ddxd[r] - self.alpha * dx_e[r] - jdq;
        }
        self.pinv.solve(&ddx_r, &mut self.work2);
        {
            let (qd_r, qdd_r) = self.adaptive.references_mut();
            qd_r.copy_from_slice(&self.work);
            qdd_r.copy_from_slice(&self.work2);
        }
        // J^T a_x = J^T ddx_d - (J^+ J)(K_Dq J^+ dx_e + K_Pq J^+ x_e + K_Iq J^+ int x_e) (5.4),
        // (J^+ J)^T = J^+ J being an orthogonal projector
        {
            let tau = self.adaptive.torque_mut();
            for (c, t) in tau.iter_mut().enumerate() {
                *t = (0..8).map(|r| j[(r, c)] * ddxd[r]).sum();
            }
        }
        let g = &self.gains.joint;
        for (gains, v) in [(&g.kd, &dx_e), (&g.kp, &x_e), (&g.ki, &integral)] {
            mapped(&mut self.pinv, j, gains, v, &mut self.work, &mut self.work2);
            let tau = self.adaptive.torque_mut();
            for (t, w) in tau.iter_mut().zip(&self.work2) {
                *t -= w;
            }
        }
        self.adaptive.model_and_adaptation(chain, q, qd, dt)?;
        self.integral = integral;
        Ok(self.adaptive.torque())
    }
}
