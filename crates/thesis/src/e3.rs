//! E3 (5.2.3): IDFL, PID and ACM in joint space on the LBR4+, and their sensitivity to the
//! plant's motor inertias.

use std::fmt::Write as _;
use std::path::Path;

use model::dynamics::mass_matrix;
use model::{ChainData, MotorInertia};
use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{
    Curves, INITIAL_ESTIMATES, JOINT_GOAL, JOINT_START, as_series, joint_adaptive, joint_gains,
    joint_goal_reference, load_chain, num, run_plant, with_motor_inertia_scaled, write,
};

/// E3 (5.2.3): the LBR4+ in joint space from `q0` to `q_d` (KP 9, KD 6, KI 0; ACM with alpha 1.5,
/// L 0.15, beta 0.015, a(0) of the thesis), 2000 steps of 25 ms, the plant `M + s Mm` with the
/// assumed motor inertias scaled by `s`: the thesis does not give its `Mm`, and the result
/// depends on it (at 25 ms the explicit integration needs enough reflected inertia at the
/// wrist), so the study is made for several `s`.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    use control::dynamic::{AdaptiveKind, Idfl, PidGravity};
    let lbr = load_chain(ctx.robots, "lbr4plus.toml")?;
    let (q0, qd) = (JOINT_START, JOINT_GOAL);
    let dt = 0.025;
    let reference = joint_goal_reference();
    let mut csv = String::from("mm_scale,controller,t,error_norm\n");
    let mut curves: Curves = Vec::new();
    let mut summary = serde_json::Map::new();
    for scale in [1.0, 2.0, 4.0, 8.0] {
        let plant_chain = with_motor_inertia_scaled(&lbr, scale)?;
        let mut by_law = serde_json::Map::new();
        for law in ["IDFL", "PID", "ACM"] {
            let mut idfl = Idfl::new(joint_gains(), &lbr).map_err(ExperimentError::unsuitable)?;
            let mut pid =
                PidGravity::new(joint_gains(), &lbr).map_err(ExperimentError::unsuitable)?;
            let mut acm = joint_adaptive(
                &lbr,
                INITIAL_ESTIMATES.to_vec(),
                AdaptiveKind::Acm { beta: 0.015 },
            )?;
            let mut pts = Vec::new();
            let mut q = q0.to_vec();
            let mut csv_rows = String::new();
            let stable = run_plant(
                &plant_chain,
                &q0,
                dt,
                2000,
                |qq, v| {
                    let tau = match law {
                        "IDFL" => idfl.step(&lbr, qq, v, &reference, dt),
                        "PID" => pid.step(&lbr, qq, v, &reference, dt),
                        _ => acm.step(&lbr, qq, v, &reference, dt),
                    };
                    tau.ok().map(<[f64]>::to_vec)
                },
                |k, qq| {
                    let e = qq
                        .iter()
                        .zip(&qd)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt();
                    let t = (k + 1) as f64 * dt;
                    let _ = writeln!(csv_rows, "{scale},{law},{t},{e}");
                    pts.push((t, e));
                    q.copy_from_slice(qq);
                },
            )?;
            csv.push_str(&csv_rows);
            let wrist = q
                .iter()
                .zip(&qd)
                .skip(4)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let final_err = pts.last().map_or(f64::NAN, |p| p.1);
            let mut entry = json!({"stable": stable, "final_error_norm_rad": final_err, "final_wrist_error_rad": wrist});
            if law == "ACM" {
                entry["lowest_estimate"] = json!(
                    acm.estimates()
                        .iter()
                        .copied()
                        .fold(f64::INFINITY, f64::min)
                );
                let mut d = ChainData::new(&lbr);
                let m = mass_matrix(&lbr, &mut d, &qd, MotorInertia::Exclude)
                    .map_err(ExperimentError::unsuitable)?
                    .clone();
                let ev = m.symmetric_eigenvalues();
                let mut ma = m.clone();
                for (i, a) in acm.estimates().iter().enumerate() {
                    ma[(i, i)] += a;
                }
                let eva = ma.symmetric_eigenvalues();
                entry["cond_m_at_goal"] = json!(ev.max() / ev.min());
                entry["cond_m_plus_estimates_at_goal"] = json!(eva.max() / eva.min());
            }
            if scale == 8.0 {
                curves.push((format!("{law} (Mm x 8)"), pts));
            }
            by_law.insert(law.to_string(), entry);
        }
        summary.insert(format!("Mm x {scale}"), Value::Object(by_law));
    }
    write(&dir.join("e3.csv"), &csv)?;
    line_plot(
        &dir.join("e3_joint_error.png"),
        "E3: LBR4+ joint-space control, T = 25 ms",
        "time (s)",
        "|q - q_d| (rad)",
        &as_series(&curves),
        true,
    )?;
    Ok(json!({
        "thesis": "IDFL oscillates and keeps a steady-state error on joints 5-7; ACM smoothest; cond(M) ~ 7677 vs cond(M + Mm) ~ 100.5",
        "note": "the thesis does not give the plant's motor inertias; with the assumed ones scaled by 1, 2, 4 and 8 the study shows which laws stay stable at T = 25 ms and what is left after 50 s",
        "measured": summary,
    }))
}

/// The verdict on E3.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let mut lines = Vec::new();
    let mut any = false;
    for scale in ["Mm x 1", "Mm x 2", "Mm x 4", "Mm x 8"] {
        let s = &m[scale];
        let st = |law: &str| s[law]["stable"].as_bool().unwrap_or(false);
        let w = |law: &str| num(s, &[law, "final_wrist_error_rad"]);
        if st("IDFL") && st("PID") && st("ACM") {
            any |= w("IDFL") > 10.0 * w("PID").max(1e-9) && w("IDFL") > 10.0 * w("ACM").max(1e-9);
        }
        lines.push(format!(
            "{scale}: IDFL {} (wrist error {:.1e} rad), PID {} ({:.1e}), ACM {} ({:.1e}, lowest estimate {:.3}, cond(M + a) {:.0} vs cond(M) {:.0})",
            if st("IDFL") { "stable" } else { "diverges" }, w("IDFL"),
            if st("PID") { "stable" } else { "diverges" }, w("PID"),
            if st("ACM") { "stable" } else { "diverges" }, w("ACM"),
            num(s, &["ACM", "lowest_estimate"]),
            num(s, &["ACM", "cond_m_plus_estimates_at_goal"]),
            num(s, &["ACM", "cond_m_at_goal"]),
        ));
    }
    (
        if any { "partly" } else { "not" },
        format!(
            "{}. Where all three are stable, IDFL keeps the wrist error the others remove; at the assumed Mm (x 1) the explicit 25 ms integration does not hold, which the thesis's unknown Mm must have allowed",
            lines.join("; ")
        ),
    )
}
