//! `cellctl model --robot FILE --q q1,q2,... [--qd ...] [--qdd ...]`.
//!
//! Prints one JSON object. For a serial arm: `pose` (vec8), `pose_jacobian` (8 rows),
//! `mass_matrix`, `gravity`, `condition_number`; with `--qd` also `pose_jacobian_derivative` and
//! `coriolis` (`C(q, qd) qd`); with `--qdd` as well, `inverse_dynamics`. For a bimanual mobile
//! robot (BAZAR, 17 joints): `absolute_pose`, `absolute_jacobian` (world frame, 8 x 17),
//! `relative_pose`, `relative_jacobian` (8 x 17, zero base columns), `right_pose`, `left_pose`
//! (world frame); with `--qd` also `absolute_jacobian_derivative` and
//! `relative_jacobian_derivative`. Matrices are lists of rows.

use clap::Args;
use model::dynamics::{
    coriolis, gravity, inverse_dynamics, mass_matrix, mass_matrix_condition_number,
};
use model::kinematics::{pose_jacobian, pose_jacobian_derivative};
use model::whole_body::{whole_body_kinematics, whole_body_kinematics_derivative};
use model::{BimanualMobile, BimanualMobileData, ChainData, MotorInertia, Robot, SerialChain};
use nalgebra::DMatrix;
use serde_json::{Map, Value, json};

use crate::CliError;
use crate::fs_source::FsSource;

/// Arguments of `cellctl model`.
#[derive(Args)]
pub struct ModelArgs {
    /// The robot description (TOML), e.g. config/robots/lwr4plus.toml.
    #[arg(long, value_name = "FILE")]
    robot: String,
    /// Joint positions (rad), comma-separated, one per degree of freedom.
    #[arg(long, value_name = "q1,q2,...", allow_hyphen_values = true)]
    q: String,
    /// Joint velocities (rad/s): adds the Jacobian derivative and the Coriolis torque.
    #[arg(long, value_name = "qd1,qd2,...", allow_hyphen_values = true)]
    qd: Option<String>,
    /// Joint accelerations (rad/s^2), with --qd: adds the inverse dynamics.
    #[arg(long, value_name = "qdd1,qdd2,...", allow_hyphen_values = true)]
    qdd: Option<String>,
    /// Add the reflected motor inertias Mm to the mass matrix and the inverse dynamics (3.53).
    #[arg(long)]
    motor_inertia: bool,
    /// Do not print the description's warnings to standard error.
    #[arg(long)]
    quiet: bool,
}

fn input(m: impl Into<String>) -> CliError {
    CliError::Input(m.into())
}

/// Parses `a,b,c` into exactly `n` finite numbers, naming the flag on failure.
fn numbers(flag: &str, text: &str, n: usize, robot: &str) -> Result<Vec<f64>, CliError> {
    let mut out = Vec::with_capacity(n);
    for part in text.split(',') {
        let t = part.trim();
        let v: f64 = t
            .parse()
            .map_err(|_| input(format!("--{flag}: \"{t}\" is not a number")))?;
        if !v.is_finite() {
            return Err(input(format!("--{flag}: \"{t}\" is not a finite number")));
        }
        out.push(v);
    }
    if out.len() != n {
        return Err(input(format!(
            "--{flag}: expected {n} values for {robot}, got {}",
            out.len()
        )));
    }
    Ok(out)
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|r| Value::Array((0..m.ncols()).map(|c| json!(m[(r, c)])).collect()))
            .collect(),
    )
}

fn list(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|x| json!(x)).collect())
}

fn serial(chain: &SerialChain, args: &ModelArgs) -> Result<Map<String, Value>, CliError> {
    let n = chain.dof();
    let name = chain.name();
    let q = numbers("q", &args.q, n, name)?;
    let qd = args
        .qd
        .as_deref()
        .map(|t| numbers("qd", t, n, name))
        .transpose()?;
    let qdd = match (&qd, args.qdd.as_deref()) {
        (None, Some(_)) => return Err(input("--qdd needs --qd")),
        (_, Some(t)) => Some(numbers("qdd", t, n, name)?),
        (_, None) => None,
    };
    let motor = if args.motor_inertia {
        MotorInertia::Include
    } else {
        MotorInertia::Exclude
    };
    let mut d = ChainData::new(chain);
    let bad = |e: model::SizeError| input(e.to_string());
    let mut out = Map::new();
    let j = pose_jacobian(chain, &mut d, &q).map_err(bad)?.clone();
    out.insert("pose".into(), list(d.end_effector().vec8().as_slice()));
    out.insert("pose_jacobian".into(), rows(&j));
    let m = mass_matrix(chain, &mut d, &q, motor).map_err(bad)?.clone();
    out.insert("mass_matrix".into(), rows(&m));
    let g = gravity(chain, &mut d, &q).map_err(bad)?;
    out.insert("gravity".into(), list(g.as_slice()));
    let c = mass_matrix_condition_number(chain, &mut d, &q, motor).map_err(bad)?;
    out.insert("condition_number".into(), json!(c));
    if let Some(qd) = &qd {
        let (_, jd) = pose_jacobian_derivative(chain, &mut d, &q, qd).map_err(bad)?;
        out.insert("pose_jacobian_derivative".into(), rows(jd));
        let cqd = coriolis(chain, &mut d, &q, qd, qd).map_err(bad)?;
        out.insert("coriolis".into(), list(cqd.as_slice()));
        if let Some(qdd) = &qdd {
            let t = inverse_dynamics(chain, &mut d, &q, qd, qdd, motor).map_err(bad)?;
            out.insert("inverse_dynamics".into(), list(t.as_slice()));
        }
    }
    Ok(out)
}

fn bimanual(robot: &BimanualMobile, args: &ModelArgs) -> Result<Map<String, Value>, CliError> {
    let n = robot.dof();
    let name = robot.name();
    let q = numbers("q", &args.q, n, name)?;
    let qd = args
        .qd
        .as_deref()
        .map(|t| numbers("qd", t, n, name))
        .transpose()?;
    if args.qdd.is_some() {
        return Err(input(format!(
            "--qdd: {name} is evaluated kinematically only (its base is velocity-controlled)"
        )));
    }
    let mut d = BimanualMobileData::new(robot);
    let bad = |e: model::SizeError| input(e.to_string());
    let d = match &qd {
        Some(qd) => whole_body_kinematics_derivative(robot, &mut d, &q, qd).map_err(bad)?,
        None => whole_body_kinematics(robot, &mut d, &q).map_err(bad)?,
    };
    let mut out = Map::new();
    out.insert(
        "absolute_pose".into(),
        list(d.absolute_pose.vec8().as_slice()),
    );
    out.insert("absolute_jacobian".into(), rows(&d.absolute_jacobian));
    out.insert(
        "relative_pose".into(),
        list(d.relative_pose.vec8().as_slice()),
    );
    out.insert("relative_jacobian".into(), rows(&d.relative_jacobian));
    out.insert("right_pose".into(), list(d.right_pose.vec8().as_slice()));
    out.insert("left_pose".into(), list(d.left_pose.vec8().as_slice()));
    if qd.is_some() {
        out.insert(
            "absolute_jacobian_derivative".into(),
            rows(&d.absolute_jacobian_dot),
        );
        out.insert(
            "relative_jacobian_derivative".into(),
            rows(&d.relative_jacobian_dot),
        );
    }
    Ok(out)
}

/// Runs `cellctl model`.
pub fn run(args: &ModelArgs) -> Result<(), CliError> {
    let desc =
        model::description::load(&mut FsSource, &args.robot).map_err(|e| input(e.to_string()))?;
    if !args.quiet {
        for w in &desc.warnings {
            eprintln!("warning: {w}");
        }
    }
    let out = match &desc.robot {
        Robot::Serial(chain) => serial(chain, args)?,
        Robot::BimanualMobile(robot) => bimanual(robot, args)?,
    };
    crate::print_line(&Value::Object(out).to_string())
}
