//! The Moore-Penrose pseudo-inverse on preallocated storage, by one-sided Jacobi SVD
//! (Hestenes): accurate for the small, rank-deficient matrices of the kinematic controllers
//! (`N` is 8 x n of rank 6 at most) and free of allocation once built.

use nalgebra::{DMatrix, DVector};

/// Working memory to apply `A^+` for an `m x n` matrix `A`. A wide `A` (`m < n`) is factorized
/// through its transpose, so the Jacobi rotations act on the fewer columns.
#[derive(Clone, Debug)]
pub struct Pinv {
    transposed: bool,
    u: DMatrix<f64>,
    v: DMatrix<f64>,
    sigma: DVector<f64>,
    tmp: DVector<f64>,
    /// Singular values below `rank_tolerance * sigma_max` count as zero.
    pub rank_tolerance: f64,
}

impl Pinv {
    /// Storage for `m x n` matrices.
    #[must_use]
    pub fn new(m: usize, n: usize, rank_tolerance: f64) -> Pinv {
        let transposed = m < n;
        let (r, c) = if transposed { (n, m) } else { (m, n) };
        Pinv {
            transposed,
            u: DMatrix::zeros(r, c),
            v: DMatrix::zeros(c, c),
            sigma: DVector::zeros(c),
            tmp: DVector::zeros(c),
            rank_tolerance,
        }
    }

    /// Factorizes `a` (`m x n`): `B V = U`, `B = a` (or `a^T` when wide), `U`'s columns
    /// orthogonal with norms `sigma`.
    pub fn factor(&mut self, a: &DMatrix<f64>) {
        if self.transposed {
            self.u.tr_copy_from(a);
        } else {
            self.u.copy_from(a);
        }
        let (m, n) = (self.u.nrows(), self.u.ncols());
        self.v.fill(0.0);
        for i in 0..n {
            self.v[(i, i)] = 1.0;
        }
        // column-major storage: column j of U is u[j m .. (j + 1) m]
        let u = self.u.as_mut_slice();
        let v = self.v.as_mut_slice();
        for _sweep in 0..60 {
            let mut rotated = false;
            for p in 0..n {
                for q in (p + 1)..n {
                    let (head, tail) = u.split_at_mut(q * m);
                    let (up, uq) = (&mut head[p * m..(p + 1) * m], &mut tail[..m]);
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for (x, y) in up.iter().zip(uq.iter()) {
                        alpha += x * x;
                        beta += y * y;
                        gamma += x * y;
                    }
                    if gamma == 0.0 || gamma.abs() <= 1e-15 * (alpha * beta).sqrt() {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for (x, y) in up.iter_mut().zip(uq.iter_mut()) {
                        let (a, b) = (*x, *y);
                        *x = c * a - s * b;
                        *y = s * a + c * b;
                    }
                    let (head, tail) = v.split_at_mut(q * n);
                    let (vp, vq) = (&mut head[p * n..(p + 1) * n], &mut tail[..n]);
                    for (x, y) in vp.iter_mut().zip(vq.iter_mut()) {
                        let (a, b) = (*x, *y);
                        *x = c * a - s * b;
                        *y = s * a + c * b;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        for j in 0..n {
            let col = &u[j * m..(j + 1) * m];
            self.sigma[j] = col.iter().map(|x| x * x).sum::<f64>().sqrt();
        }
    }

    /// The singular values of the last factorization (unordered).
    #[must_use]
    pub fn singular_values(&self) -> &DVector<f64> {
        &self.sigma
    }

    /// `out = A^+ b` for the last factorized `A` (`b` of length `m`, `out` of length `n`).
    ///
    /// With `B V = U` and `U = W diag(sigma)`, `W` orthonormal: for `B = A`, `A^+ = V
    /// diag(1/sigma^2) U^T`; for `B = A^T`, `A^+ = U diag(1/sigma^2) V^T`.
    pub fn solve(&mut self, b: &[f64], out: &mut [f64]) {
        let (rows, cols) = (self.u.nrows(), self.u.ncols());
        let smax = self.sigma.iter().copied().fold(0.0, f64::max);
        let cut = self.rank_tolerance * smax;
        for j in 0..cols {
            let s = self.sigma[j];
            self.tmp[j] = if s > cut && s > 0.0 {
                let d: f64 = if self.transposed {
                    b.iter()
                        .take(cols)
                        .enumerate()
                        .map(|(i, bi)| self.v[(i, j)] * bi)
                        .sum()
                } else {
                    b.iter()
                        .take(rows)
                        .enumerate()
                        .map(|(i, bi)| self.u[(i, j)] * bi)
                        .sum()
                };
                d / (s * s)
            } else {
                0.0
            };
        }
        let (basis, len) = if self.transposed {
            (&self.u, rows)
        } else {
            (&self.v, cols)
        };
        for (k, o) in out.iter_mut().enumerate().take(len) {
            let mut acc = 0.0;
            for j in 0..cols {
                acc += basis[(k, j)] * self.tmp[j];
            }
            *o = acc;
        }
    }
}

pub use model::linalg::symmetric_eigen_in_place;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_decomposition_reconstructs_the_matrix() {
        let b = DMatrix::from_fn(5, 5, |i, j| {
            ((i * 3 + j * 7) % 5) as f64 + if i == j { 6.0 } else { 0.0 }
        });
        let m = &b + b.transpose();
        let mut a = m.clone();
        let mut v = DMatrix::zeros(5, 5);
        let mut w = DVector::zeros(5);
        symmetric_eigen_in_place(&mut a, &mut v, &mut w);
        let back = &v * DMatrix::from_diagonal(&w) * v.transpose();
        assert!((back - &m).amax() < 1e-12);
        assert!(w.iter().zip(w.iter().skip(1)).all(|(a, b)| a >= b));
        assert!((v.transpose() * &v - DMatrix::identity(5, 5)).amax() < 1e-13);
    }

    #[test]
    fn matches_nalgebra_pseudo_inverse_on_a_rank_deficient_matrix() {
        // 8 x 7 of rank 5: a product of pseudo-random 8 x 5 and 5 x 7 factors
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let f = DMatrix::from_fn(8, 5, |_, _| rnd());
        let g = DMatrix::from_fn(5, 7, |_, _| rnd());
        let a = f * g;
        let mut p = Pinv::new(8, 7, 1e-10);
        p.factor(&a);
        let b: Vec<f64> = (0..8).map(|i| (i as f64).sin()).collect();
        let mut x = vec![0.0; 7];
        p.solve(&b, &mut x);
        let reference = a.clone().pseudo_inverse(1e-10).unwrap() * DVector::from_vec(b);
        for (xi, ri) in x.iter().zip(reference.iter()) {
            assert!((xi - ri).abs() < 1e-10, "{xi} vs {ri}");
        }
        let rank = p.singular_values().iter().filter(|s| **s > 1e-10).count();
        assert_eq!(rank, 5);
        // a wide matrix goes through its transpose
        let w = a.transpose();
        let mut pw = Pinv::new(7, 8, 1e-10);
        pw.factor(&w);
        let bw: Vec<f64> = (0..7).map(|i| (i as f64 * 0.7).cos()).collect();
        let mut xw = vec![0.0; 8];
        pw.solve(&bw, &mut xw);
        let reference = w.clone().pseudo_inverse(1e-10).unwrap() * DVector::from_vec(bw);
        for (xi, ri) in xw.iter().zip(reference.iter()) {
            assert!((xi - ri).abs() < 1e-10, "wide: {xi} vs {ri}");
        }
    }
}
