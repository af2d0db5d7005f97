//! `cellctl goal`: a new target pose for the admittance, validated before it is sent.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bus::{CompliantReference, Goal};
use cellconfig::{CellConfig, SupervisorSection};
use clap::Args;
use control::goal::GoalLimits;
use dq::{DualQuat, UnitDualQuat, UnitQuat, Vec3};
use model::Robot;

use super::{CellArg, attach, emit, input, parse_numbers, port_error};
use crate::CliError;
use crate::fs_source::FsSource;

/// The reach sphere when the robot description cannot be read: 1.2 m about the base (the
/// LWR4+ reaches 1.18 m from its base frame).
pub const FALLBACK_REACH_M: f64 = 1.2;

/// Arguments of `cellctl goal`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl goal --pose 0.5,0.0,0.6,3.14159,0,0 --duration 3\n  \
cellctl goal --dq 0,1,0,0,0,0,0.25,-0.3\n\n\
Refused before anything is sent (exit 2): a value that is not a finite number, a rotation \
vector of norm >= 2 pi, a duration <= 0, a pose that is not a unit dual quaternion (within \
1e-6; one within it is sent normalized), a position outside the robot's reach sphere (from the robot description of --config; \
1.2 m about the base if it cannot be read) or outside the supervisor's workspace box \
(supervisor.workspace of --config), and a move that the minimum-jerk timing would make faster \
than the supervisor's end-effector speeds (supervisor.linear_speed, angular_speed) from the \
cell's desired pose now: the message names the shortest --duration that keeps them.\n\n\
Exit status: 0 sent, 1 output failed, 2 refused or bad input, 3 no such cell."
)]
pub struct GoalArgs {
    /// Target pose: position x,y,z (m) and rotation vector rx,ry,rz (rad, axis times angle).
    #[arg(
        long,
        value_name = "x,y,z,rx,ry,rz",
        allow_hyphen_values = true,
        conflicts_with = "dq",
        required_unless_present = "dq"
    )]
    pose: Option<String>,
    /// Target pose as the 8 numbers of a unit dual quaternion (vec8: w,x,y,z of the rotation,
    /// then of the dual part).
    #[arg(long, value_name = "w,x,y,z,w',x',y',z'", allow_hyphen_values = true)]
    dq: Option<String>,
    /// Time to reach the target (s).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 5.0,
        allow_hyphen_values = true
    )]
    duration: f64,
    /// The cell's configuration: the robot description (reach), the supervisor's workspace box
    /// and speeds.
    #[arg(long, value_name = "FILE", default_value = "config/cell.toml")]
    config: String,
    #[command(flatten)]
    cell: CellArg,
}

// the reach sphere and the goal's limits are checked on the message: the gateway checks a
// remote goal the same way
pub use cellconfig::commands::{Reach, chain_reach};

fn resolve(config: &Path, path: &str) -> PathBuf {
    let p = PathBuf::from(path);
    if p.is_absolute() {
        p
    } else {
        config.parent().map_or(p.clone(), |d| d.join(&p))
    }
}

/// The serial arm of configuration `config` (its `[cell] robot` description, relative to the
/// configuration's folder); `Err` says why it could not be read.
///
/// # Errors
/// The configuration or the description cannot be read or is not a serial chain.
pub fn serial_chain_of(config: &str) -> Result<model::SerialChain, String> {
    let text = std::fs::read_to_string(config).map_err(|e| format!("{config}: {e}"))?;
    let value: toml::Table = toml::from_str(&text).map_err(|e| format!("{config}: {e}"))?;
    let robot = value
        .get("cell")
        .and_then(|c| c.get("robot"))
        .and_then(|r| r.as_str())
        .ok_or_else(|| format!("{config}: no [cell] robot"))?;
    let path = resolve(Path::new(config), robot);
    let path = path.to_string_lossy();
    let desc = model::description::load(&mut FsSource, &path).map_err(|e| e.to_string())?;
    match desc.robot {
        Robot::Serial(chain) => Ok(chain),
        Robot::BimanualMobile(_) => Err(format!("{path}: not a fixed serial arm")),
    }
}

/// The reach sphere of the robot of configuration `config`; `Err` says why it could not be
/// read.
///
/// # Errors
/// The configuration or the description cannot be read or is not a serial chain.
pub fn reach_of(config: &str) -> Result<Reach, String> {
    serial_chain_of(config).map(|chain| chain_reach(chain.params()))
}

/// Parses and validates the target; returns the goal message (not yet stamped).
///
/// # Errors
/// Why the goal is refused.
pub fn validate(
    pose: Option<&str>,
    dq_text: Option<&str>,
    duration: f64,
    reach: &Reach,
) -> Result<Goal, CliError> {
    if !duration.is_finite() || duration <= 0.0 {
        return Err(input(format!(
            "--duration {duration}: must be a finite number of seconds > 0"
        )));
    }
    let x = match (pose, dq_text) {
        (Some(p), None) => {
            let v = parse_numbers("--pose", p, 6)?;
            let r = Vec3::new(v[3], v[4], v[5]);
            let angle = r.norm();
            if angle >= 2.0 * core::f64::consts::PI {
                return Err(input(format!(
                    "--pose: the rotation vector's norm {angle:.6} rad is >= 2 pi"
                )));
            }
            // r = axis * angle; the unit quaternion is exp(r / 2)
            let rotation = UnitQuat::exp(&(r / 2.0));
            UnitDualQuat::from_rotation_translation(&rotation, &Vec3::new(v[0], v[1], v[2]))
        }
        (None, Some(d)) => {
            let v = parse_numbers("--dq", d, 8)?;
            let v: [f64; 8] = v
                .try_into()
                .map_err(|_| input("--dq: 8 numbers are required"))?;
            let x = DualQuat::from_array(&v);
            // typed numbers: within 1e-6 of unit, then sent normalized, so that the goal on the
            // bus is a pose within dq::POSE_TOLERANCE as every reader checks
            UnitDualQuat::try_new(x, 1e-6)
                .and_then(|_| UnitDualQuat::new_normalize(x))
                .map_err(|e| {
                    input(format!(
                        "--dq: not a unit dual quaternion within 1e-6 ({e}); |r| = 1 and \
                         r . d = 0 are required"
                    ))
                })?
        }
        _ => return Err(input("give exactly one of --pose and --dq")),
    };
    cellconfig::commands::check_reach(&x, reach).map_err(input)?;
    Ok(Goal {
        kind: Goal::KIND_TARGET,
        x: x.to_array(),
        duration_s: duration,
        ..Goal::default()
    })
}

/// Checks the goal `x` against the supervisor's workspace box, and, when the cell's desired
/// pose now `from` is known, the move's speed over `duration` s (the admittance's own shaping,
/// [`GoalTrajectory::move_to_within`], would slow it down; here it is refused, naming the
/// shortest duration). `source` names where the limits came from.
///
/// # Errors
/// [`CliError::Input`] saying which limit and what would keep it.
pub fn check_limits(
    x: &[f64; 8],
    from: Option<&[f64; 8]>,
    duration: f64,
    limits: &GoalLimits,
    source: &str,
) -> Result<(), CliError> {
    cellconfig::commands::check_limits(x, from, duration, limits, source).map_err(input)
}

/// How long `cellctl goal` waits for the cell's reference (its desired pose now).
pub const REFERENCE_WAIT: Duration = Duration::from_millis(500);

/// How long a one-shot publisher stays after its message, so that the subscribers have taken
/// it before its shared memory goes.
pub const LINGER: Duration = Duration::from_millis(250);

/// Runs `cellctl goal`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &GoalArgs) -> Result<(), CliError> {
    if let Some(remote) = super::remote_endpoint() {
        // the reach, the box and the speeds are the cell's plan: its gateway checks them
        let anywhere = Reach {
            centre: Vec3::zeros(),
            radius: f64::INFINITY,
            source: "checked by the gateway",
        };
        let goal = validate(
            args.pose.as_deref(),
            args.dq.as_deref(),
            args.duration,
            &anywhere,
        )?;
        let what = format!(
            "goal (target {} over {} s)",
            super::decode::pose(&goal.x),
            goal.duration_s
        );
        return super::remote::send(remote, &args.cell.cell, goal, &what);
    }
    let reach = match reach_of(&args.config) {
        Ok(r) => r,
        Err(why) => {
            eprintln!(
                "cellctl: no robot description ({why}); the reach sphere is {FALLBACK_REACH_M} m \
                 about the base"
            );
            Reach {
                centre: Vec3::zeros(),
                radius: FALLBACK_REACH_M,
                source: "default for the LWR4+",
            }
        }
    };
    let mut goal = validate(
        args.pose.as_deref(),
        args.dq.as_deref(),
        args.duration,
        &reach,
    )?;
    let (limits, source) = match CellConfig::load(&args.config) {
        Ok(c) => (
            c.supervisor.goal_limits(),
            format!("[supervisor] of {}", args.config),
        ),
        Err(e) => {
            eprintln!(
                "cellctl: {e}; checking the goal against the supervisor's default limits \
                 (docs/safety.md)"
            );
            (
                SupervisorSection::default().goal_limits(),
                "the supervisor's defaults".to_string(),
            )
        }
    };
    // the box first: it needs no cell
    check_limits(&goal.x, None, goal.duration_s, &limits, &source)?;
    let (cell, _) = attach(&args.cell.cell)?;
    // the desired pose now: the move starts there
    let from = {
        let mut references = cell
            .subscriber::<CompliantReference>()
            .map_err(port_error)?;
        let until = std::time::Instant::now() + REFERENCE_WAIT;
        loop {
            match references.latest() {
                Ok(Some(r)) if r.header.valid == 1 => break Some(r.goal),
                _ if std::time::Instant::now() >= until => break None,
                _ => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    };
    if from.is_none() {
        eprintln!(
            "cellctl: cell \"{}\" publishes no reference yet: the move's speed is not checked \
             here (the admittance slows it to the limits)",
            cell.name()
        );
    }
    check_limits(&goal.x, from.as_ref(), goal.duration_s, &limits, &source)?;
    let mut publisher = cell.publisher::<Goal>().map_err(port_error)?;
    let sequence = publisher
        .publish_stamped(&mut goal, true)
        .map_err(port_error)?;
    std::thread::sleep(LINGER);
    let p = super::decode::pose(&goal.x);
    emit(&format!(
        "goal sent to cell \"{}\": target {p} over {} s (goal #{sequence} of this publisher)",
        cell.name(),
        goal.duration_s
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lwr() -> Reach {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        reach_of(path).unwrap()
    }

    #[test]
    fn the_lwr_reaches_0_868_m_about_its_shoulder() {
        let r = lwr();
        assert!((r.radius - 0.868).abs() < 1e-9, "{r:?}");
        assert!(
            (r.centre - Vec3::new(0.0, 0.0, 0.3105)).norm() < 1e-9,
            "{r:?}"
        );
    }

    #[test]
    fn goals_are_validated() {
        let r = lwr();
        let g = validate(Some("0.4,0,0.6,0,0,0"), None, 2.0, &r).unwrap();
        assert_eq!(g.kind, Goal::KIND_TARGET);
        let x = UnitDualQuat::try_from_array(&g.x).unwrap();
        assert!((x.translation() - Vec3::new(0.4, 0.0, 0.6)).norm() < 1e-12);
        // rotation vector pi about x
        let g = validate(Some("0.4,0,0.6,3.141592653589793,0,0"), None, 2.0, &r).unwrap();
        assert!(g.x[0].abs() < 1e-12 && (g.x[1] - 1.0).abs() < 1e-12);
        for (pose, d) in [
            ("5,0,0,0,0,0", 2.0),
            ("0.4,0,0.6,7,0,0", 2.0),
            ("0.4,0,0.6,0,0,0", 0.0),
            ("0.4,0,0.6,0,0,0", -1.0),
            ("0.4,0,0.6,0,0,0", f64::NAN),
            ("0.4,0,nan,0,0,0", 2.0),
            ("0.4,0,0.6,0,0", 2.0),
        ] {
            assert!(validate(Some(pose), None, d, &r).is_err(), "{pose} {d}");
        }
        assert!(validate(Some("0,0,0.8,0,0,0"), None, 1.0, &r).is_ok());
        assert!(validate(None, Some("1,0,0,0,0,0.2,0,0.3"), 1.0, &r).is_ok());
        // off unit by 3e-7, as typed numbers are: accepted, and sent as a pose every reader takes
        let g = validate(None, Some("0.6,0,0,0.8000004,0,0.2,0.1,0"), 1.0, &r).unwrap();
        let x = UnitDualQuat::try_from_array(&g.x).unwrap();
        let typed = [0.6, 0.0, 0.0, 0.800_000_4, 0.0, 0.2, 0.1, 0.0];
        assert!(UnitDualQuat::try_from_array(&typed).is_err());
        for (sent, typed) in x.to_array().iter().zip(typed) {
            assert!((sent - typed).abs() < 1e-6, "{:?}", g.x);
        }
        assert!(validate(None, Some("1,0,0,0.1,0,0.2,0,0.3"), 1.0, &r).is_err());
        assert!(validate(None, Some("2,0,0,0,0,0,0,0"), 1.0, &r).is_err());
        assert!(validate(None, None, 1.0, &r).is_err());
    }

    #[test]
    fn goals_keep_the_workspace_box_and_the_speeds_of_the_shipped_supervisor() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        let limits = CellConfig::load(path).unwrap().supervisor.goal_limits();
        let at = |p: [f64; 3]| {
            let r = UnitQuat::exp(&Vec3::new(3.0, 0.0, 0.0).scale(0.5));
            UnitDualQuat::from_rotation_translation(&r, &Vec3::new(p[0], p[1], p[2]))
        };
        let from = UnitDualQuat::to_array(&at([0.3, 0.0, 0.6]));
        // inside the box, slow enough: sent
        let near = UnitDualQuat::to_array(&at([0.3, 0.1, 0.6]));
        assert!(check_limits(&near, Some(&from), 2.0, &limits, "test").is_ok());
        // below the box's floor (z >= -0.5 by default): refused, naming z and the box
        let e = check_limits(
            &UnitDualQuat::to_array(&at([0.3, 0.0, -0.6])),
            None,
            5.0,
            &limits,
            "test",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("z = -0.600") && e.contains("[-0.5, 1.5]"), "{e}");
        // 0.5 m in 1 s: minimum jerk peaks at 0.94 m/s > 0.25 m/s; the shortest is 3.75 s
        let far = UnitDualQuat::to_array(&at([0.3, 0.5, 0.6]));
        let e = check_limits(&far, Some(&from), 1.0, &limits, "test")
            .unwrap_err()
            .to_string();
        assert!(e.contains("--duration 3.8 or more"), "{e}");
        assert!(check_limits(&far, Some(&from), 3.8, &limits, "test").is_ok());
        // without the desired pose now only the box is checked
        assert!(check_limits(&far, None, 1.0, &limits, "test").is_ok());
    }
}
