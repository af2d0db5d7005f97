//! The supervisor's policy as the configuration writes it (`[supervisor.reactions]`): how the
//! cell reacts to each kind of breach, and the passivity window's capacity that bounds
//! `supervisor.passivity_window_s`. `cell::supervisor` re-exports them and applies them.

use serde::Deserialize;

/// How the cell reacts to a breach.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reaction {
    /// Publish it; run on.
    Warn,
    /// Hold while the cause lasts (and `cell::supervisor::HOLD_RELEASE_S` after).
    Hold,
    /// Hold until an operator's reset.
    Stop,
}

impl Reaction {
    /// Its name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Reaction::Warn => "warning",
            Reaction::Hold => "holding",
            Reaction::Stop => "stopped",
        }
    }
}

/// The reaction to each kind of breach (`[supervisor.reactions]`); the defaults and their
/// reasons are in `docs/safety.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Reactions {
    /// Near a joint's position limit.
    pub joint_position: Reaction,
    /// A joint faster than its limit.
    pub joint_speed: Reaction,
    /// A joint torque beyond its limit.
    pub joint_torque: Reaction,
    /// Outside the workspace box.
    pub workspace: Reaction,
    /// The end-effector too fast (linear or angular).
    pub cartesian_speed: Reaction,
    /// x_c too far from x_d.
    pub deviation: Reaction,
    /// Force or moment beyond its limit.
    pub wrench: Reaction,
    /// Force or moment changing too fast.
    pub wrench_rate: Reaction,
    /// F/T samples refused by the pipeline.
    pub refused_samples: Reaction,
    /// A topic older than its deadline.
    pub stale: Reaction,
    /// Samples missing from a topic.
    pub sequence_gap: Reaction,
    /// A non-finite value.
    pub not_finite: Reaction,
    /// The admittance generating energy.
    pub passivity: Reaction,
    /// A process missing.
    pub heartbeat: Reaction,
}

impl Default for Reactions {
    fn default() -> Reactions {
        Reactions {
            joint_position: Reaction::Stop,
            joint_speed: Reaction::Stop,
            joint_torque: Reaction::Hold,
            workspace: Reaction::Stop,
            cartesian_speed: Reaction::Hold,
            deviation: Reaction::Hold,
            wrench: Reaction::Stop,
            wrench_rate: Reaction::Hold,
            refused_samples: Reaction::Warn,
            stale: Reaction::Hold,
            sequence_gap: Reaction::Warn,
            not_finite: Reaction::Stop,
            passivity: Reaction::Stop,
            heartbeat: Reaction::Hold,
        }
    }
}

/// At most this many samples in the passivity window (at the supervisor's rate).
pub const PASSIVITY_SAMPLES: usize = 1024;
