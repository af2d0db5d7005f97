//! The admittance law as written in the cell's configuration (`[admittance.law]`): which law,
//! with its gains as diagonals.

use serde::{Deserialize, Serialize};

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
