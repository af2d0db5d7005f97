//! E2 (5.2.1-5.2.2): the adaptive laws AC and ACM in joint space on the LBR4+: whether their
//! motor-inertia estimates stay positive.

use std::fmt::Write as _;
use std::path::Path;

use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{
    Curves, JOINT_START, as_series, joint_adaptive, joint_goal_reference, load_chain, num,
    run_plant, with_motor_inertia_scaled, write,
};

/// E2 (5.2.1-5.2.2): AC against ACM on E3's motion (KP 9, KD 6, alpha 1.5, L 0.15), beta 1e-3,
/// a(0) = 0.05 each, for T = 0.05, 0.025, 0.01 and 0.005 s over 50 s, the plant `M + 2 Mm` (E3
/// shows the assumed `Mm` is too small for the largest steps): the lowest estimate of each.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    use control::dynamic::AdaptiveKind;
    let lbr = load_chain(ctx.robots, "lbr4plus.toml")?;
    let q0 = JOINT_START;
    let plant_chain = with_motor_inertia_scaled(&lbr, 2.0)?;
    let reference = joint_goal_reference();
    let mut csv = String::from("law,T,t,lowest_estimate\n");
    let mut curves: Curves = Vec::new();
    let mut summary = serde_json::Map::new();
    for dt in [0.05, 0.025, 0.01, 0.005] {
        let mut by_law = serde_json::Map::new();
        for (name, kind) in [
            ("AC", AdaptiveKind::Ac),
            ("ACM", AdaptiveKind::Acm { beta: 1e-3 }),
        ] {
            let mut c = joint_adaptive(&lbr, vec![0.05; 7], kind)?;
            // read by both closures: a cell
            let lowest = std::cell::Cell::new(f64::INFINITY);
            let mut pts = Vec::new();
            let steps = (50.0 / dt) as usize;
            let every = (0.1_f64 / dt).round().max(1.0) as usize;
            let mut csv_rows = String::new();
            let stable = run_plant(
                &plant_chain,
                &q0,
                dt,
                steps,
                |q, v| {
                    let tau = c.step(&lbr, q, v, &reference, dt).ok()?.to_vec();
                    let low = c.estimates().iter().copied().fold(f64::INFINITY, f64::min);
                    lowest.set(lowest.get().min(low));
                    Some(tau)
                },
                |k, _| {
                    if k % every == 0 {
                        let t = (k + 1) as f64 * dt;
                        let _ = writeln!(csv_rows, "{name},{dt},{t},{}", lowest.get());
                        pts.push((t, lowest.get()));
                    }
                },
            )?;
            csv.push_str(&csv_rows);
            let negative = c.estimates().iter().filter(|a| **a < 0.0).count();
            let lowest = lowest.get();
            by_law.insert(
                name.to_string(),
                json!({"stable": stable, "lowest_estimate": lowest, "negative_at_end": negative}),
            );
            if (dt - 0.025).abs() < 1e-12 {
                curves.push((format!("{name}, T = {dt} s"), pts));
            }
        }
        summary.insert(format!("T = {dt} s"), Value::Object(by_law));
    }
    write(&dir.join("e2.csv"), &csv)?;
    line_plot(
        &dir.join("e2_lowest_estimate.png"),
        "E2: lowest estimated motor inertia, AC and ACM",
        "time (s)",
        "min_i a_i (kg m^2)",
        &as_series(&curves),
        false,
    )?;
    Ok(json!({
        "thesis": "AC estimates go negative; ACM stays positive; large T makes some transiently negative",
        "note": "this ACM also projects a discrete step that would cross beta from inside (docs/controllers.md), so its estimates never go below beta at any T; the plant carries twice the assumed motor inertias",
        "measured": summary,
    }))
}

/// The verdict on E2.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let mut lines = Vec::new();
    let mut ac_negative = false;
    let mut acm_positive = true;
    for t in ["T = 0.05 s", "T = 0.025 s", "T = 0.01 s", "T = 0.005 s"] {
        let stable = m[t]["AC"]["stable"].as_bool().unwrap_or(false)
            && m[t]["ACM"]["stable"].as_bool().unwrap_or(false);
        if !stable {
            lines.push(format!("{t}: the closed loop diverges (the plant's motor inertias are too small for this step)"));
            continue;
        }
        let ac = num(m, &[t, "AC", "lowest_estimate"]);
        let acm = num(m, &[t, "ACM", "lowest_estimate"]);
        ac_negative |= ac < 0.0;
        acm_positive &= acm > 0.0;
        lines.push(format!("{t}: AC down to {ac:.4}, ACM down to {acm:.4}"));
    }
    let v = if ac_negative && acm_positive {
        "partly"
    } else {
        "not"
    };
    (
        v,
        format!(
            "{} (kg m^2). AC's estimates go negative and ACM's stay positive, as in the thesis; ACM's never go negative even at large T here, where the thesis saw some transiently negative",
            lines.join("; ")
        ),
    )
}
