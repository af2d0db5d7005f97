//! The Moore-Penrose pseudo-inverse on preallocated storage, by one-sided Jacobi SVD
//! (Hestenes): accurate for the small, rank-deficient matrices of the kinematic controllers
//! (`N` is 8 x n of rank 6 at most) and free of allocation once built.

use nalgebra::{DMatrix, DVector};

/// Working memory to apply `A^+` for an `m x n` matrix `A`.
#[derive(Clone, Debug)]
pub struct Pinv {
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
        Pinv {
            u: DMatrix::zeros(m, n),
            v: DMatrix::zeros(n, n),
            sigma: DVector::zeros(n),
            tmp: DVector::zeros(n),
            rank_tolerance,
        }
    }

    /// Factorizes `a` (`m x n`): `a V = U diag(sigma)`.
    pub fn factor(&mut self, a: &DMatrix<f64>) {
        let (m, n) = (a.nrows(), a.ncols());
        self.u.copy_from(a);
        self.v.fill(0.0);
        for i in 0..n {
            self.v[(i, i)] = 1.0;
        }
        for _sweep in 0..60 {
            let mut rotated = false;
            for p in 0..n {
                for q in (p + 1)..n {
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for i in 0..m {
                        let (up, uq) = (self.u[(i, p)], self.u[(i, q)]);
                        alpha += up * up;
                        beta += uq * uq;
                        gamma += up * uq;
                    }
                    if gamma == 0.0 || gamma.abs() <= 1e-15 * (alpha * beta).sqrt() {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for i in 0..m {
                        let (up, uq) = (self.u[(i, p)], self.u[(i, q)]);
                        self.u[(i, p)] = c * up - s * uq;
                        self.u[(i, q)] = s * up + c * uq;
                    }
                    for i in 0..n {
                        let (vp, vq) = (self.v[(i, p)], self.v[(i, q)]);
                        self.v[(i, p)] = c * vp - s * vq;
                        self.v[(i, q)] = s * vp + c * vq;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        for j in 0..n {
            let mut s = 0.0;
            for i in 0..m {
                s += self.u[(i, j)] * self.u[(i, j)];
            }
            self.sigma[j] = s.sqrt();
        }
    }

    /// The singular values of the last factorization (unordered).
    #[must_use]
    pub fn singular_values(&self) -> &DVector<f64> {
        &self.sigma
    }

    /// `out = A^+ b` for the last factorized `A`.
    pub fn solve(&mut self, b: &[f64], out: &mut [f64]) {
        let (m, n) = (self.u.nrows(), self.u.ncols());
        let smax = self.sigma.iter().copied().fold(0.0, f64::max);
        let cut = self.rank_tolerance * smax;
        for j in 0..n {
            let s = self.sigma[j];
            self.tmp[j] = if s > cut && s > 0.0 {
                let d: f64 = b.iter().take(m).enumerate().map(|(i, bi)| self.u[(i, j)] * bi).sum();
                d / (s * s)
            } else {
                0.0
            };
        }
        for (k, o) in out.iter_mut().enumerate().take(n) {
            let mut acc = 0.0;
            for j in 0..n {
                acc += self.v[(k, j)] * self.tmp[j];
            }
            *o = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_nalgebra_pseudo_inverse_on_a_rank_deficient_matrix() {
        // 8 x 7 of rank 5: a product of pseudo-random 8 x 5 and 5 x 7 factors
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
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
    }
}
