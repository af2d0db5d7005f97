//! Joint-space dynamic controllers (section 4.3.1): joint torques for torque-actuated arms.
//!
//! All share the stabilizing acceleration `a_q = qdd_d - K_D dq_e - K_P q_e - K_I int q_e`
//! (4.39), `q_e = q - q_d`, its integral clamped (anti-windup). The model they use is the
//! nominal `M(q)` of (3.52); the plant may carry the motor inertia of (3.53), which the adaptive
//! laws estimate (ACM) or replace by a matrix shaped to improve the conditioning (ACD).
//!
//! Gains are diagonal (one value per joint), as in every experiment of the thesis.

// Joint-indexed loops over several parallel vectors read better with the index.
#![allow(clippy::needless_range_loop)]

use core::fmt;

use model::dynamics::{coriolis, gravity, inverse_dynamics, mass_matrix};
use model::{ChainData, MotorInertia, SerialChain, SizeError};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::params::ParamError;

/// Why a dynamic step was refused; the controller's state is left as it was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DynamicStepError {
    /// An argument has the wrong length.
    Size(SizeError),
    /// An input or `dt` is not finite (or `dt <= 0`).
    BadInput,
    /// The law produced a non-finite value.
    Singular,
}

impl From<SizeError> for DynamicStepError {
    fn from(e: SizeError) -> Self {
        DynamicStepError::Size(e)
    }
}

impl fmt::Display for DynamicStepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DynamicStepError::Size(e) => e.fmt(f),
            DynamicStepError::BadInput => {
                write!(f, "an input of the dynamic step is not finite, or dt <= 0")
            }
            DynamicStepError::Singular => write!(f, "the dynamic law produced a non-finite value"),
        }
    }
}

impl std::error::Error for DynamicStepError {}

/// The joint-space reference `(q_d, qd_d, qdd_d)`.
#[derive(Clone, Copy, Debug)]
pub struct JointReference<'a> {
    /// `q_d`.
    pub q: &'a [f64],
    /// `qd_d`.
    pub qd: &'a [f64],
    /// `qdd_d`.
    pub qdd: &'a [f64],
}

/// Gains of (4.39), one per joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointGains {
    /// `K_P` (1/s^2), positive.
    pub kp: Vec<f64>,
    /// `K_D` (1/s), positive.
    pub kd: Vec<f64>,
    /// `K_I` (1/s^3), zero or positive.
    pub ki: Vec<f64>,
    /// The integral of `q_e` is clamped to `[-integral_limit, integral_limit]` (rad s) per joint
    /// (E4: 1).
    pub integral_limit: f64,
}

fn check_len(what: &'static str, v: &[f64], n: usize) -> Result<(), ParamError> {
    if v.len() != n {
        return Err(ParamError::WrongShape {
            expected: (n, 1),
            got: (v.len(), 1),
        });
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(ParamError::OutOfRange {
            value: *bad,
            must_be: what,
        });
    }
    Ok(())
}

impl JointGains {
    /// The same gains on `n` joints.
    #[must_use]
    pub fn uniform(n: usize, kp: f64, kd: f64, ki: f64, integral_limit: f64) -> JointGains {
        JointGains {
            kp: vec![kp; n],
            kd: vec![kd; n],
            ki: vec![ki; n],
            integral_limit,
        }
    }

    /// Checks lengths and signs for `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), ParamError> {
        check_len("finite (kp)", &self.kp, n)?;
        check_len("finite (kd)", &self.kd, n)?;
        check_len("finite (ki)", &self.ki, n)?;
        for &v in self.kp.iter().chain(&self.kd) {
            if v <= 0.0 {
                return Err(ParamError::OutOfRange {
                    value: v,
                    must_be: "positive (kp, kd)",
                });
            }
        }
        if let Some(&v) = self.ki.iter().find(|v| **v < 0.0) {
            return Err(ParamError::OutOfRange {
                value: v,
                must_be: "zero or positive (ki)",
            });
        }
        if !(self.integral_limit.is_finite() && self.integral_limit > 0.0) {
            return Err(ParamError::OutOfRange {
                value: self.integral_limit,
                must_be: "a finite number > 0 (integral_limit)",
            });
        }
        Ok(())
    }
}

/// The stabilizing acceleration (4.39) and its clamped integral.
#[derive(Clone, Debug)]
struct OuterLoop {
    gains: JointGains,
    integral: Vec<f64>,
    saved: Vec<f64>,
    a_q: Vec<f64>,
}

impl OuterLoop {
    fn new(gains: JointGains, n: usize) -> OuterLoop {
        OuterLoop {
            gains,
            integral: vec![0.0; n],
            saved: vec![0.0; n],
            a_q: vec![0.0; n],
        }
    }

    /// The integral at zero.
    fn reset(&mut self) {
        self.integral.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Keeps the integral, for [`OuterLoop::restore`] when a step is refused.
    fn save(&mut self) {
        self.saved.copy_from_slice(&self.integral);
    }

    fn restore(&mut self) {
        self.integral.copy_from_slice(&self.saved);
    }

    /// Advances `a_q` and the integral, then runs `law` on `a_q`; if the law refuses the step,
    /// the integral is put back, so a refused step leaves no trace.
    fn advance(
        &mut self,
        q: &[f64],
        qd: &[f64],
        r: &JointReference,
        dt: f64,
        law: impl FnOnce(&[f64]) -> Result<(), DynamicStepError>,
    ) -> Result<(), DynamicStepError> {
        self.save();
        self.update(q, qd, r, dt);
        let out = law(&self.a_q);
        if out.is_err() {
            self.restore();
        }
        out
    }

    /// `a_q` at `(q, qd)`; the integral advances by `dt q_e` (clamped) after it is used.
    fn update(&mut self, q: &[f64], qd: &[f64], r: &JointReference, dt: f64) {
        let g = &self.gains;
        let lim = g.integral_limit;
        for i in 0..q.len() {
            let e = q[i] - r.q[i];
            let de = qd[i] - r.qd[i];
            self.integral[i] = (self.integral[i] + dt * e).clamp(-lim, lim);
            self.a_q[i] = r.qdd[i] - g.kd[i] * de - g.kp[i] * e - g.ki[i] * self.integral[i];
        }
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The inputs of a step of a controller made for `n` degrees of freedom: `chain` has `n` of
/// them, every vector one finite entry per degree of freedom, `dt` finite and positive.
fn check_inputs(
    n: usize,
    chain: &SerialChain,
    q: &[f64],
    qd: &[f64],
    r: &JointReference,
    dt: f64,
) -> Result<(), DynamicStepError> {
    if chain.dof() != n {
        return Err(DynamicStepError::Size(SizeError {
            argument: "chain dof",
            expected: n,
            got: chain.dof(),
        }));
    }
    for (name, v) in [
        ("q", q),
        ("qd", qd),
        ("q_d", r.q),
        ("qd_d", r.qd),
        ("qdd_d", r.qdd),
    ] {
        if v.len() != chain.dof() {
            return Err(DynamicStepError::Size(SizeError {
                argument: name,
                expected: chain.dof(),
                got: v.len(),
            }));
        }
        if !all_finite(v) {
            return Err(DynamicStepError::BadInput);
        }
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(DynamicStepError::BadInput);
    }
    Ok(())
}

/// IDFL: `tau = M(q) a_q + C(q, qd) qd + g(q)` (4.38), one Newton-Euler pass.
#[derive(Clone, Debug)]
pub struct Idfl {
    outer: OuterLoop,
    data: ChainData,
    tau: Vec<f64>,
}

impl Idfl {
    /// The controller for `chain`.
    pub fn new(gains: JointGains, chain: &SerialChain) -> Result<Idfl, ParamError> {
        gains.validate(chain.dof())?;
        Ok(Idfl {
            outer: OuterLoop::new(gains, chain.dof()),
            data: ChainData::new(chain),
            tau: vec![0.0; chain.dof()],
        })
    }

    /// The joint torques at `(q, qd)` for the reference.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &JointReference,
        dt: f64,
    ) -> Result<&[f64], DynamicStepError> {
        check_inputs(self.tau.len(), chain, q, qd, reference, dt)?;
        let (data, tau) = (&mut self.data, &mut self.tau);
        self.outer.advance(q, qd, reference, dt, |a_q| {
            let t = inverse_dynamics(chain, data, q, qd, a_q, MotorInertia::Exclude)?;
            if !all_finite(t.as_slice()) {
                return Err(DynamicStepError::Singular);
            }
            tau.copy_from_slice(t.as_slice());
            Ok(())
        })?;
        Ok(&self.tau)
    }
}

/// PID with gravity compensation: `tau = a_q + g(q)` (4.41).
#[derive(Clone, Debug)]
pub struct PidGravity {
    outer: OuterLoop,
    data: ChainData,
    tau: Vec<f64>,
}

impl PidGravity {
    /// The controller for `chain`.
    pub fn new(gains: JointGains, chain: &SerialChain) -> Result<PidGravity, ParamError> {
        gains.validate(chain.dof())?;
        Ok(PidGravity {
            outer: OuterLoop::new(gains, chain.dof()),
            data: ChainData::new(chain),
            tau: vec![0.0; chain.dof()],
        })
    }

    /// The joint torques at `(q, qd)` for the reference.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &JointReference,
        dt: f64,
    ) -> Result<&[f64], DynamicStepError> {
        check_inputs(self.tau.len(), chain, q, qd, reference, dt)?;
        let (data, tau) = (&mut self.data, &mut self.tau);
        self.outer.advance(q, qd, reference, dt, |a_q| {
            let g = gravity(chain, data, q)?;
            for i in 0..tau.len() {
                tau[i] = a_q[i] + g[i];
            }
            if !all_finite(tau) {
                return Err(DynamicStepError::Singular);
            }
            Ok(())
        })?;
        Ok(&self.tau)
    }
}

/// What the adaptive controller adds to `M(q)` and estimates (section 4.3.1.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum AdaptiveKind {
    /// AC: the motor inertias `A = Mm`, `Y = diag(qdd_r)`, the nominal adaptation (4.47)
    /// (estimates may go negative).
    Ac,
    /// ACM: as AC, with every estimate kept `>= beta > 0` by the projection (4.49)-(4.51),
    /// reaching the boundary in one step (5.2).
    Acm {
        /// The lower bound `beta` (kg m^2).
        beta: f64,
    },
    /// ACD: `A = D = U diag(a) U^T`, `U` the singular vectors of `M(q)`, `Y_sigma` of (4.54),
    /// the estimates kept ordered inside `[beta_min, beta_max] = [sigma_n + ds, sigma_1 - ds]`,
    /// `ds = (sigma_n + sigma_1)/10`, by (4.56), so that `cond(M + D) < cond(M)` (Theorem 4.3).
    Acd {
        /// `Lambda` of (4.56), the rate of return to the region, one per joint (1/s).
        return_rate: Vec<f64>,
    },
}

/// Parameters of the adaptive controller (4.43)-(4.47).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveParams {
    /// The gains of `a_q` (4.39).
    pub gains: JointGains,
    /// `alpha > 0` of the sliding vector `s = qd - qd_r`, `qd_r = qd_d - alpha q_e` (4.43).
    pub alpha: f64,
    /// The adaptation rates `L = diag(gamma_i)` (4.47), positive.
    pub rates: Vec<f64>,
    /// The initial estimates `a(0)`.
    pub initial: Vec<f64>,
    /// Which matrix is added and how its estimates are kept.
    pub kind: AdaptiveKind,
}

/// The adaptive controller `tau = a_q + v(q, qd, qd_r, qdd_r) + Y a_hat` (4.46), `v = M qdd_r +
/// C(q, qd) qd_r + g`, with AC, ACM or ACD adaptation.
#[derive(Clone, Debug)]
pub struct Adaptive {
    params: AdaptiveParams,
    outer: OuterLoop,
    data: ChainData,
    estimates: Vec<f64>,
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    tau: Vec<f64>,
    nu: Vec<f64>,
    /// M's eigenvectors (columns, by descending eigenvalue) and eigenvalues, for ACD.
    vectors: DMatrix<f64>,
    values: DVector<f64>,
    scratch: DMatrix<f64>,
    bounds: (f64, f64),
}

impl Adaptive {
    /// The controller for `chain`.
    pub fn new(params: AdaptiveParams, chain: &SerialChain) -> Result<Adaptive, ParamError> {
        let n = chain.dof();
        params.gains.validate(n)?;
        crate::params::positive(params.alpha)?;
        check_len("finite (rates)", &params.rates, n)?;
        if let Some(&r) = params.rates.iter().find(|r| **r <= 0.0) {
            return Err(ParamError::OutOfRange {
                value: r,
                must_be: "positive (rates)",
            });
        }
        check_len("finite (initial)", &params.initial, n)?;
        match &params.kind {
            AdaptiveKind::Ac => {}
            AdaptiveKind::Acm { beta } => {
                crate::params::positive(*beta)?;
            }
            AdaptiveKind::Acd { return_rate } => {
                check_len("finite (return_rate)", return_rate, n)?;
                if let Some(&r) = return_rate.iter().find(|r| **r <= 0.0) {
                    return Err(ParamError::OutOfRange {
                        value: r,
                        must_be: "positive (return_rate)",
                    });
                }
            }
        }
        Ok(Adaptive {
            outer: OuterLoop::new(params.gains.clone(), n),
            data: ChainData::new(chain),
            estimates: params.initial.clone(),
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            tau: vec![0.0; n],
            nu: vec![0.0; n],
            vectors: DMatrix::zeros(n, n),
            values: DVector::zeros(n),
            scratch: DMatrix::zeros(n, n),
            bounds: (0.0, 0.0),
            params,
        })
    }

    /// Back to the state it was built in: the estimates at their initial values `a(0)`, the
    /// integral of `q_e` at zero.
    pub fn reset(&mut self) {
        self.estimates.copy_from_slice(&self.params.initial);
        self.outer.reset();
    }

    /// The current estimates `a_hat`.
    #[must_use]
    pub fn estimates(&self) -> &[f64] {
        &self.estimates
    }

    /// ACD: the region `[beta_min, beta_max]` of the last step (zeros for AC and ACM).
    #[must_use]
    pub fn bounds(&self) -> (f64, f64) {
        self.bounds
    }

    /// ACD: the eigenvalues of `M(q)` of the last step, descending (zeros otherwise).
    #[must_use]
    pub fn mass_matrix_singular_values(&self) -> &DVector<f64> {
        &self.values
    }

    /// ACD: `D = U diag(a_hat) U^T` of the last step (allocates: for analysis, not for the
    /// control cycle).
    #[must_use]
    pub fn added_matrix(&self) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(self.estimates.len(), self.estimates.len());
        for (k, a) in self.estimates.iter().enumerate() {
            let u = self.vectors.column(k);
            d += u * u.transpose() * *a;
        }
        d
    }

    /// The joint torques at `(q, qd)`, then the adaptation step of length `dt`.
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &JointReference,
        dt: f64,
    ) -> Result<&[f64], DynamicStepError> {
        check_inputs(self.tau.len(), chain, q, qd, reference, dt)?;
        let n = q.len();
        let alpha = self.params.alpha;
        for i in 0..n {
            self.qd_r[i] = reference.qd[i] - alpha * (q[i] - reference.q[i]);
            self.qdd_r[i] = reference.qdd[i] - alpha * (qd[i] - reference.qd[i]);
        }
        self.outer.save();
        self.outer.update(q, qd, reference, dt);
        self.tau.copy_from_slice(&self.outer.a_q);
        match self.model_and_adaptation(chain, q, qd, dt) {
            Ok(()) => Ok(&self.tau),
            Err(e) => {
                self.outer.restore();
                Err(e)
            }
        }
    }

    /// The references `qd_r`, `qdd_r` (set by the caller).
    pub(crate) fn references_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        (&mut self.qd_r, &mut self.qdd_r)
    }

    /// The torque buffer, to be filled with the law's own term before
    /// [`Adaptive::model_and_adaptation`].
    pub(crate) fn torque_mut(&mut self) -> &mut [f64] {
        &mut self.tau
    }

    /// The torques.
    pub(crate) fn torque(&self) -> &[f64] {
        &self.tau
    }

    /// Adds `v(q, qd, qd_r, qdd_r) + Y a_hat` (4.45)-(4.46) to the torque buffer, then advances
    /// the estimates by the adaptation law over `dt` (unchanged if the result is not finite).
    pub(crate) fn model_and_adaptation(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        dt: f64,
    ) -> Result<(), DynamicStepError> {
        let n = q.len();
        // v = M qdd_r + C(q, qd) qd_r + g (4.45)
        let m = mass_matrix(chain, &mut self.data, q, MotorInertia::Exclude)?;
        self.scratch.copy_from(m);
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += self.scratch[(i, j)] * self.qdd_r[j];
            }
            self.tau[i] += s;
        }
        let c = coriolis(chain, &mut self.data, q, qd, &self.qd_r)?;
        for i in 0..n {
            self.tau[i] += c[i];
        }
        let g = gravity(chain, &mut self.data, q)?;
        for i in 0..n {
            self.tau[i] += g[i];
        }
        // Y a_hat and the nominal adaptation nu = -L Y^T s (4.47), s = qd - qd_r
        let rates = &self.params.rates;
        match &self.params.kind {
            AdaptiveKind::Ac | AdaptiveKind::Acm { .. } => {
                for i in 0..n {
                    let s = qd[i] - self.qd_r[i];
                    self.tau[i] += self.qdd_r[i] * self.estimates[i];
                    self.nu[i] = -rates[i] * self.qdd_r[i] * s;
                }
            }
            AdaptiveKind::Acd { .. } => {
                crate::linalg::symmetric_eigen_in_place(
                    &mut self.scratch,
                    &mut self.vectors,
                    &mut self.values,
                );
                for k in 0..n {
                    let u = self.vectors.column(k);
                    let uq: f64 = (0..n).map(|i| u[i] * self.qdd_r[i]).sum();
                    let us: f64 = (0..n).map(|i| u[i] * (qd[i] - self.qd_r[i])).sum();
                    for i in 0..n {
                        self.tau[i] += u[i] * uq * self.estimates[k];
                    }
                    self.nu[k] = -rates[k] * uq * us;
                }
            }
        }
        if !all_finite(&self.tau) || !all_finite(&self.nu) {
            return Err(DynamicStepError::Singular);
        }
        // adaptation, Euler at dt
        match &self.params.kind {
            AdaptiveKind::Ac => {
                for i in 0..n {
                    self.estimates[i] += dt * self.nu[i];
                }
            }
            AdaptiveKind::Acm { beta } => {
                for i in 0..n {
                    let a = self.estimates[i];
                    // f = beta - a (4.50), grad f = -1. (4.51): on or outside the boundary with an
                    // update that keeps it out (nu grad f >= 0, i.e. nu <= 0), project, with the
                    // lambda of (5.2) that lands on the boundary in this step. In discrete time an
                    // inside estimate can also cross the boundary within one step: that step is
                    // projected the same way, so the estimate never goes below beta.
                    let next = a + dt * self.nu[i];
                    if self.nu[i] <= 0.0 && next < *beta {
                        self.estimates[i] = beta.max(a.min(*beta));
                    } else {
                        self.estimates[i] = next;
                    }
                }
            }
            AdaptiveKind::Acd { return_rate } => {
                let (s1, sn) = (self.values[0], self.values[n - 1]);
                let ds = (sn + s1) / 10.0;
                let (bmin, bmax) = (sn + ds, s1 - ds);
                self.bounds = (bmin, bmax);
                let delta = ((bmax - bmin) / n as f64).max(0.0);
                for i in 0..n {
                    let eta_max = bmax - i as f64 * delta;
                    let eta_min = bmax - (i + 1) as f64 * delta;
                    let a = self.estimates[i];
                    let nu = self.nu[i];
                    // (4.56): outside the band with an update that keeps it out (p_i = 0), move
                    // toward the band at L Lambda (the direction rho_i = sgn(eta_min - a)).
                    // Outside with an inward update, (4.56) keeps the nominal rate, which stalls
                    // when the arm comes to rest (nu -> 0) and leaves the estimate outside for
                    // good: here the inward rate is at least L Lambda. Inside, the nominal law.
                    let pull = rates[i] * return_rate[i];
                    let rate = if a < eta_min {
                        nu.max(pull)
                    } else if a > eta_max {
                        nu.min(-pull)
                    } else {
                        nu
                    };
                    let next = a + dt * rate;
                    // a return step stops at the far side of the band, never beyond it
                    let next = if a < eta_min {
                        next.min(eta_max)
                    } else if a > eta_max {
                        next.max(eta_min)
                    } else {
                        next
                    };
                    self.estimates[i] = next;
                }
            }
        }
        Ok(())
    }
}
