//! Kinematic inner loops (section 4.2): joint velocities (first order) or accelerations
//! (second order) that make the pose error `x_e = x^* x_d` decay, for position- or
//! velocity-actuated arms (the LWR4+ under FRI joint-position command integrates them).
//!
//! With `N = H-8(x_d) C8 J(q)` (4.34), the error's derivative is `vec8 dx_e = N qd + H+8(x^*)
//! vec8 dx_d` (4.32), and `vec8 dx_e = Q8(x_e) vec6 dy_e` (3.14), `y_e = log x_e`. With the
//! unwinding switch (Remark 4.7) `y_e` is the log of `a = s x_e`, `s = +-1` chosen by (4.24),
//! and `Q8(a)`, `dy_a` belong to `a`: every `Q8` term is multiplied by `s`.

use core::fmt;

use dq::differential::{log_rate, q8, q8_dot};
use dq::matrices::c8;
use dq::unwinding::{Sheet, switched_argument};
use dq::{DualQuat, UnitDualQuat, Vec6, Vec8};
use model::kinematics::{pose_jacobian, pose_jacobian_derivative};
use model::{ChainData, SerialChain, SizeError};
use nalgebra::{DMatrix, SMatrix};
use serde::{Deserialize, Serialize};

use crate::admittance::PoseTrajectory;
use crate::linalg::Pinv;
use crate::params::{ParamError, Spd6, positive};

fn default_true() -> bool {
    true
}

fn default_rank_tolerance() -> f64 {
    1e-9
}

/// Why a kinematic step was refused; the controller's output is not updated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KinematicStepError {
    /// `q` or `qd` has the wrong length.
    Size(SizeError),
    /// An input is not finite.
    BadInput,
    /// The law produced a non-finite value.
    Singular,
}

impl From<SizeError> for KinematicStepError {
    fn from(e: SizeError) -> Self {
        KinematicStepError::Size(e)
    }
}

impl fmt::Display for KinematicStepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KinematicStepError::Size(e) => e.fmt(f),
            KinematicStepError::BadInput => {
                write!(f, "an input of the kinematic step is not finite")
            }
            KinematicStepError::Singular => {
                write!(f, "the kinematic law produced a non-finite value")
            }
        }
    }
}

impl std::error::Error for KinematicStepError {}

/// Parameters of the first-order law (4.33)-(4.34).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FirstOrderParams {
    /// `K_P` (1/s).
    pub gain: Spd6,
    /// The unwinding switch on the pose error (Remark 4.7); on by default.
    #[serde(default = "default_true")]
    pub unwinding_switch: bool,
    /// Singular values of `N` below this fraction of the largest are treated as zero.
    #[serde(default = "default_rank_tolerance")]
    pub rank_tolerance: f64,
}

/// Parameters of the second-order law (4.35)-(4.37).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecondOrderParams {
    /// `K_P` (1/s^2).
    pub gain_p: Spd6,
    /// `K_D` (1/s).
    pub gain_d: Spd6,
    /// `k_dis >= 0` of the dissipative term (4.37) (1/s); 0 turns it off.
    pub dissipation: f64,
    /// The unwinding switch on the pose error (Remark 4.7); on by default.
    #[serde(default = "default_true")]
    pub unwinding_switch: bool,
    /// Singular values of `N` below this fraction of the largest are treated as zero.
    #[serde(default = "default_rank_tolerance")]
    pub rank_tolerance: f64,
}

impl SecondOrderParams {
    /// Checks the scalars (the matrices are valid by type).
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.dissipation.is_finite() && self.dissipation >= 0.0) {
            return Err(ParamError::OutOfRange {
                value: self.dissipation,
                must_be: "a finite number >= 0 (dissipation)",
            });
        }
        positive(self.rank_tolerance).map(|_| ())
    }
}

/// `(a, s)`: the error's representative and sign.
fn error_argument(x_e: &UnitDualQuat, switch: bool) -> (UnitDualQuat, f64) {
    if switch {
        let (a, sheet) = switched_argument(x_e);
        (a, if sheet == Sheet::Negative { -1.0 } else { 1.0 })
    } else {
        (*x_e, 1.0)
    }
}

/// The 6 x 8 map `L(x_e)`: `vec8 dx_e -> vec6 xi`, `xi = 2 dx_e x_e^*`, the twist of the error.
/// Both sides of `N qd = b` are derivatives of `x_e`, tangent to the unit DQs at `x_e`, where
/// `L` is injective: `L N qd = L b` has the same solutions, and its 6 x n matrix is cheaper to
/// pseudo-invert than the 8 x n `N` (whose rank is at most 6 anyway).
fn twist_map(x_e: &UnitDualQuat) -> SMatrix<f64, 6, 8> {
    let h = x_e.conj().hamilton_minus() * 2.0;
    let mut l = SMatrix::<f64, 6, 8>::zeros();
    for (k, row) in [1usize, 2, 3, 5, 6, 7].into_iter().enumerate() {
        l.set_row(k, &h.row(row));
    }
    l
}

/// `L H-8(x_d) C8 J` into rows `row0..row0 + 6` of `out`: the error twist's Jacobian, `L N`
/// with `N = H-8(x_d) C8 J` (4.34).
fn reduced_modified_jacobian(
    l: &SMatrix<f64, 6, 8>,
    x_d: &UnitDualQuat,
    j: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
    row0: usize,
) {
    let m = l * x_d.hamilton_minus() * c8();
    for c in 0..j.ncols() {
        for r in 0..6 {
            let mut s = 0.0;
            for k in 0..8 {
                s += m[(r, k)] * j[(k, c)];
            }
            out[(row0 + r, c)] = s;
        }
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn reference_ok(r: &PoseTrajectory) -> bool {
    r.x.is_finite() && r.dx.is_finite() && r.ddx.is_finite()
}

fn dq_of(v: &Vec8) -> DualQuat {
    DualQuat::from_vec8(v)
}

/// The first-order kinematic controller: `qd = N^+ (Q8(x_e) v_y + z_1)` (4.34), `v_y = -K_P
/// vec6 y_e` (4.33), `z_1 = -H+8(x^*) vec8 dx_d`.
#[derive(Clone, Debug)]
pub struct FirstOrderKinematic {
    params: FirstOrderParams,
    data: ChainData,
    n: DMatrix<f64>,
    pinv: Pinv,
    out: Vec<f64>,
    error: Vec6,
}

impl FirstOrderKinematic {
    /// The controller for `chain`.
    pub fn new(params: FirstOrderParams, chain: &SerialChain) -> Result<Self, ParamError> {
        positive(params.rank_tolerance)?;
        let n = chain.dof();
        Ok(FirstOrderKinematic {
            params,
            data: ChainData::new(chain),
            n: DMatrix::zeros(6, n),
            pinv: Pinv::new(6, n, params.rank_tolerance),
            out: vec![0.0; n],
            error: Vec6::zeros(),
        })
    }

    /// `vec6 y_e` of the last step (switched if the switch is on).
    #[must_use]
    pub fn error(&self) -> &Vec6 {
        &self.error
    }

    /// The joint velocities `qd` that track `reference` from `q`. `dt` is not needed by the law
    /// (it returns a rate); it is taken for the common step signature.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        reference: &PoseTrajectory,
        _dt: f64,
    ) -> Result<&[f64], KinematicStepError> {
        if !(finite(q) && reference_ok(reference)) {
            return Err(KinematicStepError::BadInput);
        }
        pose_jacobian(chain, &mut self.data, q)?;
        let x = *self.data.end_effector();
        let x_e = x.inverse() * reference.x;
        let (a, s) = error_argument(&x_e, self.params.unwinding_switch);
        let y = a.log().vec6();
        let v_y = -(self.params.gain.matrix() * y);
        let l = twist_map(&x_e);
        reduced_modified_jacobian(&l, &reference.x, self.data.jacobian(), &mut self.n, 0);
        // b = s Q8(a) v_y - vec8(x^* dx_d), as a twist
        let b = l * (q8(&a) * v_y * s - (x.conj() * reference.dx).vec8());
        self.pinv.factor(&self.n);
        self.pinv.solve(b.as_slice(), &mut self.out);
        if !finite(&self.out) {
            return Err(KinematicStepError::Singular);
        }
        self.error = y;
        Ok(&self.out)
    }
}

/// The second-order kinematic controller with the dissipative term: `qdd = N^+ (Q8(x_e) a_y +
/// z_2) + k_dis (1 |dy_e| - qd)` (4.36)-(4.37), `a_y = -K_D vec6 dy_e - K_P vec6 y_e` (4.35,
/// with `vec6` for the text's `vec8`), `z_2 = Q8-dot(x_e) dy_e - Z-dot vec8 x - Z J qd - N-dot
/// qd`, `Z = H-8(dx_d) C8`.
#[derive(Clone, Debug)]
pub struct SecondOrderKinematic {
    params: SecondOrderParams,
    data: ChainData,
    n: DMatrix<f64>,
    pinv: Pinv,
    out: Vec<f64>,
    error: Vec6,
    error_rate: Vec6,
}

impl SecondOrderKinematic {
    /// The controller for `chain`.
    pub fn new(params: SecondOrderParams, chain: &SerialChain) -> Result<Self, ParamError> {
        params.validate()?;
        let n = chain.dof();
        Ok(SecondOrderKinematic {
            params,
            data: ChainData::new(chain),
            n: DMatrix::zeros(6, n),
            pinv: Pinv::new(6, n, params.rank_tolerance),
            out: vec![0.0; n],
            error: Vec6::zeros(),
            error_rate: Vec6::zeros(),
        })
    }

    /// `vec6 y_e` of the last step.
    #[must_use]
    pub fn error(&self) -> &Vec6 {
        &self.error
    }

    /// `vec6 dy_e` of the last step.
    #[must_use]
    pub fn error_rate(&self) -> &Vec6 {
        &self.error_rate
    }

    /// The joint accelerations `qdd` that track `reference` from `(q, qd)`.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &PoseTrajectory,
        _dt: f64,
    ) -> Result<&[f64], KinematicStepError> {
        if !(finite(q) && finite(qd) && reference_ok(reference)) {
            return Err(KinematicStepError::BadInput);
        }
        pose_jacobian_derivative(chain, &mut self.data, q, qd)?;
        let x = *self.data.end_effector();
        let (j, jd) = (self.data.jacobian(), self.data.jacobian_dot());
        let (y, y_dot, rhs) =
            second_order_block(&x, j, jd, qd, reference, &self.params, &mut self.n, 0);
        self.pinv.factor(&self.n);
        self.pinv.solve(rhs.as_slice(), &mut self.out);
        let k = self.params.dissipation;
        if k > 0.0 {
            let speed = y_dot.norm();
            for (o, v) in self.out.iter_mut().zip(qd) {
                *o += k * (speed - v);
            }
        }
        if !finite(&self.out) {
            return Err(KinematicStepError::Singular);
        }
        self.error = y;
        self.error_rate = y_dot;
        Ok(&self.out)
    }
}

/// One task of the second-order law (4.36): writes its 6 rows `L N` of the error twist's
/// Jacobian into `n_out` from row `row0` and returns `(y_e, dy_e, L rhs)`, the right side
/// `s (Q8(a) a_y + Q8-dot(a) dy) - 2 vec8(dx^* dx_d) - vec8((dJ qd)^* x_d) - vec8(x^* ddx_d)`.
/// `N qdd` is tangent at `x_e`; so is the right side (the normal part of a second derivative on
/// the unit DQs depends only on the velocity, which the desired and actual error share), so `L`
/// keeps the equation's solutions.
#[allow(clippy::too_many_arguments)]
fn second_order_block(
    x: &UnitDualQuat,
    j: &DMatrix<f64>,
    jd: &DMatrix<f64>,
    qd: &[f64],
    reference: &PoseTrajectory,
    params: &SecondOrderParams,
    n_out: &mut DMatrix<f64>,
    row0: usize,
) -> (Vec6, Vec6, Vec6) {
    let mut xd_v = Vec8::zeros();
    let mut jdqd = Vec8::zeros();
    for (c, v) in qd.iter().enumerate() {
        for r in 0..8 {
            xd_v[r] += j[(r, c)] * v;
            jdqd[r] += jd[(r, c)] * v;
        }
    }
    let (x_dot, jd_qd) = (dq_of(&xd_v), dq_of(&jdqd));
    let (xd, dxd, ddxd) = (reference.x.dual_quat(), reference.dx, reference.ddx);
    let x_e = x.inverse() * reference.x;
    let dx_e = x_dot.conj() * xd + x.conj() * dxd;
    let (a, s) = error_argument(&x_e, params.unwinding_switch);
    let da = dx_e.scale(s);
    let y = a.log().vec6();
    let y_dot = log_rate(&a, &da);
    let a_y = -(params.gain_d.matrix() * y_dot) - params.gain_p.matrix() * y;
    let l = twist_map(&x_e);
    reduced_modified_jacobian(&l, &reference.x, j, n_out, row0);
    let rhs = l
        * ((q8(&a) * a_y + q8_dot(&a, &y_dot) * y_dot) * s
            - (x_dot.conj() * dxd).vec8() * 2.0
            - (jd_qd.conj() * xd).vec8()
            - (x.conj() * ddxd).vec8());
    (y, y_dot, rhs)
}

/// The whole-body second-order kinematic controller (section 4.2.3) of a bimanual mobile
/// manipulator: the absolute task (`x_ba`, (3.46)-(3.47)) and the relative task ((3.41),
/// (3.43)) stacked, `qdd_wb = N_wb^+ (Q8_wb a_y_wb + z_2wb) + k_dis (1 |dy_wb| - qd_wb)`, over
/// `q_wb = [x, y, phi, q_right, q_left]`. The text's `a_ywb = -K_Dwb dy_wb - K_Pwb y_wb` (it
/// puts a dot on both) is used, with the same gains on both tasks.
#[derive(Clone, Debug)]
pub struct WholeBodyKinematic {
    params: SecondOrderParams,
    data: model::BimanualMobileData,
    n: DMatrix<f64>,
    pinv: Pinv,
    rhs: [f64; 12],
    out: Vec<f64>,
    error: [Vec6; 2],
}

impl WholeBodyKinematic {
    /// The controller for `robot`.
    pub fn new(
        params: SecondOrderParams,
        robot: &model::BimanualMobile,
    ) -> Result<Self, ParamError> {
        params.validate()?;
        let n = robot.dof();
        Ok(WholeBodyKinematic {
            params,
            data: model::BimanualMobileData::new(robot),
            n: DMatrix::zeros(12, n),
            pinv: Pinv::new(12, n, params.rank_tolerance),
            rhs: [0.0; 12],
            out: vec![0.0; n],
            error: [Vec6::zeros(); 2],
        })
    }

    /// `[y_abs, y_rel]` of the last step.
    #[must_use]
    pub fn error(&self) -> &[Vec6; 2] {
        &self.error
    }

    /// The whole-body accelerations tracking the absolute and relative references.
    pub fn step(
        &mut self,
        robot: &model::BimanualMobile,
        q: &[f64],
        qd: &[f64],
        absolute: &PoseTrajectory,
        relative: &PoseTrajectory,
        _dt: f64,
    ) -> Result<&[f64], KinematicStepError> {
        if !(finite(q) && finite(qd) && reference_ok(absolute) && reference_ok(relative)) {
            return Err(KinematicStepError::BadInput);
        }
        let d = model::whole_body::whole_body_kinematics_derivative(robot, &mut self.data, q, qd)?;
        let (ya, yda, ra) = second_order_block(
            &d.absolute_pose,
            &d.absolute_jacobian,
            &d.absolute_jacobian_dot,
            qd,
            absolute,
            &self.params,
            &mut self.n,
            0,
        );
        let (yr, ydr, rr) = second_order_block(
            &d.relative_pose,
            &d.relative_jacobian,
            &d.relative_jacobian_dot,
            qd,
            relative,
            &self.params,
            &mut self.n,
            6,
        );
        for k in 0..6 {
            self.rhs[k] = ra[k];
            self.rhs[6 + k] = rr[k];
        }
        self.pinv.factor(&self.n);
        self.pinv.solve(&self.rhs, &mut self.out);
        let k = self.params.dissipation;
        if k > 0.0 {
            let speed = (yda.norm_squared() + ydr.norm_squared()).sqrt();
            for (o, v) in self.out.iter_mut().zip(qd) {
                *o += k * (speed - v);
            }
        }
        if !finite(&self.out) {
            return Err(KinematicStepError::Singular);
        }
        self.error = [ya, yr];
        Ok(&self.out)
    }
}
