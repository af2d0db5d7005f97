//! The admittance law as written in the cell's configuration (`[admittance.law]`): which law,
//! with its gains as diagonals; and what refuses it when the law is built.

use core::fmt;

use serde::{Deserialize, Serialize};

use super::{AcImParams, AcLogOnlyParams, AcLogParams};
use crate::params::{ParamError, Spd3, Spd6};

/// Which law, with its parameters (section 4.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum AdmittanceLaw {
    /// ACLog (4.20), with the unwinding switch (4.24).
    Aclog {
        /// `M_d` (diagonal, 6: rotation then translation).
        inertia: [f64; 6],
        /// `B_d` (diagonal, 6).
        damping: [f64; 6],
        /// `K_phi` (diagonal, 3).
        stiffness_rotation: [f64; 3],
        /// `K_p` (diagonal, 3).
        stiffness_translation: [f64; 3],
    },
    /// ACLogOnly (4.2).
    AclogOnly {
        /// `M_d` (diagonal, 6).
        inertia: [f64; 6],
        /// `B_d` (diagonal, 6).
        damping: [f64; 6],
        /// `K_d` (diagonal, 6).
        stiffness: [f64; 6],
    },
    /// ACIm (D.1), the state-of-the-art baseline.
    Acim {
        /// `M_d` (diagonal, 6).
        inertia: [f64; 6],
        /// `B_d` (diagonal, 6).
        damping: [f64; 6],
        /// `K_phi` (diagonal, 3).
        stiffness_rotation: [f64; 3],
        /// `K_p` (diagonal, 3).
        stiffness_translation: [f64; 3],
    },
}

impl AdmittanceLaw {
    /// Which of the laws it is.
    #[must_use]
    pub fn kind(&self) -> AdmittanceKind {
        match self {
            AdmittanceLaw::Aclog { .. } => AdmittanceKind::AcLog,
            AdmittanceLaw::AclogOnly { .. } => AdmittanceKind::AcLogOnly,
            AdmittanceLaw::Acim { .. } => AdmittanceKind::AcIm,
        }
    }

    /// The gains as three diagonals of six, rotation first: `(M_d, B_d, K)`, with `K =
    /// [K_phi; K_p]` for ACLog and ACIm and the twist stiffness for ACLogOnly (the layout the
    /// bus's gain messages carry).
    #[must_use]
    pub fn diagonals(&self) -> ([f64; 6], [f64; 6], [f64; 6]) {
        let both = |r: &[f64; 3], t: &[f64; 3]| [r[0], r[1], r[2], t[0], t[1], t[2]];
        match self {
            AdmittanceLaw::Aclog {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            }
            | AdmittanceLaw::Acim {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            } => (
                *inertia,
                *damping,
                both(stiffness_rotation, stiffness_translation),
            ),
            AdmittanceLaw::AclogOnly {
                inertia,
                damping,
                stiffness,
            } => (*inertia, *damping, *stiffness),
        }
    }

    /// E11's parameters (5.5.3): `M_d = 1.5 I`, `B_d = 200 I`, `K_p = K_phi = 20 I`.
    #[must_use]
    pub fn default_aclog() -> AdmittanceLaw {
        AdmittanceLaw::Aclog {
            inertia: [1.5; 6],
            damping: [200.0; 6],
            stiffness_rotation: [20.0; 3],
            stiffness_translation: [20.0; 3],
        }
    }

    /// The static deflection the law predicts for a constant force `f` (N) on the translation
    /// (m): `|f| / k` for ACLog and ACIm; `4 |f| / k` for ACLogOnly, whose stiffness acts on
    /// `p / 2` and whose wrench is mapped by `(I# E)^T`, which doubles the force (4.1). Uses
    /// the smallest translational stiffness.
    #[must_use]
    pub fn static_deflection(&self, force: f64) -> f64 {
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        match self {
            AdmittanceLaw::Aclog {
                stiffness_translation,
                ..
            }
            | AdmittanceLaw::Acim {
                stiffness_translation,
                ..
            } => force.abs() / min(stiffness_translation),
            AdmittanceLaw::AclogOnly { stiffness, .. } => 4.0 * force.abs() / min(&stiffness[3..]),
        }
    }
}

/// One of the cell's admittance laws, without its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AdmittanceKind {
    /// ACLog (4.20), with the unwinding switch (4.24).
    AcLog,
    /// ACLogOnly (4.2).
    AcLogOnly,
    /// ACIm (D.1).
    AcIm,
}

impl AdmittanceKind {
    /// Its name in the configuration (`law = "..."`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            AdmittanceKind::AcLog => "aclog",
            AdmittanceKind::AcLogOnly => "aclog_only",
            AdmittanceKind::AcIm => "acim",
        }
    }
}

impl fmt::Display for AdmittanceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an [`AdmittanceLaw`] could not be built: the key whose diagonal is not a symmetric
/// positive definite matrix, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdmittanceLawError {
    /// `inertia` (`M_d`).
    Inertia(ParamError),
    /// `damping` (`B_d`).
    Damping(ParamError),
    /// `stiffness_rotation` (`K_phi`).
    StiffnessRotation(ParamError),
    /// `stiffness_translation` (`K_p`).
    StiffnessTranslation(ParamError),
    /// `stiffness` (`K_d`, ACLogOnly).
    Stiffness(ParamError),
}

impl AdmittanceLawError {
    /// The key of `[admittance.law]` that was refused.
    #[must_use]
    pub fn key(&self) -> &'static str {
        match self {
            AdmittanceLawError::Inertia(_) => "inertia",
            AdmittanceLawError::Damping(_) => "damping",
            AdmittanceLawError::StiffnessRotation(_) => "stiffness_rotation",
            AdmittanceLawError::StiffnessTranslation(_) => "stiffness_translation",
            AdmittanceLawError::Stiffness(_) => "stiffness",
        }
    }

    /// Why it was refused.
    #[must_use]
    pub fn cause(&self) -> &ParamError {
        match self {
            AdmittanceLawError::Inertia(e)
            | AdmittanceLawError::Damping(e)
            | AdmittanceLawError::StiffnessRotation(e)
            | AdmittanceLawError::StiffnessTranslation(e)
            | AdmittanceLawError::Stiffness(e) => e,
        }
    }
}

impl fmt::Display for AdmittanceLawError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key(), self.cause())
    }
}

impl std::error::Error for AdmittanceLawError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.cause())
    }
}

/// A law's validated parameters, one variant per law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum ValidatedLaw {
    Log(AcLogParams),
    LogOnly(AcLogOnlyParams),
    Im(AcImParams),
}

fn spd6(
    v: &[f64; 6],
    key: fn(ParamError) -> AdmittanceLawError,
) -> Result<Spd6, AdmittanceLawError> {
    Spd6::diagonal(*v).map_err(key)
}

fn spd3(
    v: &[f64; 3],
    key: fn(ParamError) -> AdmittanceLawError,
) -> Result<Spd3, AdmittanceLawError> {
    Spd3::diagonal(*v).map_err(key)
}

impl AdmittanceLaw {
    /// The diagonals as validated matrices (ACLog with its unwinding switch on), the first
    /// refused key in the order of the configuration otherwise.
    pub(crate) fn validated(&self) -> Result<ValidatedLaw, AdmittanceLawError> {
        use AdmittanceLawError as E;
        Ok(match self {
            AdmittanceLaw::Aclog {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            } => ValidatedLaw::Log(AcLogParams {
                inertia: spd6(inertia, E::Inertia)?,
                damping: spd6(damping, E::Damping)?,
                stiffness_rotation: spd3(stiffness_rotation, E::StiffnessRotation)?,
                stiffness_translation: spd3(stiffness_translation, E::StiffnessTranslation)?,
                unwinding_switch: true,
            }),
            AdmittanceLaw::AclogOnly {
                inertia,
                damping,
                stiffness,
            } => ValidatedLaw::LogOnly(AcLogOnlyParams {
                inertia: spd6(inertia, E::Inertia)?,
                damping: spd6(damping, E::Damping)?,
                stiffness: spd6(stiffness, E::Stiffness)?,
            }),
            AdmittanceLaw::Acim {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            } => ValidatedLaw::Im(AcImParams {
                inertia: spd6(inertia, E::Inertia)?,
                damping: spd6(damping, E::Damping)?,
                stiffness_rotation: spd3(stiffness_rotation, E::StiffnessRotation)?,
                stiffness_translation: spd3(stiffness_translation, E::StiffnessTranslation)?,
            }),
        })
    }
}

/// The range every diagonal entry of a gain set sent while running must lie in
/// (`[supervisor.gain_bounds]`): `[min, max]` per key of `[admittance.law]`. ACLogOnly's
/// `stiffness` takes `stiffness_rotation`'s range for its first three entries and
/// `stiffness_translation`'s for the last three.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainBounds {
    /// `M_d`'s entries (kg m^2 for rotation, kg for translation).
    pub inertia: [f64; 2],
    /// `B_d`'s entries.
    pub damping: [f64; 2],
    /// `K_phi`'s entries (ACLogOnly: `K_d`'s first three).
    pub stiffness_rotation: [f64; 2],
    /// `K_p`'s entries (ACLogOnly: `K_d`'s last three).
    pub stiffness_translation: [f64; 2],
}

impl Default for GainBounds {
    /// Wide enough for every law of the thesis's experiments (E5-E11), narrow enough to refuse
    /// a typing slip of three orders of magnitude.
    fn default() -> Self {
        GainBounds {
            inertia: [0.01, 100.0],
            damping: [0.1, 10_000.0],
            stiffness_rotation: [0.01, 2_000.0],
            stiffness_translation: [0.1, 20_000.0],
        }
    }
}

/// A gain outside its [`GainBounds`]: the key, the entry (0-based), its value and the range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GainOutOfBounds {
    /// The key of `[admittance.law]`.
    pub key: &'static str,
    /// The entry of its diagonal (0-based).
    pub index: usize,
    /// The value given.
    pub value: f64,
    /// The range `[min, max]`.
    pub bounds: [f64; 2],
}

impl fmt::Display for GainOutOfBounds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}[{}] = {} is outside [{}, {}]",
            self.key, self.index, self.value, self.bounds[0], self.bounds[1]
        )
    }
}

impl std::error::Error for GainOutOfBounds {}

impl GainBounds {
    /// The key whose range is not `0 <= min < max`, both finite, if any.
    #[must_use]
    pub fn invalid_key(&self) -> Option<&'static str> {
        [
            ("inertia", self.inertia),
            ("damping", self.damping),
            ("stiffness_rotation", self.stiffness_rotation),
            ("stiffness_translation", self.stiffness_translation),
        ]
        .into_iter()
        .find(|(_, [lo, hi])| !(lo.is_finite() && hi.is_finite() && *lo >= 0.0 && lo < hi))
        .map(|(k, _)| k)
    }

    /// Whether every entry of `law` is within its range; the first one outside otherwise, in
    /// the order of the configuration.
    pub fn check(&self, law: &AdmittanceLaw) -> Result<(), GainOutOfBounds> {
        let within = |key: &'static str, v: &[f64], bounds: [f64; 2], offset: usize| match v
            .iter()
            .enumerate()
            .find(|(_, x)| !(**x >= bounds[0] && **x <= bounds[1]))
        {
            Some((i, x)) => Err(GainOutOfBounds {
                key,
                index: i + offset,
                value: *x,
                bounds,
            }),
            None => Ok(()),
        };
        match law {
            AdmittanceLaw::Aclog {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            }
            | AdmittanceLaw::Acim {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            } => {
                within("inertia", inertia, self.inertia, 0)?;
                within("damping", damping, self.damping, 0)?;
                within(
                    "stiffness_rotation",
                    stiffness_rotation,
                    self.stiffness_rotation,
                    0,
                )?;
                within(
                    "stiffness_translation",
                    stiffness_translation,
                    self.stiffness_translation,
                    0,
                )
            }
            AdmittanceLaw::AclogOnly {
                inertia,
                damping,
                stiffness,
            } => {
                within("inertia", inertia, self.inertia, 0)?;
                within("damping", damping, self.damping, 0)?;
                within("stiffness", &stiffness[..3], self.stiffness_rotation, 0)?;
                within("stiffness", &stiffness[3..], self.stiffness_translation, 3)
            }
        }
    }
}

#[cfg(test)]
mod bounds_tests {
    use super::*;

    #[test]
    fn bounds_refuse_the_first_entry_outside_and_name_it() {
        let b = GainBounds::default();
        assert_eq!(b.invalid_key(), None);
        assert_eq!(b.check(&AdmittanceLaw::default_aclog()), Ok(()));
        let AdmittanceLaw::Aclog {
            inertia, damping, ..
        } = AdmittanceLaw::default_aclog()
        else {
            unreachable!()
        };
        let law = AdmittanceLaw::Aclog {
            inertia,
            damping,
            stiffness_rotation: [20.0; 3],
            stiffness_translation: [20.0, 20.0, 50_000.0],
        };
        let e = b.check(&law).unwrap_err();
        assert_eq!(
            (e.key, e.index, e.value),
            ("stiffness_translation", 2, 50_000.0)
        );
        assert_eq!(
            e.to_string(),
            "stiffness_translation[2] = 50000 is outside [0.1, 20000]"
        );
        let only = AdmittanceLaw::AclogOnly {
            inertia: [1.0; 6],
            damping: [10.0; 6],
            stiffness: [10.0, 10.0, 10.0, 10.0, 10.0, 0.01],
        };
        let e = b.check(&only).unwrap_err();
        assert_eq!((e.key, e.index), ("stiffness", 5));
        let nan = AdmittanceLaw::AclogOnly {
            inertia: [f64::NAN; 6],
            damping: [10.0; 6],
            stiffness: [10.0; 6],
        };
        assert_eq!(b.check(&nan).unwrap_err().key, "inertia");
        let bad = GainBounds {
            damping: [5.0, 1.0],
            ..b
        };
        assert_eq!(bad.invalid_key(), Some("damping"));
    }
}
