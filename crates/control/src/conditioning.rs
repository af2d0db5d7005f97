//! How well conditioned the inner loop is at a configuration (the thesis's point about the
//! adaptive laws, section 4.3.1.3 and Fig. 5.15): in torque mode `cond(M(q))` and the condition
//! number of the inertia the law models, `M(q) + D` for TAC's ACD adaptation (Theorem 4.3); in
//! position mode the manipulability of the arm.
//!
//! On preallocated storage: no allocation once built (the eigen-decomposition is the
//! in-place Jacobi one of `model::linalg`, the determinant a Cholesky factor in place), so it
//! may run in a real-time process; the servo still runs it after its answer, never between a
//! measurement and its answer.

use model::dynamics::mass_matrix_singular_values;
use model::kinematics::geometric_jacobian;
use model::linalg::cholesky_in_place;
use model::{ChainData, MotorInertia, SerialChain, SizeError};
use nalgebra::DMatrix;

use crate::motion::MotionController;

/// Working memory for [`Conditioning::torque`] and [`Conditioning::manipulability`].
#[derive(Clone, Debug)]
pub struct Conditioning {
    data: ChainData,
    jjt: DMatrix<f64>,
}

impl Conditioning {
    /// Storage for `chain`.
    #[must_use]
    pub fn new(chain: &SerialChain) -> Conditioning {
        Conditioning {
            data: ChainData::new(chain),
            jjt: DMatrix::zeros(6, 6),
        }
    }

    /// `(cond(M(q)), cond(M(q) + D))` of the nominal `M` (no motor inertia), 2-norm:
    /// `sigma_1 / sigma_n`. With `estimates` (ACD's `a_hat`, ordered as `M`'s singular values,
    /// descending), `D = U diag(a_hat) U^T` with `U` the singular vectors of `M(q)`, so that
    /// `M + D = U diag(sigma_k + a_k) U^T` and its condition number is
    /// `max(sigma_k + a_k) / min(sigma_k + a_k)` (Theorem 4.3); 0 when that matrix is not
    /// positive definite. Without, the second value is `cond(M(q))` again (the law models `M`).
    pub fn torque(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        estimates: Option<&[f64]>,
    ) -> Result<(f64, f64), SizeError> {
        let s = mass_matrix_singular_values(chain, &mut self.data, q, MotorInertia::Exclude)?;
        let n = s.len();
        let cond_m = s[0] / s[n - 1];
        let Some(a) = estimates.filter(|a| a.len() == n) else {
            return Ok((cond_m, cond_m));
        };
        let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..n {
            let v = s[k] + a[k];
            hi = hi.max(v);
            lo = lo.min(v);
        }
        let cond_d = if lo > 0.0 && (hi / lo).is_finite() {
            hi / lo
        } else {
            0.0
        };
        Ok((cond_m, cond_d))
    }

    /// The manipulability `w = sqrt(det(J_g J_g^T))` (Yoshikawa) of the 6 x n geometric
    /// Jacobian at `q` (angular velocity first, then the end-effector point's linear velocity;
    /// `model::kinematics::geometric_jacobian`). Not of the 8 x n pose Jacobian (3.39): its
    /// `J J^T` is 8 x 8 of rank 6 at most, so its determinant is always 0. Zero at a
    /// singularity (the Cholesky factor of `J_g J_g^T` fails). Its unit mixes rad/s and m/s: a
    /// value to compare along a motion, not across arms.
    pub fn manipulability(&mut self, chain: &SerialChain, q: &[f64]) -> Result<f64, SizeError> {
        let j = geometric_jacobian(chain, &mut self.data, q)?;
        let n = j.ncols();
        for r in 0..6 {
            for c in 0..6 {
                let mut s = 0.0;
                for k in 0..n {
                    s += j[(r, k)] * j[(c, k)];
                }
                self.jjt[(r, c)] = s;
            }
        }
        if cholesky_in_place(&mut self.jjt).is_err() {
            return Ok(0.0);
        }
        // det(L L^T) = prod(L_ii)^2: its square root is the product of the diagonal
        let mut w = 1.0;
        for i in 0..6 {
            w *= self.jjt[(i, i)];
        }
        Ok(w)
    }

    /// The values for the inner loop `inner` at `q`: `(cond_mass, cond_model, manipulability)`
    /// as `bus::InnerLoopConditioning` carries them (zeros for the other mode's).
    pub fn of(
        &mut self,
        chain: &SerialChain,
        inner: &MotionController,
        q: &[f64],
    ) -> Result<(f64, f64, f64), SizeError> {
        match inner {
            MotionController::Kinematic { .. } => Ok((0.0, 0.0, self.manipulability(chain, q)?)),
            MotionController::TaskSpace(_) => {
                let (m, d) = self.torque(chain, q, None)?;
                Ok((m, d, 0.0))
            }
            MotionController::TaskAdaptive(t) => {
                let (m, d) = self.torque(chain, q, Some(t.adaptive().estimates()))?;
                Ok((m, d, 0.0))
            }
        }
    }
}
