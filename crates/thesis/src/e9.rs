//! E9 (5.5.4.8): the norms of the stiffnesses K_Log and K_Im over the rotation angle.

use std::fmt::Write as _;
use std::path::Path;

use dq::differential::w_inv_transpose_mul;
use dq::{Mat3, UnitQuat, Vec3};
use nalgebra::Unit;
use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{as_series, num, write};

/// E9 (5.5.4.8): `K_Log = |4 W^-T(r) K_phi n|` and `K_Im = |2 E'^T(r) K_phi n|` over the angle.
pub(crate) fn run(_ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    let mut rng = sim::Rng::new(20261214);
    let axis = Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
    let gains = [
        ("isotropic K_phi = 100 I", Mat3::identity() * 100.0),
        (
            "K_phi = diag(250, 92, 0)",
            Mat3::from_diagonal(&Vec3::new(250.0, 92.0, 0.0)),
        ),
    ];
    let mut csv = String::from("k_phi,phi,k_log,k_im\n");
    let mut series = Vec::new();
    let mut summary = serde_json::Map::new();
    for (name, k) in gains {
        let (mut log_pts, mut im_pts) = (Vec::new(), Vec::new());
        let (mut lmin, mut lmax) = (f64::INFINITY, 0.0_f64);
        for i in 0..=1000 {
            let phi = core::f64::consts::PI * i as f64 / 1000.0;
            let r = UnitQuat::from_axis_angle(&axis, phi);
            let kn = k * axis.into_inner();
            let k_log = (w_inv_transpose_mul(&r, &kn) * 4.0).norm();
            let e_t = kn * r.w + r.vec3().cross(&kn); // E'^T v = Re(r) v + Im(r) x v
            let k_im = (e_t * 2.0).norm();
            lmin = lmin.min(k_log);
            lmax = lmax.max(k_log);
            log_pts.push((phi, k_log));
            im_pts.push((phi, k_im));
            let _ = writeln!(csv, "{name},{phi},{k_log},{k_im}");
        }
        summary.insert(
            name.to_string(),
            json!({"k_log_min": lmin, "k_log_max": lmax}),
        );
        series.push((format!("K_Log, {name}"), log_pts));
        series.push((format!("K_Im, {name}"), im_pts));
    }
    write(&dir.join("e9.csv"), &csv)?;
    let s = as_series(&series);
    line_plot(
        &dir.join("e9_stiffness_norms.png"),
        "E9: norms of K_Log and K_Im",
        "rotation angle phi (rad)",
        "norm (N m/rad)",
        &s,
        false,
    )?;
    Ok(json!({
        "thesis": "K_Log constant (= 2 lambda) for isotropic K_phi; K_Im varies",
        "measured": summary,
    }))
}

/// The verdict on E9.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let lo = num(m, &["isotropic K_phi = 100 I", "k_log_min"]);
    let hi = num(m, &["isotropic K_phi = 100 I", "k_log_max"]);
    let ok = (lo - 200.0).abs() < 1e-9 && (hi - 200.0).abs() < 1e-9;
    (
        if ok { "reproduced" } else { "not" },
        format!(
            "K_Log for K_phi = 100 I stays in [{lo:.6}, {hi:.6}] = 2 lambda over [0, pi]; K_Im falls with the angle"
        ),
    )
}
