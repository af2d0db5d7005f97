//! The `model` crate against dqrobotics (kinematics) and Pinocchio (dynamics), on the four
//! descriptions of `config/robots/`, read by the same loader users use. Fixtures:
//! `tools/reference/gen_model_fixtures.py`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use common::{load, matrix_err, vector_err};
use model::dynamics::{coriolis, gravity, inverse_dynamics, mass_matrix};
use model::kinematics::{forward_kinematics, pose_jacobian_derivative};
use model::whole_body::{whole_body_kinematics, whole_body_kinematics_derivative};
use model::{BimanualMobileData, ChainData, MotorInertia, Robot, SerialChain};
use serde_json::Value;

const KIN_TOL: f64 = 1e-10;
const DYN_TOL: f64 = 1e-8;

fn fixture() -> Value {
    serde_json::from_str(include_str!("fixtures/model_reference.json")).unwrap()
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

fn chain_for(name: &str) -> SerialChain {
    match load(name).robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("{name} is not a serial chain"),
    }
}

/// Checks one arm sample (kinematics and dynamics) and returns the worst errors.
fn check_arm_sample(chain: &SerialChain, s: &Value, what: &str) -> (f64, f64) {
    let chain = match s.get("locked") {
        Some(l) => {
            let locks: Vec<(usize, f64)> = l
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    let p = p.as_array().unwrap();
                    (p[0].as_u64().unwrap() as usize, p[1].as_f64().unwrap())
                })
                .collect();
            chain.with_locked(&locks).unwrap()
        }
        None => chain.clone(),
    };
    let mut data = ChainData::new(&chain);
    let q = vecf(&s["q"]);
    let qd = vecf(&s["qd"]);
    let qdd = vecf(&s["qdd"]);
    let v = vecf(&s["v"]);
    let mut kin: f64 = 0.0;
    let mut dy: f64 = 0.0;
    let x = *forward_kinematics(&chain, &mut data, &q).unwrap();
    kin = kin.max(vector_err(x.vec8().as_slice(), &vecf(&s["pose"])));
    // the DH frame of every link but the last (dqrobotics' fkm(q, i))
    for (i, f) in s["frames"].as_array().unwrap().iter().enumerate() {
        let frame = model::kinematics::dh_frame(&chain, &data, i).unwrap();
        kin = kin.max(vector_err(frame.vec8().as_slice(), &vecf(f)));
    }
    let (j, jd) = pose_jacobian_derivative(&chain, &mut data, &q, &qd).unwrap();
    kin = kin.max(matrix_err(j, &rows(&s["pose_jacobian"])));
    kin = kin.max(matrix_err(jd, &rows(&s["pose_jacobian_derivative"])));
    for (motor, key_m, key_id) in [
        (MotorInertia::Exclude, "mass_matrix", "inverse_dynamics"),
        (
            MotorInertia::Include,
            "mass_matrix_motor",
            "inverse_dynamics_motor",
        ),
    ] {
        let m = mass_matrix(&chain, &mut data, &q, motor).unwrap();
        dy = dy.max(matrix_err(m, &rows(&s[key_m])));
        let t = inverse_dynamics(&chain, &mut data, &q, &qd, &qdd, motor).unwrap();
        dy = dy.max(vector_err(t.as_slice(), &vecf(&s[key_id])));
    }
    let g = gravity(&chain, &mut data, &q).unwrap();
    dy = dy.max(vector_err(g.as_slice(), &vecf(&s["gravity"])));
    let c = coriolis(&chain, &mut data, &q, &qd, &qd).unwrap();
    dy = dy.max(vector_err(c.as_slice(), &vecf(&s["coriolis"])));
    let cv = coriolis(&chain, &mut data, &q, &qd, &v).unwrap();
    let e = vector_err(cv.as_slice(), &vecf(&s["coriolis_v"]));
    assert!(
        e <= DYN_TOL,
        "{what}: C(q, qd) v differs from Pinocchio's computeCoriolisMatrix by {e:e}"
    );
    (kin, dy)
}

fn check_arm_robot(name: &str, samples: &[Value]) {
    let chain = chain_for(name);
    let mut worst = (0.0_f64, 0.0_f64);
    for (i, s) in samples.iter().enumerate() {
        let label = s
            .get("label")
            .and_then(|l| l.as_str())
            .map(str::to_string)
            .unwrap_or(format!("sample {i}"));
        let (k, d) = check_arm_sample(&chain, s, &format!("{name} {label}"));
        assert!(k <= KIN_TOL, "{name} {label}: kinematics off by {k:e}");
        assert!(d <= DYN_TOL, "{name} {label}: dynamics off by {d:e}");
        worst = (worst.0.max(k), worst.1.max(d));
    }
    eprintln!(
        "{name}: {} samples, worst kinematics {:e}, dynamics {:e}",
        samples.len(),
        worst.0,
        worst.1
    );
}

fn samples(fx: &Value, robot: &str, key: &str) -> Vec<Value> {
    fx["robots"][robot][key].as_array().unwrap().clone()
}

fn random_and_thesis(fx: &Value, robot: &str) -> Vec<Value> {
    let mut all = samples(fx, robot, "samples");
    all.extend(samples(fx, robot, "thesis"));
    all
}

#[test]
fn lwr4plus_against_dqrobotics_and_pinocchio() {
    let fx = fixture();
    assert!(!samples(&fx, "lwr4plus.toml", "thesis").is_empty());
    check_arm_robot("lwr4plus.toml", &random_and_thesis(&fx, "lwr4plus.toml"));
}

#[test]
fn bazar_right_arm_against_dqrobotics_and_pinocchio() {
    let fx = fixture();
    check_arm_robot(
        "bazar_right_arm.toml",
        &random_and_thesis(&fx, "bazar_right_arm.toml"),
    );
}

#[test]
fn lbr4plus_against_dqrobotics_and_pinocchio_including_thesis_configurations() {
    let fx = fixture();
    let mut all = samples(&fx, "lbr4plus.toml", "samples");
    let thesis = samples(&fx, "lbr4plus.toml", "thesis");
    assert!(thesis.len() >= 5);
    all.extend(thesis);
    check_arm_robot("lbr4plus.toml", &all);
}

#[test]
fn bazar_arms_dynamics_in_the_platform_frame() {
    let fx = fixture();
    let robot = match load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!("bazar.toml is not bimanual"),
    };
    for (arm, key) in [
        (robot.right(), "right_arm_samples"),
        (robot.left(), "left_arm_samples"),
    ] {
        for (i, s) in samples(&fx, "bazar.toml", key).iter().enumerate() {
            let (k, d) = check_arm_sample(arm, s, &format!("bazar {key} {i}"));
            assert!(k <= KIN_TOL && d <= DYN_TOL, "bazar {key} {i}: {k:e} {d:e}");
        }
    }
}

#[test]
fn bazar_whole_body_against_dqrobotics() {
    let fx = fixture();
    let robot = match load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!("bazar.toml is not bimanual"),
    };
    assert_eq!(robot.dof(), 17);
    let mut data = BimanualMobileData::new(&robot);
    let mut all = samples(&fx, "bazar.toml", "samples");
    all.extend(samples(&fx, "bazar.toml", "thesis"));
    let mut worst: f64 = 0.0;
    for (i, s) in all.iter().enumerate() {
        let q = vecf(&s["q"]);
        let d = whole_body_kinematics(&robot, &mut data, &q).unwrap();
        let errs = [
            (
                "base_pose",
                vector_err(d.base_pose.vec8().as_slice(), &vecf(&s["base_pose"])),
            ),
            (
                "right_pose",
                vector_err(d.right_pose.vec8().as_slice(), &vecf(&s["right_pose"])),
            ),
            (
                "left_pose",
                vector_err(d.left_pose.vec8().as_slice(), &vecf(&s["left_pose"])),
            ),
            (
                "relative_pose",
                vector_err(
                    d.relative_pose.vec8().as_slice(),
                    &vecf(&s["relative_pose"]),
                ),
            ),
            (
                "absolute_pose",
                vector_err(
                    d.absolute_pose.vec8().as_slice(),
                    &vecf(&s["absolute_pose"]),
                ),
            ),
            (
                "absolute_jacobian",
                matrix_err(&d.absolute_jacobian, &rows(&s["absolute_jacobian"])),
            ),
            (
                "relative_jacobian",
                matrix_err(&d.relative_jacobian, &rows(&s["relative_jacobian"])),
            ),
        ];
        for (what, e) in errs {
            assert!(e <= KIN_TOL, "bazar sample {i}: {what} off by {e:e}");
            worst = worst.max(e);
        }
        let qd = vecf(&s["qd"]);
        whole_body_kinematics_derivative(&robot, &mut data, &q, &qd).unwrap();
    }
    eprintln!("bazar whole body: {} samples, worst {worst:e}", all.len());
}
