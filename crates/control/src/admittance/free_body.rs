//! One admittance law on a free-flying body with a perfect inner loop: `x_d = 1` constant, so
//! `x_c = x_cd^*` and the robot is the compliant frame itself (the setting of section 5.5.4.5).
//! Used by `cellctl admittance` and the tests; it steps the same `step_displacement` the
//! admittance process runs.

use dq::{PureDualQuat, UnitDualQuat, Vec6};

use super::{AdmittanceController, AdmittanceStepError};

/// One of the three laws, ready to step: the closed set of the admittance laws itself, whose
/// [`AdmittanceController::step_displacement`] is the free body's step (`x_d = 1`).
pub type FreeBodyLaw = AdmittanceController;

/// The state reported at a sample time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeBodySample {
    /// Time (s).
    pub t: f64,
    /// `x_cd`.
    pub x_cd: UnitDualQuat,
    /// `zeta^c_cd`, vec6 `[omega; dp]`.
    pub zeta: Vec6,
    /// `|2 vec6 log x_cd|` = `sqrt(phi^2 + |p|^2)`, `phi` in `[0, 2 pi]` (not switched).
    pub error_norm: f64,
    /// The law's stored energy.
    pub energy: f64,
}

/// A run: the samples at the requested times, the final state and the rotation travelled
/// (the integral of `|omega|`).
#[derive(Clone, Debug, PartialEq)]
pub struct FreeBodyRun {
    /// One per requested sample time, in order.
    pub samples: Vec<FreeBodySample>,
    /// The state at the end.
    pub last: FreeBodySample,
    /// `integral |omega| dt` over the run (rad).
    pub rotation_travelled: f64,
}

/// The free-body run of any admittance law of the set.
impl AdmittanceController {
    /// The current sample.
    #[must_use]
    pub fn sample(&self, t: f64) -> FreeBodySample {
        let (x_cd, zeta) = self.state();
        FreeBodySample {
            t,
            x_cd,
            zeta,
            error_norm: (x_cd.log().vec6() * 2.0).norm(),
            energy: self.energy(),
        }
    }

    /// Runs for `duration` at `dt` from the current state, the wrench given as a function of
    /// time; samples at the step nearest each of `sample_times` (which must be sorted).
    pub fn run(
        &mut self,
        dt: f64,
        duration: f64,
        sample_times: &[f64],
        mut wrench: impl FnMut(f64) -> PureDualQuat,
    ) -> Result<FreeBodyRun, (f64, AdmittanceStepError)> {
        let steps = (duration / dt).round() as u64;
        let mut samples = Vec::with_capacity(sample_times.len());
        let mut next = 0;
        let mut travelled = 0.0;
        let mut take = |k: u64, law: &AdmittanceController, samples: &mut Vec<FreeBodySample>| {
            while next < sample_times.len() && ((sample_times[next] / dt).round() as u64) <= k {
                samples.push(law.sample(k as f64 * dt));
                next += 1;
            }
        };
        take(0, self, &mut samples);
        for k in 0..steps {
            let t = k as f64 * dt;
            self.step_displacement(&wrench(t), dt).map_err(|e| (t, e))?;
            let s = self.sample((k + 1) as f64 * dt);
            travelled += s.zeta.fixed_rows::<3>(0).norm() * dt;
            take(k + 1, self, &mut samples);
        }
        Ok(FreeBodyRun {
            samples,
            last: self.sample(steps as f64 * dt),
            rotation_travelled: travelled,
        })
    }
}
