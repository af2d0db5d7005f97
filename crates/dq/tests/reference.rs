//! The `dq` crate against independent references: dqrobotics and, where dqrobotics is
//! imprecise (rotation angles near 0 and 2 pi), mpmath at 50 digits. The fixtures come from
//! `tools/reference/gen_dq_fixtures.py`; see its docstring for which reference is used where.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use dq::{DualQuat, PureDualQuat, UnitDualQuat, differential};
use nalgebra::{Matrix, RawStorage, U1};
use serde::Deserialize;

const TOL: f64 = 1e-12;

#[derive(Deserialize)]
struct Fixture {
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    kind: String,
    x: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
    g: Vec<f64>,
    lambda: f64,
    xb: Vec<f64>,
    hb: Vec<f64>,
    x_conj: Vec<f64>,
    hamiplus4: Vec<Vec<f64>>,
    haminus4: Vec<Vec<f64>>,
    hamiplus8: Option<Vec<Vec<f64>>>,
    haminus8: Option<Vec<Vec<f64>>>,
    rotation: Vec<f64>,
    translation: Vec<f64>,
    angle: f64,
    axis: Vec<f64>,
    log: Vec<f64>,
    exp_g: Vec<f64>,
    pow: Vec<f64>,
    q4: Vec<Vec<f64>>,
    q8: Vec<Vec<f64>>,
    w: Vec<Vec<f64>>,
    e: Vec<Vec<f64>>,
    g_log: Vec<Vec<f64>>,
    g_log_inv: Vec<Vec<f64>>,
}

fn fixture() -> Fixture {
    let text = include_str!("fixtures/dq_reference.json");
    serde_json::from_str(text).expect("fixture parses")
}

fn dq8(v: &[f64]) -> DualQuat {
    assert_eq!(v.len(), 8);
    DualQuat::from_vec8(&dq::Vec8::from_column_slice(v))
}

fn unit(v: &[f64]) -> UnitDualQuat {
    UnitDualQuat::new_unchecked(dq8(v))
}

/// Largest `|a - b| / max(1, |b|)` over all entries.
fn rel_err<R, C, S>(a: &Matrix<f64, R, C, S>, b: &[Vec<f64>]) -> f64
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: RawStorage<f64, R, C>,
{
    assert_eq!(a.nrows(), b.len(), "row count");
    let mut worst: f64 = 0.0;
    for (i, row) in b.iter().enumerate() {
        assert_eq!(a.ncols(), row.len(), "column count");
        for (j, &bij) in row.iter().enumerate() {
            let d = (a[(i, j)] - bij).abs() / bij.abs().max(1.0);
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    worst
}

fn rel_err_vec<R, S>(a: &Matrix<f64, R, U1, S>, b: &[f64]) -> f64
where
    R: nalgebra::Dim,
    S: RawStorage<f64, R, U1>,
{
    let rows: Vec<Vec<f64>> = b.iter().map(|&v| vec![v]).collect();
    rel_err(a, &rows)
}

/// Runs `check` on every sample and fails with the worst one, naming the sample and quantity.
fn check_all(name: &str, f: impl Fn(&Sample) -> Option<f64>) {
    let fx = fixture();
    let mut worst = (0.0_f64, usize::MAX, String::new());
    let mut n = 0;
    for (i, s) in fx.samples.iter().enumerate() {
        if let Some(e) = f(s) {
            n += 1;
            if e > worst.0 || e.is_nan() {
                worst = (e, i, s.kind.clone());
            }
        }
    }
    assert!(n > 0, "{name}: no sample was checked");
    assert!(
        worst.0 <= TOL,
        "{name}: worst relative error {:.3e} at sample {} ({}), {n} samples",
        worst.0,
        worst.1,
        worst.2
    );
}

#[test]
fn fixture_covers_the_required_cases() {
    let fx = fixture();
    assert!(fx.samples.len() >= 200);
    let angle_near = |target: f64| {
        fx.samples
            .iter()
            .filter(|s| (s.angle - target).abs() < 1e-6)
            .count()
    };
    assert!(angle_near(0.0) >= 20, "rotation angles within 1e-6 of 0");
    assert!(
        angle_near(core::f64::consts::PI) >= 20,
        "rotation angles within 1e-6 of pi"
    );
}

#[test]
fn products_and_conjugates() {
    check_all("x b", |s| {
        Some(rel_err_vec(&(unit(&s.x) * unit(&s.b)).vec8(), &s.xb))
    });
    check_all("h b (general DQ)", |s| {
        Some(rel_err_vec(&(dq8(&s.h) * dq8(&s.b)).vec8(), &s.hb))
    });
    check_all("x*", |s| {
        Some(rel_err_vec(&unit(&s.x).conj().vec8(), &s.x_conj))
    });
    check_all("C8", |s| {
        Some(rel_err_vec(
            &(dq::matrices::c8() * dq8(&s.x).vec8()),
            &s.x_conj,
        ))
    });
}

#[test]
fn hamilton_operators() {
    check_all("H+4", |s| {
        Some(rel_err(&dq8(&s.h).primary.hamilton_plus(), &s.hamiplus4))
    });
    check_all("H-4", |s| {
        Some(rel_err(&dq8(&s.h).primary.hamilton_minus(), &s.haminus4))
    });
    check_all("H+8", |s| {
        s.hamiplus8
            .as_ref()
            .map(|m| rel_err(&dq8(&s.h).hamilton_plus(), m))
    });
    check_all("H-8", |s| {
        s.haminus8
            .as_ref()
            .map(|m| rel_err(&dq8(&s.h).hamilton_minus(), m))
    });
}

#[test]
fn rotation_translation_axis_angle() {
    check_all("rotation", |s| {
        Some(rel_err_vec(&unit(&s.x).rotation().vec4(), &s.rotation))
    });
    check_all("translation", |s| {
        Some(rel_err_vec(&unit(&s.x).translation(), &s.translation))
    });
    check_all("angle", |s| {
        Some((unit(&s.x).angle() - s.angle).abs() / s.angle.abs().max(1.0))
    });
    check_all("axis", |s| {
        // The axis is meaningless without a rotation; the reference says k there too.
        Some(rel_err_vec(&unit(&s.x).axis().into_inner(), &s.axis))
    });
}

#[test]
fn rebuilding_from_rotation_and_translation_gives_the_input() {
    check_all("(3.9) round trip", |s| {
        let x = unit(&s.x);
        let back = UnitDualQuat::from_rotation_translation(&x.rotation(), &x.translation());
        Some(rel_err_vec(&back.vec8(), &s.x))
    });
}

#[test]
fn log_exp_pow() {
    check_all("log", |s| {
        Some(rel_err_vec(&unit(&s.x).log().vec6(), &s.log))
    });
    check_all("exp", |s| {
        let g = PureDualQuat::from_vec6(&dq::Vec6::from_column_slice(&s.g));
        Some(rel_err_vec(&UnitDualQuat::exp(&g).vec8(), &s.exp_g))
    });
    check_all("pow", |s| {
        Some(rel_err_vec(&unit(&s.x).powf(s.lambda).vec8(), &s.pow))
    });
}

#[test]
fn q4_q8() {
    check_all("Q4", |s| {
        Some(rel_err(&differential::q4(&unit(&s.x).rotation()), &s.q4))
    });
    check_all("Q8", |s| {
        Some(rel_err(&differential::q8(&unit(&s.x)), &s.q8))
    });
}

#[test]
fn w_e_glog_by_the_thesis_definitions() {
    check_all("W", |s| {
        Some(rel_err(&differential::w(&unit(&s.x).rotation()), &s.w))
    });
    check_all("E", |s| Some(rel_err(&differential::e(&unit(&s.x)), &s.e)));
    check_all("G_log", |s| {
        Some(rel_err(&differential::g_log(&unit(&s.x)), &s.g_log))
    });
}

#[test]
fn g_log_inverse_against_an_independent_inverse() {
    // The reference inverts the thesis's G_log in mpmath; the Rust side uses the closed form of
    // W^-1. Near phi = 2 pi, G_log^-1 grows as 1/sin(phi/2): compare relative to its size.
    check_all("G_log^-1", |s| {
        let m = differential::g_log_inv(&unit(&s.x));
        let scale = s
            .g_log_inv
            .iter()
            .flatten()
            .fold(1.0_f64, |a, &b| a.max(b.abs()));
        let scaled: Vec<Vec<f64>> = s
            .g_log_inv
            .iter()
            .map(|r| r.iter().map(|v| v / scale).collect())
            .collect();
        Some(rel_err(&(m / scale), &scaled))
    });
}
