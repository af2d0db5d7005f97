//! What a command sent into the cell may ask for, checked on the built message by every sender:
//! `cellctl` on the host, and the gateway (`dqcell gateway`) for a command that came over the
//! network, so that a remote refusal is worded as a local one.
//!
//! - a goal: the robot's reach sphere ([`Reach`], [`chain_reach`], [`check_reach`]), the
//!   supervisor's workspace box and end-effector speeds from the cell's desired pose now
//!   ([`check_limits`]);
//! - a tool change: its mass and centre of mass ([`check_tool`]);
//! - who must be alive to take a command ([`receiver_missing`], [`push_needs_sim`]).
//!
//! The parsing of what an operator typed (`--pose`, `--com`) stays with `cellctl`.

use control::goal::{GoalLimits, GoalTrajectory};
use dq::{UnitDualQuat, UnitQuat, Vec3};
use model::DhConvention;

/// A sphere the end-effector cannot leave: centre in the robot's reference frame and radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Centre (m).
    pub centre: Vec3,
    /// Radius (m).
    pub radius: f64,
    /// Where it came from.
    pub source: &'static str,
}

/// The reach sphere of a serial chain: the first joint's frame origin does not move with the
/// joint (modified DH), or moves on a circle of radius `a_1` (standard DH); every further
/// link adds at most `sqrt(a^2 + d^2)`, the tool its offset.
#[must_use]
pub fn chain_reach(params: &model::ChainParams) -> Reach {
    let tool = params.tool.translation().norm();
    let Some((first, rest)) = params.dh.split_first() else {
        return Reach {
            centre: params.base.translation(),
            radius: tool,
            source: "robot description",
        };
    };
    let links: f64 = rest.iter().map(|r| r.a.hypot(r.d)).sum();
    let (local, extra) = match params.convention {
        DhConvention::Modified => {
            let rx = UnitQuat::exp(&Vec3::new(first.alpha / 2.0, 0.0, 0.0));
            (rx.rotate(&Vec3::new(first.a, 0.0, first.d)), 0.0)
        }
        DhConvention::Standard => (Vec3::new(0.0, 0.0, first.d), first.a.abs()),
    };
    Reach {
        centre: params.base.transform_point(&local),
        radius: extra + links + tool,
        source: "robot description",
    }
}

/// Checks that the goal pose `x` lies within the reach sphere `reach`.
///
/// # Errors
/// The refusal, naming the position, the distance and the reach.
pub fn check_reach(x: &UnitDualQuat, reach: &Reach) -> Result<(), String> {
    let p = x.translation();
    let distance = (p - reach.centre).norm();
    if distance > reach.radius {
        return Err(format!(
            "goal refused: the position ({:.3}, {:.3}, {:.3}) m is {distance:.3} m from ({:.3}, \
             {:.3}, {:.3}), beyond the robot's reach of {:.3} m ({})",
            p[0],
            p[1],
            p[2],
            reach.centre[0],
            reach.centre[1],
            reach.centre[2],
            reach.radius,
            reach.source
        ));
    }
    Ok(())
}

/// Checks the goal `x` against the supervisor's workspace box, and, when the cell's desired
/// pose now `from` is known, the move's speed over `duration` s (the admittance's own shaping,
/// [`GoalTrajectory::move_to_within`], would slow it down; here it is refused, naming the
/// shortest duration). `source` names where the limits came from.
///
/// # Errors
/// The refusal, saying which limit and what would keep it.
pub fn check_limits(
    x: &[f64; 8],
    from: Option<&[f64; 8]>,
    duration: f64,
    limits: &GoalLimits,
    source: &str,
) -> Result<(), String> {
    let to = UnitDualQuat::try_from_array(x)
        .map_err(|e| format!("goal refused: its pose is not a unit dual quaternion ({e})"))?;
    let p = to.translation();
    for (axis, &(lo, hi)) in limits.workspace.iter().enumerate() {
        if !(p[axis] >= lo && p[axis] <= hi) {
            return Err(format!(
                "goal refused: {} = {:.3} m is outside the workspace box [{lo}, {hi}] m ({source})",
                ["x", "y", "z"][axis],
                p[axis]
            ));
        }
    }
    let Some(from) = from else {
        return Ok(());
    };
    let Ok(from) = UnitDualQuat::try_from_array(from) else {
        // not a pose to start from: the admittance checks the move again
        return Ok(());
    };
    let mut trajectory = GoalTrajectory::hold(from);
    let needed = trajectory
        .move_to_within(&to.dual_quat(), duration, limits)
        .map_err(|e| format!("{e} ({source})"))?;
    if needed > duration {
        let distance = (to.translation() - from.translation()).norm();
        let y = (from.inverse() * to).log();
        let angle = 2.0 * y.primary.norm();
        return Err(format!(
            "goal refused: over {duration} s the move from the desired pose now ({distance:.3} m, \
             {angle:.3} rad) would pass the end-effector's speed limits ({} m/s, {} rad/s; \
             {source}); give --duration {:.1} or more",
            limits.linear_speed,
            limits.angular_speed,
            (needed * 10.0).ceil() / 10.0
        ));
    }
    Ok(())
}

/// The largest tool mass accepted (kg): far above what the Mini45 carries; the pipeline
/// checks the sensor's own range again.
pub const MAX_TOOL_MASS: f64 = 20.0;
/// The farthest centre of mass accepted (m).
pub const MAX_TOOL_COM: f64 = 0.5;

/// The tool's values, checked: `[mass, x, y, z]` of mass `mass` and centre of mass `com`
/// (`com_text`: how it was given, for the refusal).
///
/// # Errors
/// The refusal, naming the value.
pub fn check_tool(mass: f64, com: &[f64], com_text: &str) -> Result<[f64; 4], String> {
    if !(mass.is_finite() && (0.0..=MAX_TOOL_MASS).contains(&mass)) {
        return Err(format!("--mass {mass}: a mass in [0, {MAX_TOOL_MASS}] kg"));
    }
    if let Some(v) = com.iter().find(|v| v.abs() > MAX_TOOL_COM) {
        return Err(format!(
            "--com {com_text}: {v} m is farther than {MAX_TOOL_COM} m from the sensor"
        ));
    }
    Ok([mass, com[0], com[1], com[2]])
}

/// What a tool change of values `v` (`[mass, x, y, z]`) is called in messages.
#[must_use]
pub fn tool_change(v: &[f64; 4]) -> String {
    format!(
        "tool change ({} kg at {}, {}, {} m)",
        v[0], v[1], v[2], v[3]
    )
}

/// The refusal of command `what` to cell `cell` when its receiver `receiver` (a process name)
/// is not alive.
#[must_use]
pub fn receiver_missing(what: &str, cell: &str, receiver: &str) -> String {
    format!("{what} not sent: cell \"{cell}\" has no {receiver} process alive to take it")
}

/// The refusal of a push to cell `cell` when it has no simulator alive.
#[must_use]
pub fn push_needs_sim(cell: &str) -> String {
    format!(
        "push refused: cell \"{cell}\" has no sim process alive (it runs on hardware, or its \
         simulator stopped); a push is applied by the simulator only"
    )
}
