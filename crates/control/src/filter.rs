//! The joint filter of section 5.3: a first-order low-pass on the measured positions,
//! `q_hat[k] = a q[k] + (1 - a) q_hat[k-1]`, and the velocity by backward difference of the
//! filtered positions, `qd_hat[k] = (q_hat[k] - q_hat[k-1]) / T` (E4: `a = 0.3`).

use crate::params::ParamError;

/// The low-pass filter and backward-difference velocity, on preallocated state.
#[derive(Clone, Debug)]
pub struct JointFilter {
    alpha: f64,
    q_hat: Vec<f64>,
    qd_hat: Vec<f64>,
    started: bool,
}

impl JointFilter {
    /// A filter for `n` joints with `alpha` in `(0, 1]` (1: no filtering).
    pub fn new(n: usize, alpha: f64) -> Result<JointFilter, ParamError> {
        if !(alpha.is_finite() && alpha > 0.0 && alpha <= 1.0) {
            return Err(ParamError::OutOfRange {
                value: alpha,
                must_be: "in (0, 1] (filter alpha)",
            });
        }
        Ok(JointFilter {
            alpha,
            q_hat: vec![0.0; n],
            qd_hat: vec![0.0; n],
            started: false,
        })
    }

    /// Restarts from `q` at rest (the first sample after a start or a fault).
    pub fn reset(&mut self, q: &[f64]) {
        self.q_hat.copy_from_slice(q);
        self.qd_hat.iter_mut().for_each(|v| *v = 0.0);
        self.started = true;
    }

    /// Filters the measurement `q` taken `dt` after the previous one; returns `(q_hat, qd_hat)`.
    /// The first call starts at rest on `q`. A non-finite or wrongly sized sample, or a
    /// non-positive `dt`, is ignored and the previous estimate returned.
    pub fn update(&mut self, q: &[f64], dt: f64) -> (&[f64], &[f64]) {
        let ok = q.len() == self.q_hat.len()
            && q.iter().all(|v| v.is_finite())
            && dt.is_finite()
            && dt > 0.0;
        if ok {
            if !self.started {
                self.reset(q);
            } else {
                for ((qh, qdh), qi) in self.q_hat.iter_mut().zip(self.qd_hat.iter_mut()).zip(q) {
                    let prev = *qh;
                    let next = self.alpha * qi + (1.0 - self.alpha) * prev;
                    *qdh = (next - prev) / dt;
                    *qh = next;
                }
            }
        }
        (&self.q_hat, &self.qd_hat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_a_ramp_and_recovers_its_slope() {
        let mut f = JointFilter::new(1, 0.3).unwrap();
        let dt = 0.002;
        let mut last = (0.0, 0.0);
        for k in 0..2000 {
            let q = [0.5 * k as f64 * dt];
            let (qh, qdh) = f.update(&q, dt);
            last = (qh[0], qdh[0]);
        }
        // a first-order filter lags a ramp by (1 - a)/a samples; the slope is exact
        let t = 1999.0 * dt;
        assert!((last.1 - 0.5).abs() < 1e-9, "{}", last.1);
        assert!(
            (last.0 - 0.5 * (t - dt * 0.7 / 0.3)).abs() < 1e-9,
            "{}",
            last.0
        );
        assert!(JointFilter::new(1, 0.0).is_err());
        assert!(JointFilter::new(1, 1.5).is_err());
        // a NaN sample is ignored
        let before = f.update(&[f64::NAN], dt).0[0];
        assert_eq!(before, last.0);
    }
}
