//! The closed set of the cell's admittance laws, built and with their state: what the
//! admittance process, the experiments and the free-body runs dispatch over.

use core::fmt;

use dq::differential::{e, e_inv};
use dq::{PureDualQuat, UnitDualQuat, Vec6};

use super::law::ValidatedLaw;
use super::{
    AcIm, AcLog, AcLogOnly, AcLogParams, AdmittanceInput, AdmittanceKind, AdmittanceLaw,
    AdmittanceLawError, AdmittanceStepError, PoseTrajectory,
};

/// One of the cell's admittance laws (section 4.1), built from its parameters, with its state.
///
/// In the set: the single-arm laws driven by the wrench measured at the end-effector and its
/// orientation, which share one step, [`AdmittanceController::step`] on an [`AdmittanceInput`]
/// (and [`AdmittanceController::step_displacement`] on a wrench already in the compliant
/// frame), one state (the displacement `x_cd` and the dual velocity `zeta^c_cd`), one energy
/// and one parameter set as written, [`AdmittanceLaw`]: ACLog (4.20), ACLogOnly (4.2) and
/// ACIm (D.1).
///
/// Not in it: ACLog on the twist ([`super::AcLogTwist`], (4.28)-(4.31)) steps on a
/// [`super::TwistAdmittanceInput`], since it needs the end-effector's whole pose for the lever
/// arm of the wrench (3.32), and its state is the twist `xi^c_cd`; the whole-body law
/// ([`super::WholeBodyAdmittance`], 4.1.4) steps two twist laws, on the absolute and the relative
/// variables of two arms under the external and the internal wrench, into a
/// [`super::WholeBodyCompliant`]. Neither has the step of the set, nor parameters in
/// `[admittance.law]`; a caller of one of them holds that law itself.
#[derive(Clone, Debug)]
pub enum AdmittanceController {
    /// ACLog (4.20), with the unwinding switch (4.24).
    AcLog(AcLog),
    /// ACLogOnly (4.2).
    AcLogOnly(AcLogOnly),
    /// ACIm (D.1).
    AcIm(AcIm),
}

/// Why a gain change was refused; the running law is left as it was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdmittanceGainError {
    /// The new gains do not validate.
    Law(AdmittanceLawError),
    /// The gains are for another law than the running one: the law itself is not switched
    /// while running (its state means something else in another law).
    OtherLaw {
        /// The running law.
        running: AdmittanceKind,
        /// The law the gains are for.
        given: AdmittanceKind,
    },
    /// With the new gains the stored energy of the running state is not finite.
    NonFiniteEnergy,
}

impl From<AdmittanceLawError> for AdmittanceGainError {
    fn from(e: AdmittanceLawError) -> Self {
        AdmittanceGainError::Law(e)
    }
}

impl fmt::Display for AdmittanceGainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AdmittanceGainError::Law(e) => e.fmt(f),
            AdmittanceGainError::OtherLaw { running, given } => write!(
                f,
                "a gain set for {given} must be for the running law, {running} (the law itself \
                 is not switched while running)"
            ),
            AdmittanceGainError::NonFiniteEnergy => {
                f.write_str("the new gains give a non-finite energy")
            }
        }
    }
}

impl std::error::Error for AdmittanceGainError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AdmittanceGainError::Law(e) => Some(e),
            _ => None,
        }
    }
}

impl AdmittanceController {
    /// The law `law` names, at rest with `x_c = x_d`; refused, naming the key, when one of its
    /// diagonals is not positive definite (or not finite).
    pub fn new(law: &AdmittanceLaw) -> Result<AdmittanceController, AdmittanceLawError> {
        Ok(match law.validated()? {
            ValidatedLaw::Log(p) => AdmittanceController::AcLog(AcLog::new(p)),
            ValidatedLaw::LogOnly(p) => AdmittanceController::AcLogOnly(AcLogOnly::new(p)),
            ValidatedLaw::Im(p) => AdmittanceController::AcIm(AcIm::new(p)),
        })
    }

    /// Which law it is.
    #[must_use]
    pub fn kind(&self) -> AdmittanceKind {
        match self {
            AdmittanceController::AcLog(_) => AdmittanceKind::AcLog,
            AdmittanceController::AcLogOnly(_) => AdmittanceKind::AcLogOnly,
            AdmittanceController::AcIm(_) => AdmittanceKind::AcIm,
        }
    }

    /// One control step: the measured wrench moved to the compliant frame (3.31), the law's
    /// step ((4.20), (4.2) or (D.1)) and the compliant trajectory (4.3)-(4.5). Refused, with
    /// the state kept, on a non-finite input or a singular law.
    pub fn step(
        &mut self,
        input: &AdmittanceInput,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        match self {
            AdmittanceController::AcLog(a) => a.step(input, dt),
            AdmittanceController::AcLogOnly(a) => a.step(input, dt),
            AdmittanceController::AcIm(a) => a.step(input, dt),
        }
    }

    /// One step of the error dynamics alone under the wrench `varsigma^c` already in the
    /// compliant frame; returns the displacement trajectory `(x_cd, dx_cd, ddx_cd)`.
    pub fn step_displacement(
        &mut self,
        wrench_c: &PureDualQuat,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        match self {
            AdmittanceController::AcLog(a) => a.step_displacement(wrench_c, dt),
            AdmittanceController::AcLogOnly(a) => a.step_displacement(wrench_c, dt),
            AdmittanceController::AcIm(a) => a.step_displacement(wrench_c, dt),
        }
    }

    /// Restarts from the displacement `x_cd` and the dual velocity `zeta` (vec6 `[omega; dp]`);
    /// ACLogOnly, whose state is `y = log x_cd` and `dy`, takes `dy = E^-1(x_cd) zeta` (3.19).
    pub fn reset(&mut self, x_cd: UnitDualQuat, zeta: Vec6) {
        match self {
            AdmittanceController::AcLog(a) => a.reset(x_cd, zeta),
            AdmittanceController::AcLogOnly(a) => a.reset(x_cd, e_inv(&x_cd) * zeta),
            AdmittanceController::AcIm(a) => a.reset(x_cd, zeta),
        }
    }

    /// Restarts from the displacement `x_cd` at rest (for ACLogOnly `dy = 0` as such, with no
    /// `E^-1`, which is singular at `x_cd = -1`).
    pub fn reset_at_rest(&mut self, x_cd: UnitDualQuat) {
        match self {
            AdmittanceController::AcLog(a) => a.reset(x_cd, Vec6::zeros()),
            AdmittanceController::AcLogOnly(a) => a.reset(x_cd, Vec6::zeros()),
            AdmittanceController::AcIm(a) => a.reset(x_cd, Vec6::zeros()),
        }
    }

    /// The stored energy (kinetic plus potential) of the law's state: (4.6) with (4.10) for
    /// ACLog, (D.1)'s for ACIm, (4.1)'s in log coordinates for ACLogOnly (J).
    #[must_use]
    pub fn energy(&self) -> f64 {
        match self {
            AdmittanceController::AcLog(a) => a.energy(),
            AdmittanceController::AcLogOnly(a) => a.energy(),
            AdmittanceController::AcIm(a) => a.energy(),
        }
    }

    /// The displacement `x_cd = x_c^* x_d` (ACLogOnly: `exp y`).
    #[must_use]
    pub fn displacement(&self) -> UnitDualQuat {
        match self {
            AdmittanceController::AcLog(a) => *a.displacement(),
            AdmittanceController::AcLogOnly(a) => a.displacement(),
            AdmittanceController::AcIm(a) => *a.displacement(),
        }
    }

    /// The dual velocity `zeta^c_cd`, vec6 `[omega; dp]` (ACLogOnly: `E(x_cd) dy`, (3.19)).
    #[must_use]
    pub fn dual_velocity(&self) -> Vec6 {
        match self {
            AdmittanceController::AcLog(a) => *a.dual_velocity(),
            AdmittanceController::AcLogOnly(a) => a.dual_velocity(),
            AdmittanceController::AcIm(a) => *a.dual_velocity(),
        }
    }

    /// The state: [`AdmittanceController::displacement`] and
    /// [`AdmittanceController::dual_velocity`] together (ACLogOnly's `exp y` once).
    #[must_use]
    pub fn state(&self) -> (UnitDualQuat, Vec6) {
        match self {
            AdmittanceController::AcLog(a) => (*a.displacement(), *a.dual_velocity()),
            AdmittanceController::AcLogOnly(a) => {
                let x_cd = a.displacement();
                (x_cd, e(&x_cd) * a.log_rate())
            }
            AdmittanceController::AcIm(a) => (*a.displacement(), *a.dual_velocity()),
        }
    }

    /// The same law with the gains of `law`, in the state of `self`: ACLog and ACIm keep
    /// `x_cd` and `zeta`, ACLogOnly keeps `y` and `dy`, so `x_c` does not jump (ACLog keeps its
    /// unwinding switch, which is not a gain). Refused when `law` does not validate, is for
    /// another law, or gives the state a non-finite energy.
    pub fn with_gains(
        &self,
        law: &AdmittanceLaw,
    ) -> Result<AdmittanceController, AdmittanceGainError> {
        let params = law.validated()?;
        let mut next = self.clone();
        match (&mut next, params) {
            (AdmittanceController::AcLog(a), ValidatedLaw::Log(p)) => {
                let unwinding_switch = a.params().unwinding_switch;
                a.set_params(AcLogParams {
                    unwinding_switch,
                    ..p
                });
            }
            (AdmittanceController::AcLogOnly(a), ValidatedLaw::LogOnly(p)) => a.set_params(p),
            (AdmittanceController::AcIm(a), ValidatedLaw::Im(p)) => a.set_params(p),
            _ => {
                return Err(AdmittanceGainError::OtherLaw {
                    running: self.kind(),
                    given: law.kind(),
                });
            }
        }
        if !next.energy().is_finite() {
            return Err(AdmittanceGainError::NonFiniteEnergy);
        }
        Ok(next)
    }
}
