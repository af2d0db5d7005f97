//! Small dense linear algebra in place, on preallocated storage (nalgebra's dynamic
//! decompositions return new matrices, which would allocate per call): Cholesky factor and
//! solve, and the symmetric eigen-decomposition by Jacobi rotations.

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
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> Result<(), NotPositiveDefinite> {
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
pub fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DVector<f64>) {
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

/// The eigen-decomposition of the symmetric `a` (destroyed) by cyclic Jacobi rotations:
/// `values` descending, `vectors` the matching orthonormal eigenvectors as columns. For a
/// symmetric positive definite matrix these are its singular values and vectors, at a third of
/// the cost of a general SVD.
pub fn symmetric_eigen_in_place(
    a: &mut DMatrix<f64>,
    vectors: &mut DMatrix<f64>,
    values: &mut DVector<f64>,
) {
    let n = a.nrows();
    vectors.fill(0.0);
    for i in 0..n {
        vectors[(i, i)] = 1.0;
    }
    for _sweep in 0..64 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for p in 0..n {
            diag += a[(p, p)] * a[(p, p)];
            for q in (p + 1)..n {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                let tau = (aqq - app) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                // A' = J^T A J on the symmetric A: columns p and q (contiguous), mirrored into
                // rows p and q, and the 2 x 2 block in closed form (a'_pq = 0)
                {
                    let data = a.as_mut_slice();
                    let (head, tail) = data.split_at_mut(q * n);
                    let (cp, cq) = (&mut head[p * n..(p + 1) * n], &mut tail[..n]);
                    for k in 0..n {
                        if k == p || k == q {
                            continue;
                        }
                        let (akp, akq) = (cp[k], cq[k]);
                        cp[k] = c * akp - s * akq;
                        cq[k] = s * akp + c * akq;
                    }
                }
                for k in 0..n {
                    if k == p || k == q {
                        continue;
                    }
                    a[(p, k)] = a[(k, p)];
                    a[(q, k)] = a[(k, q)];
                }
                a[(p, p)] = c * c * app - 2.0 * c * s * apq + s * s * aqq;
                a[(q, q)] = s * s * app + 2.0 * c * s * apq + c * c * aqq;
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
                let v = vectors.as_mut_slice();
                let (head, tail) = v.split_at_mut(q * n);
                let (vp, vq) = (&mut head[p * n..(p + 1) * n], &mut tail[..n]);
                for (x, y) in vp.iter_mut().zip(vq.iter_mut()) {
                    let (a0, b0) = (*x, *y);
                    *x = c * a0 - s * b0;
                    *y = s * a0 + c * b0;
                }
            }
        }
    }
    for i in 0..n {
        values[i] = a[(i, i)];
    }
    // selection sort, descending, moving the eigenvector columns along
    for i in 0..n {
        let mut best = i;
        for j in (i + 1)..n {
            if values[j] > values[best] {
                best = j;
            }
        }
        if best != i {
            values.swap_rows(i, best);
            vectors.swap_columns(i, best);
        }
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
        let mut vectors = DMatrix::zeros(4, 4);
        symmetric_eigen_in_place(&mut a, &mut vectors, &mut ev);
        let mut reference: Vec<f64> = b.symmetric_eigenvalues().iter().copied().collect();
        reference.sort_by(|x, y| y.total_cmp(x));
        for (e, r) in ev.iter().zip(&reference) {
            assert!((e - r).abs() < 1e-13, "{e} vs {r}");
        }
        let mut bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(cholesky_in_place(&mut bad).unwrap_err().index, 1);
    }
}
