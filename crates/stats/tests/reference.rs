//! The tests against SciPy's answers (`tools/reference/gen_stats_fixtures.py`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use serde_json::Value;
use stats::{
    Correction, adjust, fligner_killeen, kruskal_wallis, pairwise_wilcoxon, welch_t_test,
    wilcoxon_rank_sum,
};

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Statistics to 1e-10; p-values to 1e-8 relative (the distribution functions of statrs and
/// SciPy differ in the last digits, 5e-11 at most in these cases).
fn close(a: f64, b: f64, what: &str) {
    let tol = if what.contains(" p")
        || what.contains("pairwise")
        || what.contains("bonferroni")
        || what.contains("holm")
    {
        1e-8
    } else {
        1e-10
    };
    assert!(
        (a - b).abs() <= tol * b.abs().max(1e-3),
        "{what}: {a} vs {b}"
    );
}

#[test]
fn every_test_matches_scipy() {
    let fx: Value = serde_json::from_str(include_str!("fixtures/stats_reference.json")).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 50);
    for (c, case) in cases.iter().enumerate() {
        let groups: Vec<Vec<f64>> = case["groups"]
            .as_array()
            .unwrap()
            .iter()
            .map(nums)
            .collect();
        let refs: Vec<&[f64]> = groups.iter().map(|g| g.as_slice()).collect();
        let k = kruskal_wallis(&refs).unwrap();
        let r = nums(&case["kruskal"]);
        close(k.statistic, r[0], &format!("case {c} kruskal H"));
        close(k.p_value, r[1], &format!("case {c} kruskal p"));
        let f = fligner_killeen(&refs).unwrap();
        let r = nums(&case["fligner"]);
        close(f.statistic, r[0], &format!("case {c} fligner"));
        close(f.p_value, r[1], &format!("case {c} fligner p"));
        let w = wilcoxon_rank_sum(refs[0], refs[1]).unwrap();
        let r = nums(&case["wilcoxon"]);
        // SciPy reports U of the first sample; ours is max(U1, U2): the same p either way
        let u1 = r[0];
        let n12 = (refs[0].len() * refs[1].len()) as f64;
        close(w.statistic, u1.max(n12 - u1), &format!("case {c} U"));
        close(w.p_value, r[1], &format!("case {c} wilcoxon p"));
        let (t, df) = welch_t_test(refs[0], refs[1]).unwrap();
        let r = nums(&case["welch"]);
        close(t.statistic, r[0], &format!("case {c} welch t"));
        close(t.p_value, r[1], &format!("case {c} welch p"));
        close(df, r[2], &format!("case {c} welch df"));
        let pw = pairwise_wilcoxon(&refs, Correction::None).unwrap();
        let raw: Vec<f64> = pw.iter().map(|t| t.2).collect();
        for (a, b) in raw.iter().zip(nums(&case["pairwise"])) {
            close(*a, b, &format!("case {c} pairwise"));
        }
        for (a, b) in adjust(&raw, Correction::Bonferroni)
            .iter()
            .zip(nums(&case["bonferroni"]))
        {
            close(*a, b, &format!("case {c} bonferroni"));
        }
        for (a, b) in adjust(&raw, Correction::Holm)
            .iter()
            .zip(nums(&case["holm"]))
        {
            close(*a, b, &format!("case {c} holm"));
        }
    }
}

#[test]
fn degenerate_inputs_are_refused() {
    assert!(kruskal_wallis(&[&[1.0, 2.0]]).is_err());
    assert!(kruskal_wallis(&[&[1.0, 1.0], &[1.0, 1.0]]).is_err());
    assert!(wilcoxon_rank_sum(&[1.0, f64::NAN], &[2.0]).is_err());
    assert!(welch_t_test(&[1.0], &[2.0, 3.0]).is_err());
}
