//! E1 (5.1): the LBR4+ under zero torque, with 7, 5 and 3 free joints: when the joint speeds
//! blow up, and the conditioning of the mass matrix.

use std::fmt::Write as _;
use std::path::Path;

use dq::PureDualQuat;
use model::dynamics::{mass_matrix, mass_matrix_condition_number};
use model::{ChainData, MotorInertia};
use plot::line_plot;
use serde_json::{Value, json};
use sim::SimStepError;

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{as_series, load_chain, num, torque_arm, write};

/// E1 (5.1): the LBR4+ under zero torque with friction 0.01 qd, T = 25 ms, from q0, with 7, 5
/// and 3 free joints.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    let lbr = load_chain(ctx.robots, "lbr4plus.toml")?;
    let q0 = [0.3207, -2.2062, 0.3014, 0.0, 0.0, 0.0, 0.0];
    let variants = [
        ("7 links", lbr.clone()),
        (
            "5 links",
            lbr.with_locked(&[(5, 0.0), (6, 0.0)])
                .map_err(ExperimentError::unsuitable)?,
        ),
        (
            "3 links",
            lbr.with_locked(&[(3, 0.0), (4, 0.0), (5, 0.0), (6, 0.0)])
                .map_err(ExperimentError::unsuitable)?,
        ),
    ];
    let dt = 0.025;
    let steps = (25.0 / dt) as usize;
    let mut csv = String::from("variant,t,max_abs_qd,cond_m\n");
    let mut speed_series = Vec::new();
    let mut cond_series = Vec::new();
    let mut summary = serde_json::Map::new();
    for (name, chain) in &variants {
        let n = chain.dof();
        let mut arm = torque_arm(chain, MotorInertia::Exclude, vec![0.01; n], &q0[..n])?;
        let mut data = ChainData::new(chain);
        let zeros = vec![0.0; n];
        let (mut speeds, mut conds) = (Vec::new(), Vec::new());
        let mut blow_up = None;
        let mut max_cond: f64 = 0.0;
        for k in 0..steps {
            let t = k as f64 * dt;
            let cond =
                mass_matrix_condition_number(chain, &mut data, arm.q(), MotorInertia::Exclude)
                    .unwrap_or(f64::NAN);
            let speed = arm.qd().iter().map(|v| v.abs()).fold(0.0, f64::max);
            if cond.is_finite() {
                max_cond = max_cond.max(cond);
            }
            // plotted up to 1e4 rad/s: beyond, the arm has blown up and the scale would hide the rest
            speeds.push((t, speed.min(1e4)));
            conds.push((t, cond));
            let _ = writeln!(csv, "{name},{t},{speed},{cond}");
            if blow_up.is_none() && speed > 100.0 {
                blow_up = Some(t);
            }
            match arm.step(chain, &zeros, &PureDualQuat::ZERO, dt) {
                Ok(()) => {}
                Err(SimStepError::Diverged) => {
                    blow_up.get_or_insert(t);
                    break;
                }
                Err(e) => return Err(ExperimentError::unsuitable(e)),
            }
        }
        let m = mass_matrix(chain, &mut data, &q0[..n], MotorInertia::Exclude)
            .map_err(ExperimentError::unsuitable)?
            .clone();
        let inv_frobenius = m.try_inverse().map(|i| i.norm()).unwrap_or(f64::NAN);
        summary.insert(
            (*name).to_string(),
            json!({
                "blow_up_time_s": blow_up,
                "max_cond_m": max_cond,
                "cond_m_at_q0": conds.first().map(|c| c.1),
                "inverse_mass_matrix_frobenius_at_q0": inv_frobenius,
            }),
        );
        speed_series.push((name.to_string(), speeds));
        cond_series.push((name.to_string(), conds));
    }
    write(&dir.join("e1.csv"), &csv)?;
    let s = as_series(&speed_series);
    line_plot(
        &dir.join("e1_joint_speed.png"),
        "E1: LBR4+ under zero torque (speeds clipped at 1e4 rad/s)",
        "time (s)",
        "max |joint velocity| (rad/s)",
        &s,
        true,
    )?;
    let s = as_series(&cond_series);
    line_plot(
        &dir.join("e1_condition_number.png"),
        "E1: condition number of M(q)",
        "time (s)",
        "cond(M)",
        &s,
        true,
    )?;
    Ok(json!({
        "thesis": "cond(M) up to ~15e3; |M(q0)^-1|_F = 3.8901e3; joint velocities blow up after ~5 s; fewer links are better conditioned",
        "measured": summary,
    }))
}

/// The verdict on E1.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let t7 = num(m, &["7 links", "blow_up_time_s"]);
    let t5 = num(m, &["5 links", "blow_up_time_s"]);
    let three = m["3 links"]["blow_up_time_s"].is_null();
    let f = num(m, &["7 links", "inverse_mass_matrix_frobenius_at_q0"]);
    let c = [
        num(m, &["7 links", "cond_m_at_q0"]),
        num(m, &["5 links", "cond_m_at_q0"]),
        num(m, &["3 links", "cond_m_at_q0"]),
    ];
    if (3.0..7.0).contains(&t7) && (t5.is_nan() || t5 > t7) && three && (f - 3890.1).abs() < 0.5 {
        (
            "reproduced",
            format!(
                "the 7-link arm blows up at {t7:.2} s, the 5-link one at {t5:.2} s, the 3-link one not within 25 s; |M(q0)^-1|_F = {f:.2}; cond(M(q0)) = {:.0}, {:.0} and {:.0} with 7, 5 and 3 links",
                c[0], c[1], c[2]
            ),
        )
    } else {
        (
            "not",
            format!("blow-up at {t7} s (5 links: {t5}), |M(q0)^-1|_F = {f}"),
        )
    }
}
