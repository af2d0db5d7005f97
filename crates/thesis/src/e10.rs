//! E10 (5.6): BAZAR's whole body, the whole-body admittance and kinematic control, a force on
//! each end-effector.

use std::fmt::Write as _;
use std::path::Path;

use dq::{PureDualQuat, UnitDualQuat, Vec3};
use plot::line_plot;
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{
    Curves, as_series, isotropic_aclog, kinematic_params, load_bimanual_mobile, num, write,
};

/// E10 (5.6): BAZAR's whole body, the whole-body admittance (4.1.4) outside (E8's gains: the
/// thesis gives none for E10) and the whole-body kinematic controller (4.2.3) inside, the base
/// and the two position-actuated arms as the plant; 10 N along the world's x on each
/// end-effector for 25 s, then nothing, 50 s in all.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    use control::admittance::{PoseTrajectory, WholeBodyAdmittance, WholeBodyAdmittanceInput};
    use control::kinematic::WholeBodyKinematic;
    use model::cooperative::external_internal_wrenches;
    use model::whole_body::whole_body_kinematics;
    let robot = load_bimanual_mobile(ctx.robots, "bazar.toml")?;
    let p = isotropic_aclog(1.5, 300.0, 80.0, true)?;
    let mut admittance = WholeBodyAdmittance::new(p, p);
    let mut inner = WholeBodyKinematic::new(kinematic_params()?, &robot)
        .map_err(ExperimentError::unsuitable)?;
    let arm = [0.0, 0.8726, 0.0, -2.0, 0.0, 0.0, 0.0];
    let q0: Vec<f64> = [0.0, 0.0, 0.0]
        .iter()
        .chain(&arm)
        .chain(&arm)
        .copied()
        .collect();
    let mut plant = sim::Bazar::new(&robot, sim::PositionArmParams { lag: 0.0 }, &q0)
        .map_err(ExperimentError::unsuitable)?;
    let mut data = model::BimanualMobileData::new(&robot);
    let d0 = whole_body_kinematics(&robot, &mut data, &q0).map_err(ExperimentError::unsuitable)?;
    let (abs_d, rel_d) = (
        PoseTrajectory::at_rest(d0.absolute_pose),
        PoseTrajectory::at_rest(d0.relative_pose),
    );
    let dt = 1e-3;
    let (mut q_cmd, mut qd_cmd) = (q0.clone(), vec![0.0; 17]);
    let mut csv = String::from(
        "t,absolute_deviation,relative_deviation,internal_force,internal_moment,tracking_error\n",
    );
    let (mut abs_pts, mut rel_pts) = (Vec::new(), Vec::new());
    let (mut max_abs, mut max_rel, mut max_int_f, mut max_int_m, mut max_track) =
        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let mut last = 0.0;
    for k in 0..50_000 {
        let t = k as f64 * dt;
        let d = whole_body_kinematics(&robot, &mut data, plant.q())
            .map_err(ExperimentError::unsuitable)?;
        let f = if t < 25.0 {
            Vec3::new(10.0, 0.0, 0.0)
        } else {
            Vec3::zeros()
        };
        // each end-effector's wrench in its own frame, as its wrist sensor would give it
        let in_frame =
            |x: &UnitDualQuat| PureDualQuat::new(x.rotation().inverse().rotate(&f), Vec3::zeros());
        let (ext, int) = external_internal_wrenches(
            &d.absolute_pose,
            &d.right_pose,
            &d.left_pose,
            &in_frame(&d.right_pose),
            &in_frame(&d.left_pose),
        );
        let x_abs = d.absolute_pose;
        let compliant = admittance
            .step(
                &WholeBodyAdmittanceInput {
                    absolute: abs_d,
                    relative: rel_d,
                    external: ext,
                    internal: int,
                },
                dt,
            )
            .map_err(|e| ExperimentError::step_failed("E10", "admittance", t, e))?;
        let qdd = inner
            .step(
                &robot,
                &q_cmd,
                &qd_cmd,
                &compliant.absolute,
                &compliant.relative,
                dt,
            )
            .map_err(|e| ExperimentError::step_failed("E10", "inner loop", t, e))?;
        for i in 0..17 {
            qd_cmd[i] += dt * qdd[i];
            q_cmd[i] += dt * qd_cmd[i];
        }
        // the base takes its velocity in its own frame
        let phi = plant.q()[2];
        let (s, c) = phi.sin_cos();
        let v_base = [
            c * qd_cmd[0] + s * qd_cmd[1],
            -s * qd_cmd[0] + c * qd_cmd[1],
            qd_cmd[2],
        ];
        plant
            .step(&v_base, &q_cmd[3..10], &q_cmd[10..], dt)
            .map_err(ExperimentError::unsuitable)?;
        // keep the commanded base where the plant is (its speed limit may hold it back)
        q_cmd[..3].copy_from_slice(&plant.q()[..3]);
        let dev_abs = (compliant.absolute.x.translation() - abs_d.x.translation()).norm();
        // |2 log x_cd| of the relative block: its rotation angle and translation, with the
        // switch (x_rel is a rotation of about pi: its plain angle is insensitive)
        let dev_rel =
            (dq::unwinding::switched_log(admittance.relative().displacement()).vec6() * 2.0).norm();
        let track = (x_abs.translation() - compliant.absolute.x.translation()).norm();
        max_abs = max_abs.max(dev_abs);
        max_rel = max_rel.max(dev_rel);
        max_int_f = max_int_f.max(int.primary.norm());
        max_int_m = max_int_m.max(int.dual.norm());
        if t > 1.0 {
            max_track = max_track.max(track);
        }
        last = dev_abs;
        if k % 50 == 0 {
            let _ = writeln!(
                csv,
                "{t},{dev_abs},{dev_rel},{},{},{track}",
                int.primary.norm(),
                int.dual.norm()
            );
            abs_pts.push((t, dev_abs));
            rel_pts.push((t, dev_rel));
        }
    }
    write(&dir.join("e10.csv"), &csv)?;
    let curves: Curves = vec![
        ("absolute |p_c - p_d| (m)".to_string(), abs_pts),
        ("relative |2 log x_cd| (m, rad)".to_string(), rel_pts),
    ];
    line_plot(
        &dir.join("e10_deviation.png"),
        "E10: BAZAR, 10 N along x on each end-effector for 25 s",
        "time (s)",
        "compliant deviation from desired",
        &as_series(&curves),
        false,
    )?;
    Ok(json!({
        "thesis": "absolute compliant pose moves away and returns; relative pose stays; internal wrench zero",
        "note": "the internal force is zero, but the two parallel 10 N forces act at points apart, so (3.51) gives an internal moment, and the relative pose turns slightly while it acts",
        "measured": {
            "max_absolute_deviation_m": max_abs,
            "final_absolute_deviation_m": last,
            "max_relative_deviation": max_rel,
            "max_internal_force_n": max_int_f,
            "max_internal_moment_nm": max_int_m,
            "max_tracking_error_m": max_track,
        },
    }))
}

/// The verdict on E10.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let a = num(m, &["max_absolute_deviation_m"]);
    let back = num(m, &["final_absolute_deviation_m"]);
    let rel = num(m, &["max_relative_deviation"]);
    let fi = num(m, &["max_internal_force_n"]);
    let mi = num(m, &["max_internal_moment_nm"]);
    (
        "partly",
        format!(
            "the absolute compliant pose goes {a:.3} m away and comes back to {back:.1e} m, the internal force stays {fi:.1e} N; but the parallel forces at points apart give an internal moment of up to {mi:.2} N m and the relative pose turns by up to {rel:.3} while it acts"
        ),
    )
}
