//! Small dense linear algebra in place, on preallocated storage (nalgebra's dynamic
//! decompositions return new matrices, which would allocate per call).

use nalgebra::{DMatrix, DVector};

/// The matrix is not (numerically) positive definite: pivot `index` was `pivot`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotPositiveDefinite {
    /// Row of the failing pivot (0-based).
    pub index: usize,
    /// The pivot's value before the square root.
    pub pivot: f64,
}

impl core::fmt::Display for NotPositiveDefinite {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "the matrix is not positive definite (pivot {} is {})",
            self.index, self.pivot
        )
    }
}

impl std::error::Error for NotPositiveDefinite {}

/// Overwrites the lower triangle of the symmetric `a` with its Cholesky factor `L`
/// (`a = L L^T`); the upper triangle is left as it was.
pub(crate) fn cholesky_in_place(a: &mut DMatrix<f64>) -> Result<(), NotPositiveDefinite> {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return Err(NotPositiveDefinite { index: j, pivot: d });
        }
        let ljj = d.sqrt();
        a[(j, j)] = ljj;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / ljj;
        }
    }
    Ok(())
}

/// Solves `L L^T x = b` in place (`b` becomes `x`), `L` the lower triangle of `l`.
pub(crate) fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// The eigenvalues of the symmetric `a` (destroyed) by cyclic Jacobi rotations, written to
/// `out` in descending order. Jacobi is accurate to high relative precision for positive
/// definite matrices, which the condition number of an ill-conditioned `M(q)` needs.
pub(crate) fn symmetric_eigenvalues_in_place(a: &mut DMatrix<f64>, out: &mut DVector<f64>) {
    let n = a.nrows();
    for _sweep in 0..64 {
        let mut off = 0.0;
        for p in 0..n {
            for q in (p + 1)..n {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        let diag: f64 = (0..n).map(|i| a[(i, i)] * a[(i, i)]).sum();
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let app = a[(p, p)];
                let aqq = a[(q, q)];
                let tau = (aqq - app) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                for k in 0..n {
                    let akp = a[(k, p)];
                    let akq = a[(k, q)];
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = a[(p, k)];
                    let aqk = a[(q, k)];
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
    }
    for i in 0..n {
        out[i] = a[(i, i)];
    }
    // insertion sort, descending (n is small)
    for i in 1..n {
        let v = out[i];
        let mut j = i;
        while j > 0 && out[j - 1] < v {
            out[j] = out[j - 1];
            j -= 1;
        }
        out[j] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_eigenvalues_match_nalgebra() {
        let b = DMatrix::from_row_slice(
            4,
            4,
            &[
                4.0, 1.0, 0.5, 0.2, 1.0, 3.0, 0.1, 0.3, 0.5, 0.1, 2.0, 0.4, 0.2, 0.3, 0.4, 1.0,
            ],
        );
        let mut l = b.clone();
        cholesky_in_place(&mut l).unwrap();
        let rhs = DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0]);
        let mut x = rhs.clone();
        cholesky_solve_in_place(&l, &mut x);
        assert!((&b * &x - &rhs).amax() < 1e-14);
        let mut a = b.clone();
        let mut ev = DVector::zeros(4);
        symmetric_eigenvalues_in_place(&mut a, &mut ev);
        let mut reference: Vec<f64> = b.symmetric_eigenvalues().iter().copied().collect();
        reference.sort_by(|x, y| y.total_cmp(x));
        for (e, r) in ev.iter().zip(&reference) {
            assert!((e - r).abs() < 1e-13, "{e} vs {r}");
        }
        let mut bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(cholesky_in_place(&mut bad).unwrap_err().index, 1);
    }
}
