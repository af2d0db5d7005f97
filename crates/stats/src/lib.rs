//! The statistical tests of the thesis's comparisons (sections 5.3-5.5), implemented once:
//! Kruskal-Wallis, the Wilcoxon rank-sum (Mann-Whitney) test with ties, pairwise comparisons
//! with Bonferroni or Holm correction, Welch's two-sample t-test, and Fligner-Killeen's test of
//! homogeneity of variances. The distribution functions come from `statrs`.
//!
//! Each test matches SciPy's (`scipy.stats.kruskal`, `mannwhitneyu(..., use_continuity=True,
//! method="asymptotic")`, `ttest_ind(..., equal_var=False)`, `fligner(..., center="median")`)
//! and R's `p.adjust` for the corrections; `tests/fixtures/` holds SciPy's answers
//! (`tools/reference/gen_stats_fixtures.py`).

use core::fmt;

use statrs::distribution::{ChiSquared, ContinuousCDF, Normal, StudentsT};

/// Why a test could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatsError {
    /// Too few groups or observations for the test.
    TooFewObservations,
    /// An observation is NaN or infinite.
    NotFinite,
    /// Every observation is equal: the statistic is undefined.
    NoVariation,
}

impl fmt::Display for StatsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StatsError::TooFewObservations => {
                write!(f, "too few groups or observations for the test")
            }
            StatsError::NotFinite => write!(f, "an observation is not finite"),
            StatsError::NoVariation => write!(f, "every observation is equal"),
        }
    }
}

impl std::error::Error for StatsError {}

/// A test's statistic and two-sided p-value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TestResult {
    /// The statistic (H, U, t, or the Fligner-Killeen chi-square).
    pub statistic: f64,
    /// The p-value.
    pub p_value: f64,
}

fn check(groups: &[&[f64]], min_groups: usize, min_each: usize) -> Result<(), StatsError> {
    if groups.len() < min_groups || groups.iter().any(|g| g.len() < min_each) {
        return Err(StatsError::TooFewObservations);
    }
    if groups.iter().flat_map(|g| g.iter()).any(|v| !v.is_finite()) {
        return Err(StatsError::NotFinite);
    }
    Ok(())
}

/// The average ranks (1-based) of `values`, ties sharing the mean of their ranks, and the sum
/// of `t^3 - t` over the tie groups.
#[must_use]
pub fn ranks(values: &[f64]) -> (Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut out = vec![0.0; values.len()];
    let mut ties = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && values[order[j]] == values[order[i]] {
            j += 1;
        }
        let rank = (i + j + 1) as f64 / 2.0; // mean of i+1 ..= j
        for &k in &order[i..j] {
            out[k] = rank;
        }
        let t = (j - i) as f64;
        ties += t * t * t - t;
        i = j;
    }
    (out, ties)
}

fn chi2_sf(x: f64, df: f64) -> f64 {
    match ChiSquared::new(df) {
        Ok(d) => d.sf(x),
        Err(_) => f64::NAN,
    }
}

fn normal_sf(z: f64) -> f64 {
    match Normal::new(0.0, 1.0) {
        Ok(d) => d.sf(z),
        Err(_) => f64::NAN,
    }
}

/// Kruskal-Wallis H test with the tie correction; p from chi-square with `k - 1` degrees of
/// freedom.
pub fn kruskal_wallis(groups: &[&[f64]]) -> Result<TestResult, StatsError> {
    check(groups, 2, 1)?;
    let all: Vec<f64> = groups.iter().flat_map(|g| g.iter().copied()).collect();
    let n = all.len() as f64;
    let (r, ties) = ranks(&all);
    let correction = 1.0 - ties / (n * n * n - n);
    if correction <= 0.0 {
        return Err(StatsError::NoVariation);
    }
    let mut start = 0;
    let mut sum = 0.0;
    for g in groups {
        let rs: f64 = r[start..start + g.len()].iter().sum();
        sum += rs * rs / g.len() as f64;
        start += g.len();
    }
    let h = (12.0 / (n * (n + 1.0)) * sum - 3.0 * (n + 1.0)) / correction;
    Ok(TestResult {
        statistic: h,
        p_value: chi2_sf(h, (groups.len() - 1) as f64),
    })
}

/// The Wilcoxon rank-sum (Mann-Whitney U) test, two-sided, by the normal approximation with the
/// tie and continuity corrections. The statistic is `max(U_x, U_y)`.
pub fn wilcoxon_rank_sum(x: &[f64], y: &[f64]) -> Result<TestResult, StatsError> {
    check(&[x, y], 2, 1)?;
    let (n1, n2) = (x.len() as f64, y.len() as f64);
    let all: Vec<f64> = x.iter().chain(y).copied().collect();
    let (r, ties) = ranks(&all);
    let r1: f64 = r[..x.len()].iter().sum();
    let u1 = r1 - n1 * (n1 + 1.0) / 2.0;
    let u = u1.max(n1 * n2 - u1);
    let n = n1 + n2;
    let s = (n1 * n2 / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)))).sqrt();
    if s == 0.0 {
        return Err(StatsError::NoVariation);
    }
    let z = (u - n1 * n2 / 2.0 - 0.5) / s;
    Ok(TestResult {
        statistic: u,
        p_value: (2.0 * normal_sf(z)).min(1.0),
    })
}

/// Welch's two-sample t-test (unequal variances), two-sided; returns `(result, degrees of
/// freedom)`.
pub fn welch_t_test(x: &[f64], y: &[f64]) -> Result<(TestResult, f64), StatsError> {
    check(&[x, y], 2, 2)?;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let var =
        |v: &[f64], m: f64| v.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (v.len() - 1) as f64;
    let (mx, my) = (mean(x), mean(y));
    let (vx, vy) = (var(x, mx) / x.len() as f64, var(y, my) / y.len() as f64);
    let se2 = vx + vy;
    if se2 == 0.0 {
        return Err(StatsError::NoVariation);
    }
    let t = (mx - my) / se2.sqrt();
    let df = se2 * se2 / (vx * vx / (x.len() - 1) as f64 + vy * vy / (y.len() - 1) as f64);
    let p = match StudentsT::new(0.0, 1.0, df) {
        Ok(d) => 2.0 * d.sf(t.abs()),
        Err(_) => f64::NAN,
    };
    Ok((
        TestResult {
            statistic: t,
            p_value: p.min(1.0),
        },
        df,
    ))
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Fligner-Killeen's test of homogeneity of variances (median-centred): the absolute deviations
/// from each group's median, ranked over all groups, scored by the normal quantile
/// `Phi^-1((1 + rank / (N + 1)) / 2)`; p from chi-square with `k - 1` degrees of freedom.
pub fn fligner_killeen(groups: &[&[f64]]) -> Result<TestResult, StatsError> {
    check(groups, 2, 1)?;
    let dev: Vec<f64> = groups
        .iter()
        .flat_map(|g| {
            let m = median(g);
            g.iter().map(move |v| (v - m).abs())
        })
        .collect();
    let n = dev.len() as f64;
    let (r, _) = ranks(&dev);
    let normal = Normal::new(0.0, 1.0).map_err(|_| StatsError::NoVariation)?;
    let a: Vec<f64> = r
        .iter()
        .map(|ri| normal.inverse_cdf(ri / (2.0 * (n + 1.0)) + 0.5))
        .collect();
    let abar = a.iter().sum::<f64>() / n;
    let var = a.iter().map(|v| (v - abar) * (v - abar)).sum::<f64>() / (n - 1.0);
    if var == 0.0 {
        return Err(StatsError::NoVariation);
    }
    let mut start = 0;
    let mut x2 = 0.0;
    for g in groups {
        let m = a[start..start + g.len()].iter().sum::<f64>() / g.len() as f64;
        x2 += g.len() as f64 * (m - abar) * (m - abar);
        start += g.len();
    }
    let stat = x2 / var;
    Ok(TestResult {
        statistic: stat,
        p_value: chi2_sf(stat, (groups.len() - 1) as f64),
    })
}

/// How to correct p-values for multiple comparisons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Correction {
    /// None.
    None,
    /// Bonferroni: `min(1, m p)`.
    Bonferroni,
    /// Holm's step-down (as R's `p.adjust(method = "holm")`).
    Holm,
}

/// The p-values corrected for `p.len()` comparisons.
#[must_use]
pub fn adjust(p: &[f64], correction: Correction) -> Vec<f64> {
    let m = p.len() as f64;
    match correction {
        Correction::None => p.to_vec(),
        Correction::Bonferroni => p.iter().map(|v| (v * m).min(1.0)).collect(),
        Correction::Holm => {
            let mut order: Vec<usize> = (0..p.len()).collect();
            order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
            let mut out = vec![0.0; p.len()];
            let mut running: f64 = 0.0;
            for (i, &k) in order.iter().enumerate() {
                running = running.max(((m - i as f64) * p[k]).min(1.0));
                out[k] = running;
            }
            out
        }
    }
}

/// Pairwise Wilcoxon rank-sum tests between every two groups (as R's `pairwise.wilcox.test`),
/// corrected: `(i, j, p)` for `i < j`.
pub fn pairwise_wilcoxon(
    groups: &[&[f64]],
    correction: Correction,
) -> Result<Vec<(usize, usize, f64)>, StatsError> {
    let mut pairs = Vec::new();
    for i in 0..groups.len() {
        for j in (i + 1)..groups.len() {
            pairs.push((i, j, wilcoxon_rank_sum(groups[i], groups[j])?.p_value));
        }
    }
    let p: Vec<f64> = pairs.iter().map(|t| t.2).collect();
    let adj = adjust(&p, correction);
    Ok(pairs
        .into_iter()
        .zip(adj)
        .map(|((i, j, _), a)| (i, j, a))
        .collect())
}
