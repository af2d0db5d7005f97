//! What a remote command must pass before the gateway publishes it on the bus: a hold always
//! (stopping is always safe); everything else only when `[gateway] allow_commands` is on, and
//! then the same checks, with the same words, as `cellctl` on the host (`cellconfig::commands`).

use bus::{Goal, OperatorCommand, Process, SimPush};
use cellconfig::commands::{
    check_limits, check_reach, check_tool, push_needs_sim, receiver_missing, tool_change,
};
use dq::UnitDualQuat;

use crate::GoalChecks;

/// The refusal of every command but a hold when the gateway does not allow commands.
pub const NOT_ALLOWED: &str =
    "commands are not allowed by this gateway (`[gateway] allow_commands = false`)";

/// What the gateway decides of one remote command.
#[derive(Clone, Debug, PartialEq)]
pub enum Decision<T> {
    /// Publish this message on the bus (stamped there); `what` names it in the reply.
    Accept {
        /// The message.
        message: T,
        /// What it is (`hold`, `goal`, `tool change (...)`).
        what: String,
    },
    /// Refuse it with this text.
    Refuse(String),
}

/// The checks of the remote commands of one cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandChecks {
    /// The cell's name (in refusals).
    pub cell: String,
    /// `[gateway] allow_commands`.
    pub allow: bool,
    /// What a goal is checked against.
    pub goal: GoalChecks,
}

fn receiver_of(command: u32) -> Option<(Process, &'static str)> {
    match command {
        OperatorCommand::HOLD => Some((Process::Supervisor, "hold")),
        OperatorCommand::RESUME => Some((Process::Supervisor, "resume")),
        OperatorCommand::RESET => Some((Process::Supervisor, "reset")),
        OperatorCommand::TARE => Some((Process::Admittance, "tare")),
        OperatorCommand::TOOL => Some((Process::Admittance, "tool")),
        _ => None,
    }
}

impl CommandChecks {
    /// An operator's command (`hold`, `resume`, `reset`, `tare`, `tool`), `alive` the cell's
    /// processes alive now.
    #[must_use]
    pub fn operator(&self, c: &OperatorCommand, alive: &[Process]) -> Decision<OperatorCommand> {
        let Some((receiver, name)) = receiver_of(c.command) else {
            return Decision::Refuse(format!(
                "operator command {} refused: it is none of hold ({}), resume ({}), reset ({}), \
                 tare ({}) and tool ({})",
                c.command,
                OperatorCommand::HOLD,
                OperatorCommand::RESUME,
                OperatorCommand::RESET,
                OperatorCommand::TARE,
                OperatorCommand::TOOL
            ));
        };
        if c.command != OperatorCommand::HOLD && !self.allow {
            return Decision::Refuse(NOT_ALLOWED.to_string());
        }
        let mut message = OperatorCommand {
            command: c.command,
            ..OperatorCommand::default()
        };
        let what = if c.command == OperatorCommand::TOOL {
            if !c.values.iter().all(|v| v.is_finite()) {
                return Decision::Refuse("tool change refused: a value is not finite".into());
            }
            let com = &c.values[1..4];
            let text = format!("{},{},{}", com[0], com[1], com[2]);
            match check_tool(c.values[0], com, &text) {
                Ok(v) => {
                    message.values[..4].copy_from_slice(&v);
                    tool_change(&v)
                }
                Err(e) => return Decision::Refuse(e),
            }
        } else {
            name.to_string()
        };
        if !alive.contains(&receiver) {
            return Decision::Refuse(receiver_missing(&what, &self.cell, receiver.name()));
        }
        Decision::Accept { message, what }
    }

    /// A goal; `from` is the cell's desired pose now (the newest valid reference's goal), if
    /// the gateway has one.
    #[must_use]
    pub fn goal(&self, g: &Goal, from: Option<&[f64; 8]>) -> Decision<Goal> {
        if !self.allow {
            return Decision::Refuse(NOT_ALLOWED.to_string());
        }
        if g.kind != Goal::KIND_TARGET {
            return Decision::Refuse(format!(
                "goal refused: only a target pose (kind {}) is taken from the network, not kind \
                 {}",
                Goal::KIND_TARGET,
                g.kind
            ));
        }
        if !(g.x.iter().all(|v| v.is_finite()) && g.duration_s.is_finite()) {
            return Decision::Refuse("goal refused: a value is not finite".into());
        }
        if g.duration_s <= 0.0 {
            return Decision::Refuse(format!(
                "--duration {}: must be a finite number of seconds > 0",
                g.duration_s
            ));
        }
        let x = match UnitDualQuat::try_from_array(&g.x) {
            Ok(x) => x,
            Err(e) => {
                return Decision::Refuse(format!(
                    "goal refused: its pose is not a unit dual quaternion ({e})"
                ));
            }
        };
        let c = &self.goal;
        let checked = check_reach(&x, &c.reach)
            .and_then(|()| check_limits(&g.x, from, g.duration_s, &c.limits, &c.source));
        if let Err(e) = checked {
            return Decision::Refuse(e);
        }
        Decision::Accept {
            message: Goal {
                kind: Goal::KIND_TARGET,
                x: g.x,
                duration_s: g.duration_s,
                ..Goal::default()
            },
            what: "goal".into(),
        }
    }

    /// A push of the simulated arm.
    #[must_use]
    pub fn push(&self, p: &SimPush, alive: &[Process]) -> Decision<SimPush> {
        if !self.allow {
            return Decision::Refuse(NOT_ALLOWED.to_string());
        }
        if !(p.wrench.iter().all(|v| v.is_finite()) && p.duration_s.is_finite()) {
            return Decision::Refuse("push refused: a value is not finite".into());
        }
        if p.duration_s <= 0.0 {
            return Decision::Refuse(format!(
                "push refused: its duration {} s must be longer than 0 s",
                p.duration_s
            ));
        }
        if !alive.contains(&Process::Sim) {
            return Decision::Refuse(push_needs_sim(&self.cell));
        }
        Decision::Accept {
            message: SimPush {
                wrench: p.wrench,
                duration_s: p.duration_s,
                ..SimPush::default()
            },
            what: "push".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use super::*;
    use cellconfig::commands::Reach;
    use cellconfig::{CellConfig, SupervisorSection};
    use dq::{UnitQuat, Vec3};

    fn checks(allow: bool) -> CommandChecks {
        CommandChecks {
            cell: "lwr".into(),
            allow,
            goal: GoalChecks {
                reach: Reach {
                    centre: Vec3::new(0.0, 0.0, 0.3105),
                    radius: 0.868,
                    source: "robot description",
                },
                limits: SupervisorSection::default().goal_limits(),
                source: "[supervisor] of config/cell.toml".into(),
            },
        }
    }

    fn goal_at(p: [f64; 3], duration_s: f64) -> Goal {
        let r = UnitQuat::exp(&Vec3::new(3.0, 0.0, 0.0).scale(0.5));
        Goal {
            kind: Goal::KIND_TARGET,
            x: UnitDualQuat::from_rotation_translation(&r, &Vec3::new(p[0], p[1], p[2])).to_array(),
            duration_s,
            ..Goal::default()
        }
    }

    const ALL: [Process; 4] = [
        Process::Servo,
        Process::Admittance,
        Process::Supervisor,
        Process::Sim,
    ];

    #[test]
    fn a_hold_is_taken_without_allow_commands_and_nothing_else_is() {
        let c = checks(false);
        let hold = OperatorCommand {
            command: OperatorCommand::HOLD,
            ..OperatorCommand::default()
        };
        match c.operator(&hold, &ALL) {
            Decision::Accept { message, what } => {
                assert_eq!(message.command, OperatorCommand::HOLD);
                assert_eq!(what, "hold");
            }
            Decision::Refuse(e) => panic!("{e}"),
        }
        for command in [
            OperatorCommand::RESUME,
            OperatorCommand::RESET,
            OperatorCommand::TARE,
            OperatorCommand::TOOL,
        ] {
            let m = OperatorCommand {
                command,
                ..OperatorCommand::default()
            };
            assert_eq!(c.operator(&m, &ALL), Decision::Refuse(NOT_ALLOWED.into()));
        }
        assert_eq!(
            c.goal(&goal_at([0.3, 0.0, 0.6], 5.0), None),
            Decision::Refuse(NOT_ALLOWED.into())
        );
        assert_eq!(
            c.push(&SimPush::default(), &ALL),
            Decision::Refuse(NOT_ALLOWED.into())
        );
        // a hold needs its receiver, as a local one does
        assert_eq!(
            c.operator(&hold, &[Process::Servo]),
            Decision::Refuse(
                "hold not sent: cell \"lwr\" has no supervisor process alive to take it".into()
            )
        );
    }

    #[test]
    fn with_allow_commands_a_goal_is_refused_as_the_local_cellctl_refuses_it() {
        let c = checks(true);
        let from = goal_at([0.3, 0.0, 0.6], 5.0).x;
        assert!(matches!(
            c.goal(&goal_at([0.3, 0.1, 0.6], 2.0), Some(&from)),
            Decision::Accept { .. }
        ));
        // below the workspace box's floor (inside the reach): the text of cellctl goal's check
        let below = goal_at([0.0, 0.0, -0.52], 5.0);
        let local =
            cellconfig::commands::check_limits(&below.x, None, 5.0, &c.goal.limits, &c.goal.source)
                .unwrap_err();
        match c.goal(&below, Some(&from)) {
            Decision::Refuse(e) => {
                assert_eq!(e, local);
                assert!(e.contains("z = -0.520") && e.contains("[-0.5, 1.5]"), "{e}");
                assert!(e.contains("[supervisor] of config/cell.toml"), "{e}");
            }
            d => panic!("{d:?}"),
        }
        // beyond the reach
        match c.goal(&goal_at([1.1, 0.0, 0.6], 5.0), Some(&from)) {
            Decision::Refuse(e) => assert!(e.contains("beyond the robot's reach"), "{e}"),
            d => panic!("{d:?}"),
        }
        // too fast from the desired pose now, naming the shortest duration
        match c.goal(&goal_at([0.3, 0.5, 0.6], 1.0), Some(&from)) {
            Decision::Refuse(e) => assert!(e.contains("--duration 3.8 or more"), "{e}"),
            d => panic!("{d:?}"),
        }
        // a trajectory sample, a bad duration, a pose that is not one
        let mut g = goal_at([0.3, 0.1, 0.6], 2.0);
        g.kind = Goal::KIND_TRAJECTORY;
        assert!(matches!(c.goal(&g, None), Decision::Refuse(_)));
        let g = goal_at([0.3, 0.1, 0.6], 0.0);
        assert!(matches!(c.goal(&g, None), Decision::Refuse(e) if e.contains("--duration")));
        let mut g = goal_at([0.3, 0.1, 0.6], 2.0);
        g.x[0] = 3.0;
        assert!(matches!(c.goal(&g, None), Decision::Refuse(e) if e.contains("unit dual")));
        g.x[0] = f64::NAN;
        assert!(matches!(c.goal(&g, None), Decision::Refuse(e) if e.contains("not finite")));
        // the message published is rebuilt from the checked fields only
        let mut g = goal_at([0.3, 0.1, 0.6], 2.0);
        g.reserved = 7;
        g.dx[0] = 1.0;
        match c.goal(&g, None) {
            Decision::Accept { message, .. } => {
                assert_eq!((message.reserved, message.dx[0]), (0, 0.0));
            }
            d => panic!("{d:?}"),
        }
    }

    #[test]
    fn the_shipped_configuration_refuses_a_remote_goal_with_the_words_of_the_local_one() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        let limits = CellConfig::load(path).unwrap().supervisor.goal_limits();
        let mut c = checks(true);
        c.goal.limits = limits;
        let g = goal_at([0.0, 0.0, -0.52], 5.0);
        let local = cellconfig::commands::check_limits(&g.x, None, 5.0, &limits, &c.goal.source)
            .unwrap_err();
        assert_eq!(c.goal(&g, None), Decision::Refuse(local));
    }

    #[test]
    fn a_tool_and_a_push_are_checked_as_the_local_ones() {
        let c = checks(true);
        let mut tool = OperatorCommand {
            command: OperatorCommand::TOOL,
            ..OperatorCommand::default()
        };
        tool.values[..4].copy_from_slice(&[0.74, 0.0, 0.0, 0.06]);
        match c.operator(&tool, &ALL) {
            Decision::Accept { message, what } => {
                assert_eq!(&message.values[..4], &[0.74, 0.0, 0.0, 0.06]);
                assert_eq!(what, "tool change (0.74 kg at 0, 0, 0.06 m)");
            }
            d => panic!("{d:?}"),
        }
        tool.values[3] = 0.9;
        assert_eq!(
            c.operator(&tool, &ALL),
            Decision::Refuse("--com 0,0,0.9: 0.9 m is farther than 0.5 m from the sensor".into())
        );
        tool.values[0] = 25.0;
        assert!(matches!(c.operator(&tool, &ALL), Decision::Refuse(e) if e.contains("--mass 25")));
        let unknown = OperatorCommand {
            command: 99,
            ..OperatorCommand::default()
        };
        assert!(matches!(c.operator(&unknown, &ALL), Decision::Refuse(_)));
        let push = SimPush {
            wrench: [10.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            duration_s: 2.0,
            ..SimPush::default()
        };
        assert!(matches!(c.push(&push, &ALL), Decision::Accept { .. }));
        assert_eq!(
            c.push(&push, &[Process::Servo]),
            Decision::Refuse(push_needs_sim("lwr"))
        );
        let mut bad = push;
        bad.duration_s = 0.0;
        assert!(matches!(c.push(&bad, &ALL), Decision::Refuse(_)));
        bad.wrench[0] = f64::INFINITY;
        assert!(matches!(c.push(&bad, &ALL), Decision::Refuse(_)));
    }
}
