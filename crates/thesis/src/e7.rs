//! E7 (5.5.1): ACLog with and without the unwinding switch, a free-flying body following its
//! compliant pose: the rotation travelled.

use std::fmt::Write as _;
use std::path::Path;

use control::admittance::{AcLog, AdmittanceInput, PoseTrajectory};
use dq::{DualQuat, Mat3, PureDualQuat, Quat, UnitDualQuat, Vec6};
use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{as_series, isotropic_aclog, num, rot_z_half, write};

/// E7 (5.5.1): ACLog with and without the unwinding switch (4.24), and the simulator's
/// free-flying rigid body following its compliant pose (a perfect, velocity-actuated inner
/// loop); the rotation the body travels.
pub(crate) fn run(_ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    // ACLog itself, not the closed set's AdmittanceController: its unwinding switch is always on
    let params = |switch| isotropic_aclog(1.5, 300.0, 80.0, switch);
    let cases = [
        (
            "rotation, switched",
            rot_z_half(core::f64::consts::PI + 0.1),
            true,
        ),
        (
            "rotation, unswitched",
            rot_z_half(core::f64::consts::PI + 0.1),
            false,
        ),
        (
            "translation, switched",
            UnitDualQuat::new_unchecked(DualQuat::new(
                Quat::from_real(-1.0),
                Quat::new(0.0, -0.15, 0.0, 0.0),
            )),
            true,
        ),
        (
            "translation, unswitched",
            UnitDualQuat::new_unchecked(DualQuat::new(
                Quat::from_real(-1.0),
                Quat::new(0.0, -0.15, 0.0, 0.0),
            )),
            false,
        ),
    ];
    let dt = 1e-3;
    let mut csv = String::from("case,t,rotation_travelled,distance,tracking_error\n");
    let mut series = Vec::new();
    let mut summary = serde_json::Map::new();
    let body_params = sim::FreeBodyParams {
        mass: 1.0,
        inertia: Mat3::identity() * 0.01,
    };
    let desired = PoseTrajectory::at_rest(UnitDualQuat::IDENTITY);
    for (name, x_cd0, switch) in cases {
        let mut law = AcLog::new(params(switch)?);
        law.reset(x_cd0, Vec6::zeros());
        // the body starts at x_c(0) = x_d x_cd(0)^* (4.3) and follows x_c (a perfect inner
        // loop: the body twist of x_c, xi_b = 2 x_c^* dx_c, plus a small correction)
        let mut body = sim::FreeBody::new(body_params, x_cd0.inverse())
            .map_err(ExperimentError::unsuitable)?;
        let (mut travelled, mut worst) = (0.0, 0.0_f64);
        let mut pts = Vec::new();
        for k in 0..30_000 {
            let compliant = law
                .step(
                    &AdmittanceInput {
                        desired,
                        wrench: PureDualQuat::ZERO,
                        r_eff: body.pose().rotation(),
                    },
                    dt,
                )
                .map_err(ExperimentError::unsuitable)?;
            let e = (body.pose().inverse() * compliant.x).log().vec6() * 2.0;
            let cmd = dq::differential::body_twist(&compliant.x, &compliant.dx) + e * 20.0;
            body.step_twist(&cmd, dt)
                .map_err(ExperimentError::unsuitable)?;
            travelled += body.twist().fixed_rows::<3>(0).norm() * dt;
            let track = ((body.pose().inverse() * compliant.x).log().vec6() * 2.0).norm();
            worst = worst.max(track);
            let dist = body.pose().translation().norm();
            if k % 50 == 0 {
                let t = (k + 1) as f64 * dt;
                pts.push((t, travelled));
                let _ = writeln!(csv, "{name},{t},{travelled},{dist},{track}");
            }
        }
        summary.insert(
            name.to_string(),
            json!({"rotation_travelled_rad": travelled, "max_tracking_error": worst}),
        );
        series.push((name.to_string(), pts));
    }
    write(&dir.join("e7.csv"), &csv)?;
    let s = as_series(&series);
    line_plot(
        &dir.join("e7_rotation_travelled.png"),
        "E7: rotation travelled by ACLog",
        "time (s)",
        "rotation travelled (rad)",
        &s,
        false,
    )?;
    Ok(json!({
        "thesis": "without the switch: a rotation of almost 2 pi, and 2 pi for the pure translation case; with it: the short way, and a pure translation",
        "measured": summary,
    }))
}

/// The verdict on E7.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let g = |k: &str| num(m, &[k, "rotation_travelled_rad"]);
    let two_pi = 2.0 * core::f64::consts::PI;
    let ok = (g("rotation, switched") - 0.2).abs() < 0.01
        && (g("rotation, unswitched") - (two_pi - 0.2)).abs() < 0.05
        && g("translation, switched") < 1e-6
        && (g("translation, unswitched") - two_pi).abs() < 0.05;
    (
        if ok { "reproduced" } else { "not" },
        format!(
            "rotation travelled: {:.3} rad switched and {:.3} rad unswitched from the rotation; {:.3} and {:.3} rad from the translation",
            g("rotation, switched"),
            g("rotation, unswitched"),
            g("translation, switched"),
            g("translation, unswitched")
        ),
    )
}
