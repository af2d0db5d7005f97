//! Validated controller parameters. Each type checks its invariant once, at construction
//! (`try_new`, or deserialization through `TryFrom`), and refuses otherwise with the reason;
//! controllers can then rely on it in `step`.

use core::fmt;

use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// Why a parameter was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamError {
    /// A number is NaN or infinite.
    NotFinite {
        /// Which entry (row, column).
        at: (usize, usize),
    },
    /// The matrix is not symmetric.
    NotSymmetric {
        /// The largest `|A - A^T|` entry.
        asymmetry: f64,
    },
    /// The matrix is not positive definite.
    NotPositiveDefinite {
        /// Its smallest eigenvalue.
        smallest_eigenvalue: f64,
    },
    /// The array of rows has the wrong shape.
    WrongShape {
        /// Rows x columns expected.
        expected: (usize, usize),
        /// What was given (rows, and the length of the first bad row).
        got: (usize, usize),
    },
    /// A scalar is out of its range.
    OutOfRange {
        /// The value.
        value: f64,
        /// What it must be.
        must_be: &'static str,
    },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::NotFinite { at } => {
                write!(f, "entry ({}, {}) is not a finite number", at.0, at.1)
            }
            ParamError::NotSymmetric { asymmetry } => {
                write!(
                    f,
                    "the matrix is not symmetric (|A - A^T| reaches {asymmetry:e})"
                )
            }
            ParamError::NotPositiveDefinite {
                smallest_eigenvalue,
            } => write!(
                f,
                "the matrix is not positive definite (smallest eigenvalue {smallest_eigenvalue:e})"
            ),
            ParamError::WrongShape { expected, got } => write!(
                f,
                "expected a {}x{} array of rows, got {} rows (or a row of {})",
                expected.0, expected.1, got.0, got.1
            ),
            ParamError::OutOfRange { value, must_be } => write!(f, "{value} must be {must_be}"),
        }
    }
}

impl std::error::Error for ParamError {}

/// A symmetric positive definite `N x N` matrix (an inertia, a damping, a stiffness, a gain).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Vec<f64>>", into = "Vec<Vec<f64>>")]
pub struct SpdMatrix<const N: usize>(SMatrix<f64, N, N>);

/// 3 x 3 symmetric positive definite.
pub type Spd3 = SpdMatrix<3>;
/// 6 x 6 symmetric positive definite.
pub type Spd6 = SpdMatrix<6>;

impl<const N: usize> SpdMatrix<N> {
    /// `m` itself, when finite, symmetric (to `1e-12` relative) and positive definite.
    pub fn try_new(m: SMatrix<f64, N, N>) -> Result<Self, ParamError> {
        for r in 0..N {
            for c in 0..N {
                if !m[(r, c)].is_finite() {
                    return Err(ParamError::NotFinite { at: (r, c) });
                }
            }
        }
        let asym = (m - m.transpose()).amax();
        if asym > 1e-12 * m.amax().max(1.0) {
            return Err(ParamError::NotSymmetric { asymmetry: asym });
        }
        let sym = (m + m.transpose()) * 0.5;
        // validation runs once, at construction: a dynamic copy keeps the bounds simple
        let dynamic = nalgebra::DMatrix::from_iterator(N, N, sym.iter().copied());
        let smallest = dynamic
            .clone()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if smallest <= 0.0 || dynamic.cholesky().is_none() {
            return Err(ParamError::NotPositiveDefinite {
                smallest_eigenvalue: smallest,
            });
        }
        Ok(SpdMatrix(sym))
    }

    /// `a I`, for `a > 0`.
    pub fn scaled_identity(a: f64) -> Result<Self, ParamError> {
        Self::try_new(SMatrix::<f64, N, N>::identity() * a)
    }

    /// `diag(d)`, every entry positive.
    pub fn diagonal(d: [f64; N]) -> Result<Self, ParamError> {
        Self::try_new(SMatrix::<f64, N, N>::from_diagonal(&d.into()))
    }

    /// The matrix.
    #[inline]
    #[must_use]
    pub fn matrix(&self) -> &SMatrix<f64, N, N> {
        &self.0
    }
}

impl SpdMatrix<6> {
    /// The inverse, which exists: the matrix is symmetric positive definite.
    #[must_use]
    pub fn inverse(&self) -> SMatrix<f64, 6, 6> {
        // validated positive definite: the Cholesky factorization succeeds
        self.0
            .cholesky()
            .map(|c| c.inverse())
            .unwrap_or_else(SMatrix::<f64, 6, 6>::identity)
    }
}

impl<const N: usize> TryFrom<Vec<Vec<f64>>> for SpdMatrix<N> {
    type Error = ParamError;
    fn try_from(rows: Vec<Vec<f64>>) -> Result<Self, ParamError> {
        if rows.len() != N {
            return Err(ParamError::WrongShape {
                expected: (N, N),
                got: (rows.len(), rows.first().map_or(0, Vec::len)),
            });
        }
        let mut m = SMatrix::<f64, N, N>::zeros();
        for (r, row) in rows.iter().enumerate() {
            if row.len() != N {
                return Err(ParamError::WrongShape {
                    expected: (N, N),
                    got: (rows.len(), row.len()),
                });
            }
            for (c, v) in row.iter().enumerate() {
                m[(r, c)] = *v;
            }
        }
        Self::try_new(m)
    }
}

impl<const N: usize> From<SpdMatrix<N>> for Vec<Vec<f64>> {
    fn from(m: SpdMatrix<N>) -> Vec<Vec<f64>> {
        (0..N)
            .map(|r| (0..N).map(|c| m.0[(r, c)]).collect())
            .collect()
    }
}

/// A finite number `> 0`.
pub fn positive(value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError::OutOfRange {
            value,
            must_be: "a finite number > 0",
        })
    }
}
