//! E11 (5.5.3): the whole loop on the LWR4+ (ACLog, the second-order kinematic controller, the
//! position-actuated arm) carrying a 0.74 kg object.

use std::fmt::Write as _;
use std::path::Path;

use control::admittance::{AdmittanceController, AdmittanceLaw};
use dq::{PureDualQuat, Vec3};
use model::ChainData;
use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{Curves, as_series, kinematic_params, load_chain, num, write};

/// E11 (5.5.3): the LWR4+ at E5's q(0), ACLog (M_d = 1.5 I, B_d = 200 I, K_p = K_phi = 20 I)
/// outside, the second-order kinematic controller (K_P = 25, K_D = 10, k_dis = 1) inside, the
/// position-actuated arm as the plant; a 0.74 kg object carried from 2 s to 12 s, 40 s in all.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    use control::admittance::{AdmittanceInput, PoseTrajectory};
    use control::kinematic::SecondOrderKinematic;
    let lwr = load_chain(ctx.robots, "lwr4plus.toml")?;
    // the cell's default law is E11's
    let mut aclog = AdmittanceController::new(&AdmittanceLaw::default_aclog())
        .map_err(ExperimentError::unsuitable)?;
    let mut inner = SecondOrderKinematic::new(kinematic_params()?, &lwr)
        .map_err(ExperimentError::unsuitable)?;
    let q0 = [
        0.0,
        0.5,
        core::f64::consts::FRAC_PI_2,
        -core::f64::consts::FRAC_PI_2,
        0.0,
        0.0,
        0.0,
    ];
    let mut arm = sim::PositionArm::new(&lwr, sim::PositionArmParams { lag: 0.0 }, &q0)
        .map_err(ExperimentError::unsuitable)?;
    let mut data = ChainData::new(&lwr);
    let x_d = *model::kinematics::forward_kinematics(&lwr, &mut data, &q0)
        .map_err(ExperimentError::unsuitable)?;
    let desired = PoseTrajectory::at_rest(x_d);
    let env = sim::Environment::CarriedMass {
        mass: 0.74,
        gravity: lwr.gravity(),
        placed: 2.0,
        removed: 12.0,
    };
    let dt = 1e-3;
    let (mut q_cmd, mut qd_cmd) = (q0.to_vec(), vec![0.0; 7]);
    let mut csv = String::from("t,z_desired,z_compliant,z_robot,deviation,tracking_error\n");
    let (mut zd, mut zc, mut zr) = (Vec::new(), Vec::new(), Vec::new());
    let (mut max_dev, mut max_track, mut dev_at_removal) = (0.0_f64, 0.0_f64, 0.0);
    let mut last = (0.0, 0.0);
    // 40 s: with B_d / K = 10 s the return after the removal takes tens of seconds
    for k in 0..40_000 {
        let t = k as f64 * dt;
        let x = *model::kinematics::forward_kinematics(&lwr, &mut data, arm.q())
            .map_err(ExperimentError::unsuitable)?;
        let w_world = env.wrench(t, &x, &Vec3::zeros());
        // the wrench in the end-effector frame, as a wrist sensor would give it
        let r_inv = x.rotation().inverse();
        let w_eff = PureDualQuat::new(r_inv.rotate(&w_world.primary), r_inv.rotate(&w_world.dual));
        let compliant = aclog
            .step(
                &AdmittanceInput {
                    desired,
                    wrench: w_eff,
                    r_eff: x.rotation(),
                },
                dt,
            )
            .map_err(|e| ExperimentError::step_failed("E11", "admittance", t, e))?;
        let qdd = inner
            .step(&lwr, &q_cmd, &qd_cmd, &compliant, dt)
            .map_err(|e| ExperimentError::step_failed("E11", "inner loop", t, e))?;
        for i in 0..7 {
            qd_cmd[i] += dt * qdd[i];
            q_cmd[i] += dt * qd_cmd[i];
        }
        arm.step(&q_cmd, dt).map_err(ExperimentError::unsuitable)?;
        let dev = (compliant.x.translation() - x_d.translation()).norm();
        let track = (x.translation() - compliant.x.translation()).norm();
        max_dev = max_dev.max(dev);
        if t > 1.0 {
            max_track = max_track.max(track);
        }
        if (t - 12.0).abs() < dt / 2.0 {
            dev_at_removal = dev;
        }
        last = (dev, track);
        if k % 20 == 0 {
            let _ = writeln!(
                csv,
                "{t},{},{},{},{dev},{track}",
                x_d.translation()[2],
                compliant.x.translation()[2],
                x.translation()[2]
            );
            zd.push((t, x_d.translation()[2]));
            zc.push((t, compliant.x.translation()[2]));
            zr.push((t, x.translation()[2]));
        }
    }
    write(&dir.join("e11.csv"), &csv)?;
    let curves: Curves = vec![
        ("desired x_d".to_string(), zd),
        ("compliant x_c".to_string(), zc),
        ("robot x".to_string(), zr),
    ];
    line_plot(
        &dir.join("e11_height.png"),
        "E11: a 0.74 kg object carried from 2 s to 12 s",
        "time (s)",
        "end-effector height z (m)",
        &as_series(&curves),
        false,
    )?;
    Ok(json!({
        "thesis": "x_c departs from x_d under load and returns after removal; x tracks x_c",
        "measured": {
            "max_deviation_m": max_dev,
            "deviation_at_removal_m": dev_at_removal,
            "static_deflection_expected_m": 0.74 * 9.81 / 20.0,
            "final_deviation_m": last.0,
            "max_tracking_error_m": max_track,
            "final_tracking_error_m": last.1,
        },
    }))
}

/// The verdict on E11.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let dev = num(m, &["max_deviation_m"]);
    let back = num(m, &["final_deviation_m"]);
    let track = num(m, &["max_tracking_error_m"]);
    let ok = dev > 0.1 && back < 0.1 * dev && track < 5e-3;
    (
        if ok { "reproduced" } else { "not" },
        format!(
            "x_c departs by {dev:.3} m under the load, is back within {back:.3} m 28 s after the removal (B_d/K = 10 s), and the robot tracks it within {:.1} mm",
            track * 1e3
        ),
    )
}
