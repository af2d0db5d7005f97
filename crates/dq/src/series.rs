//! The scalar functions of the half angle `theta = phi / 2` that the log, exp, `Q4`, `W^-1` and
//! their derivatives need, each accurate to a few ulps over `[0, pi]`: a Taylor series where the
//! closed form cancels (small `theta`), the closed form elsewhere. No 0/0 anywhere.

/// Taylor terms kept for `kappa` below [`KAPPA_SERIES_BELOW`]: the first neglected term is
/// `2e-21` relative to `kappa` at the switch-over.
const KAPPA_TERMS: usize = 9;
/// Below this `theta` the series of `kappa` is used; above it the closed form, whose
/// cancellation costs at most a factor 12 in relative error there (`1.3e-15`).
const KAPPA_SERIES_BELOW: f64 = 0.5;
/// Taylor terms kept for `kappa'/theta` below [`KAPPA_PRIME_SERIES_BELOW`]: the first neglected
/// term is below `1e-19` relative to the value at the switch-over.
const KAPPA_PRIME_TERMS: usize = 14;
const KAPPA_PRIME_SERIES_BELOW: f64 = 1.5;

/// `a_n = (-1)^n 2n / (2n+1)!`, `n = 1..`: `kappa(theta) = sum_n a_n theta^(2n-2)`.
const KAPPA: [f64; KAPPA_TERMS] = kappa_coefficients();

/// `b_n = a_n (2n - 2)`, `n = 2..`: `kappa'(theta)/theta = sum_n b_n theta^(2n-4)`.
const KAPPA_PRIME_OVER_THETA: [f64; KAPPA_PRIME_TERMS] = kappa_prime_coefficients();

const fn factorial(n: usize) -> f64 {
    let mut f = 1.0;
    let mut i = 2;
    while i <= n {
        f *= i as f64;
        i += 1;
    }
    f
}

const fn a_n(n: usize) -> f64 {
    let sign = if n.is_multiple_of(2) { 1.0 } else { -1.0 };
    sign * (2 * n) as f64 / factorial(2 * n + 1)
}

const fn kappa_coefficients() -> [f64; KAPPA_TERMS] {
    let mut c = [0.0; KAPPA_TERMS];
    let mut i = 0;
    while i < KAPPA_TERMS {
        c[i] = a_n(i + 1);
        i += 1;
    }
    c
}

const fn kappa_prime_coefficients() -> [f64; KAPPA_PRIME_TERMS] {
    let mut c = [0.0; KAPPA_PRIME_TERMS];
    let mut i = 0;
    while i < KAPPA_PRIME_TERMS {
        let n = i + 2;
        c[i] = a_n(n) * (2 * n - 2) as f64;
        i += 1;
    }
    c
}

/// Horner evaluation of `sum_i c[i] t^i`.
#[inline]
fn horner<const N: usize>(c: &[f64; N], t: f64) -> f64 {
    let mut acc = 0.0;
    for ci in c.iter().rev() {
        acc = acc * t + ci;
    }
    acc
}

/// `Theta = sin(theta) / theta` (3.16), `1` at `theta = 0`.
#[inline]
pub(crate) fn sinc(theta: f64) -> f64 {
    if theta.abs() < 1e-4 {
        let t2 = theta * theta;
        1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
    } else {
        theta.sin() / theta
    }
}

/// `kappa = (cos theta - sin theta / theta) / theta^2 = Gamma / theta^2` (3.15), `-1/3` at 0.
///
/// `Q4`'s lower block is `Theta I + kappa u u^T` with `u = n theta`, which needs no axis.
#[inline]
#[cfg(test)]
pub(crate) fn kappa(theta: f64) -> f64 {
    kappa_given(theta, theta.cos(), sinc(theta))
}

/// [`kappa`] from `cos theta` and `Theta` already at hand (for a unit `r`, `cos theta = Re r`
/// and `Theta = |Im r| / theta`), so that most of the range needs no trigonometric call.
#[inline]
pub(crate) fn kappa_given(theta: f64, cos_theta: f64, sinc_theta: f64) -> f64 {
    if theta.abs() < KAPPA_SERIES_BELOW {
        horner(&KAPPA, theta * theta)
    } else {
        (cos_theta - sinc_theta) / (theta * theta)
    }
}

/// `kappa'(theta) / theta = (3 sin theta - 3 theta cos theta - theta^2 sin theta) / theta^5`,
/// `1/15` at 0. It gives `d kappa / dt = (kappa'/theta) (u . du)` without an axis.
#[inline]
pub(crate) fn kappa_prime_over_theta(theta: f64) -> f64 {
    if theta.abs() < KAPPA_PRIME_SERIES_BELOW {
        horner(&KAPPA_PRIME_OVER_THETA, theta * theta)
    } else {
        let (s, c) = theta.sin_cos();
        let t2 = theta * theta;
        (3.0 * s - 3.0 * theta * c - t2 * s) / (t2 * t2 * theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both branches must agree where they meet (the series is truncated, the closed form
    /// cancels; at the switch-over neither is bad).
    #[test]
    fn branches_meet_continuously() {
        for &(f, at) in &[
            (kappa as fn(f64) -> f64, KAPPA_SERIES_BELOW),
            (
                kappa_prime_over_theta as fn(f64) -> f64,
                KAPPA_PRIME_SERIES_BELOW,
            ),
            (sinc as fn(f64) -> f64, 1e-4),
        ] {
            let below = f(at * (1.0 - 1e-15));
            let above = f(at * (1.0 + 1e-15));
            assert!(
                (below - above).abs() <= 1e-14 * above.abs(),
                "{below} vs {above} at {at}"
            );
        }
    }

    #[test]
    fn limits_at_zero() {
        assert_eq!(sinc(0.0), 1.0);
        assert!((kappa(0.0) + 1.0 / 3.0).abs() < 1e-17);
        assert!((kappa_prime_over_theta(0.0) - 1.0 / 15.0).abs() < 1e-17);
    }

    #[test]
    fn kappa_prime_is_the_derivative_of_kappa() {
        for &t in &[0.01, 0.3, 0.9, 1.2, 1.7, 2.5, 3.1] {
            let h = 1e-5;
            let fd = (kappa(t + h) - kappa(t - h)) / (2.0 * h);
            assert!(
                (fd - t * kappa_prime_over_theta(t)).abs() < 1e-9,
                "theta {t}"
            );
        }
    }
}
