//! The wire vocabulary of a cell's status (`docs/bus.md`): what a [`crate::CellStatus`]'s
//! `cause` code means, and its words. The supervisor (`cell::supervisor`) decides the causes; a
//! client reads them with this module alone.
//!
//! A code ([`HoldReason::code`]) is 100 + process not started, 200 + process missing (the
//! process's [`Process`] number), 300 + topic not finite, 400 + 10 kind + index a limit
//! ([`LimitKind`]), 600 + topic stale, 700 + topic gap (the topic's [`Watched`] number), 800 an
//! operator's hold, 900 + the servo's own hold reason (a [`ServoStatus`] `HOLD_*` value: the
//! servo holds by itself while the supervisor says run); 0 is no cause.

use crate::messages::{Process, ServoStatus};

/// The topics whose freshness, finiteness and sequence the supervisor checks (the cause codes
/// carry their index).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Watched {
    /// The servo's robot state.
    State = 0,
    /// The compliant reference.
    Reference = 1,
    /// The wrench pipeline's state.
    Wrench = 2,
    /// The raw F/T samples.
    RawWrench = 3,
    /// The admittance's energy account.
    Energy = 4,
}

impl Watched {
    /// The topic's index.
    #[must_use]
    pub fn from_u32(v: u32) -> Option<Watched> {
        match v {
            0 => Some(Watched::State),
            1 => Some(Watched::Reference),
            2 => Some(Watched::Wrench),
            3 => Some(Watched::RawWrench),
            4 => Some(Watched::Energy),
            _ => None,
        }
    }

    /// Its name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Watched::State => "robot state",
            Watched::Reference => "compliant reference",
            Watched::Wrench => "wrench state",
            Watched::RawWrench => "raw F/T samples",
            Watched::Energy => "admittance energy",
        }
    }
}

/// The name of the topic with this [`Watched`] number, `"an unknown topic"` for another.
#[must_use]
pub fn topic_name(t: u32) -> &'static str {
    Watched::from_u32(t).map_or("an unknown topic", Watched::name)
}

/// Why the supervisor warns, holds or stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HoldReason {
    /// A required process has not been heard from yet.
    NotStarted(Process),
    /// A required process's heartbeat is older than its deadline.
    Missing(Process),
    /// A non-finite value was seen on a topic ([`Watched`] index).
    NotFinite(u32),
    /// A value beyond its limit.
    Limit {
        /// What was limited.
        what: LimitKind,
        /// Which joint or axis (0-based).
        index: u32,
        /// The limit.
        limit: f64,
        /// The value seen.
        value: f64,
    },
    /// The newest sample of a topic is older than its deadline.
    Stale {
        /// The topic ([`Watched`] index).
        topic: u32,
        /// The deadline (s).
        limit: f64,
        /// The age (s).
        value: f64,
    },
    /// Samples of a topic went missing (its sequence jumped).
    SequenceGap {
        /// The topic ([`Watched`] index).
        topic: u32,
        /// How many were missing.
        missing: u64,
    },
    /// An operator holds the cell.
    Operator,
    /// The servo holds by itself while the supervisor says run (`servo/status`): the status
    /// shows it, the supervisor does not react to it (a hold it ordered for it would latch).
    Servo {
        /// Why: a [`ServoStatus`] `HOLD_*` value.
        hold: u32,
        /// The robot link's state: a [`ServoStatus`] `LINK_*` value.
        link_state: u32,
        /// The link's quality (FRI's 0 UNACCEPTABLE .. 3 PERFECT).
        link_quality: u32,
    },
}

/// The words of the servo's own hold reason (`ServoStatus::hold`, the cause `900 + hold`);
/// `None` for tracking or a reason this version does not know.
#[must_use]
pub fn servo_hold_words(hold: u32) -> Option<&'static str> {
    Some(match hold {
        ServoStatus::HOLD_NO_REFERENCE => "no reference yet",
        ServoStatus::HOLD_STALE_REFERENCE => "the reference is older than its horizon",
        ServoStatus::HOLD_INVALID_REFERENCE => "the reference is invalid",
        ServoStatus::HOLD_SUPERVISOR => "no fresh run from the supervisor",
        ServoStatus::HOLD_INNER_LOOP => "the inner loop refused the step",
        ServoStatus::HOLD_LINK => "the robot does not take commands",
        ServoStatus::HOLD_NO_MEASUREMENT => "no measurement from the robot",
        ServoStatus::HOLD_MEASUREMENT_REFUSED => "the robot's measurement was refused",
        ServoStatus::HOLD_STARTING => "no measurement from the robot yet",
        _ => return None,
    })
}

/// Why the admittance refused a gain set ([`crate::AdmittanceGainsInForce::cause`]); the
/// running gains are kept in every case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum GainRefusal {
    /// A diagonal is not positive definite (an entry `<= 0` or not finite).
    NotPositiveDefinite = 1,
    /// The set is for another law than the running one (the law is not switched while running).
    NotTheRunningLaw = 2,
    /// With the new gains the stored energy of the running state is not finite.
    EnergyNotFinite = 3,
    /// An entry is outside the bounds of `[supervisor]` (`gain_bounds`).
    OutOfBounds = 4,
}

impl GainRefusal {
    /// Every cause, in code order.
    pub const ALL: [GainRefusal; 4] = [
        GainRefusal::NotPositiveDefinite,
        GainRefusal::NotTheRunningLaw,
        GainRefusal::EnergyNotFinite,
        GainRefusal::OutOfBounds,
    ];

    /// Its code (`AdmittanceGainsInForce::cause`).
    #[must_use]
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The cause with this code, if any.
    #[must_use]
    pub fn from_code(code: u32) -> Option<GainRefusal> {
        GainRefusal::ALL.into_iter().find(|g| g.code() == code)
    }

    /// Its words.
    #[must_use]
    pub const fn words(self) -> &'static str {
        match self {
            GainRefusal::NotPositiveDefinite => "not positive definite",
            GainRefusal::NotTheRunningLaw => "not for the running law",
            GainRefusal::EnergyNotFinite => "the stored energy would not be finite",
            GainRefusal::OutOfBounds => "outside the supervisor's gain bounds",
        }
    }
}

/// The words of a gain refusal code: `"none"` for 0, `"unknown gain refusal N"` for a code this
/// version does not know.
#[must_use]
pub fn gain_refusal_text(code: u32) -> String {
    match (code, GainRefusal::from_code(code)) {
        (0, _) => "none".to_string(),
        (_, Some(g)) => g.words().to_string(),
        (c, None) => format!("unknown gain refusal {c}"),
    }
}

/// The name of an FRI connection quality (`ServoStatus::link_quality`).
#[must_use]
pub fn link_quality_name(quality: u32) -> &'static str {
    match quality {
        0 => "UNACCEPTABLE",
        1 => "BAD",
        2 => "OK",
        3 => "PERFECT",
        _ => "unknown",
    }
}

/// Why a link that does not take commands does not, from its state and quality: monitor mode,
/// command mode with the quality below OK, or (command mode at quality OK or better) the drives
/// off.
fn link_words(link_state: u32, link_quality: u32) -> String {
    let q = link_quality_name(link_quality);
    match link_state {
        ServoStatus::LINK_MONITOR => format!("monitor mode, quality {q}"),
        ServoStatus::LINK_NOT_READY if link_quality < 2 => format!("command mode, quality {q}"),
        ServoStatus::LINK_NOT_READY => format!("drives off, quality {q}"),
        ServoStatus::LINK_SILENT => "link silent".to_string(),
        ServoStatus::LINK_COMMANDING => format!("commanding, quality {q}"),
        s => format!("link state {s}, quality {q}"),
    }
}

/// What a [`HoldReason::Limit`] limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum LimitKind {
    /// A joint within `margin` of its position limit.
    JointPosition = 0,
    /// A joint's speed.
    JointSpeed = 1,
    /// The end-effector outside the workspace box (axis 0, 1, 2 = x, y, z).
    Workspace = 2,
    /// The compensated force's norm.
    Force = 3,
    /// The compensated moment's norm.
    Moment = 4,
    /// A joint's measured torque.
    JointTorque = 5,
    /// The end-effector's linear speed.
    LinearSpeed = 6,
    /// The end-effector's angular speed.
    AngularSpeed = 7,
    /// The distance between x_c and x_d.
    Deviation = 8,
    /// The angle between x_c and x_d.
    DeviationAngle = 9,
    /// The compensated force's rate of change.
    ForceRate = 10,
    /// The compensated moment's rate of change.
    MomentRate = 11,
    /// The energy the admittance generated over the passivity window.
    Passivity = 12,
    /// F/T samples the wrench pipeline refused (out of range, frozen, not finite).
    RefusedSamples = 13,
}

impl LimitKind {
    /// The kind with this number (`k` of a cause code `400 + 10 k + index`).
    #[must_use]
    pub fn from_u32(k: u32) -> Option<LimitKind> {
        use LimitKind as L;
        [
            L::JointPosition,
            L::JointSpeed,
            L::Workspace,
            L::Force,
            L::Moment,
            L::JointTorque,
            L::LinearSpeed,
            L::AngularSpeed,
            L::Deviation,
            L::DeviationAngle,
            L::ForceRate,
            L::MomentRate,
            L::Passivity,
            L::RefusedSamples,
        ]
        .into_iter()
        .find(|l| *l as u32 == k)
    }

    /// Its name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            LimitKind::JointPosition => "joint position",
            LimitKind::JointSpeed => "joint speed",
            LimitKind::Workspace => "workspace axis",
            LimitKind::Force => "force",
            LimitKind::Moment => "moment",
            LimitKind::JointTorque => "joint torque",
            LimitKind::LinearSpeed => "speed (m/s)",
            LimitKind::AngularSpeed => "angular speed (rad/s)",
            LimitKind::Deviation => "|x_c - x_d| (m)",
            LimitKind::DeviationAngle => "angle x_c to x_d (rad)",
            LimitKind::ForceRate => "force rate (N/s)",
            LimitKind::MomentRate => "moment rate (N m/s)",
            LimitKind::Passivity => "passivity: generated (J)",
            LimitKind::RefusedSamples => "F/T samples refused",
        }
    }
}

impl HoldReason {
    /// A stable code (the status message's `cause`): 100 + process not started, 200 + process
    /// missing, 300 + topic not finite, 400 + 10 kind + index a limit, 600 + topic stale, 700 +
    /// topic gap, 800 an operator's hold, 900 + the servo's own hold reason (999 for one beyond
    /// 99).
    #[must_use]
    pub fn code(self) -> u32 {
        match self {
            HoldReason::NotStarted(p) => 100 + p as u32,
            HoldReason::Missing(p) => 200 + p as u32,
            HoldReason::NotFinite(t) => 300 + t,
            HoldReason::Limit { what, index, .. } => 400 + 10 * what as u32 + index.min(9),
            HoldReason::Stale { topic, .. } => 600 + topic,
            HoldReason::SequenceGap { topic, .. } => 700 + topic,
            HoldReason::Operator => 800,
            HoldReason::Servo { hold, .. } => 900 + hold.min(99),
        }
    }

    /// The limit and the value, when the cause has them.
    #[must_use]
    pub fn limit_value(self) -> Option<(f64, f64)> {
        match self {
            HoldReason::Limit { limit, value, .. } | HoldReason::Stale { limit, value, .. } => {
                Some((limit, value))
            }
            HoldReason::SequenceGap { missing, .. } => Some((0.0, missing as f64)),
            _ => None,
        }
    }

    /// A sentence for the operator.
    #[must_use]
    pub fn text(self) -> String {
        match self {
            HoldReason::NotStarted(p) => format!("waiting for the {} process", p.name()),
            HoldReason::Missing(p) => {
                format!("the {} process stopped sending heartbeats", p.name())
            }
            HoldReason::NotFinite(t) => format!("a non-finite value on the {}", topic_name(t)),
            HoldReason::Limit {
                what,
                index,
                limit,
                value,
            } => {
                // the index only where there are several (joints, axes)
                let per = matches!(
                    what,
                    LimitKind::JointPosition
                        | LimitKind::JointSpeed
                        | LimitKind::JointTorque
                        | LimitKind::Workspace
                );
                if per {
                    format!("{} {index}: {value:.4} beyond {limit:.4}", what.name())
                } else {
                    format!("{} {value:.4} beyond {limit:.4}", what.name())
                }
            }
            HoldReason::Stale {
                topic,
                limit,
                value,
            } => format!(
                "the {} is {:.0} ms old (deadline {:.0} ms)",
                topic_name(topic),
                value * 1e3,
                limit * 1e3
            ),
            HoldReason::SequenceGap { topic, missing } => {
                format!("{missing} sample(s) of the {} missing", topic_name(topic))
            }
            HoldReason::Operator => "an operator holds the cell".to_string(),
            HoldReason::Servo {
                hold,
                link_state,
                link_quality,
            } => match servo_hold_words(hold) {
                // the status's text is 96 bytes: "holding: " and these fit
                Some(words) => {
                    let detail = match hold {
                        ServoStatus::HOLD_INVALID_REFERENCE => {
                            " (start-up tare, stale wrench or not finite)".to_string()
                        }
                        ServoStatus::HOLD_LINK => {
                            format!(" ({})", link_words(link_state, link_quality))
                        }
                        ServoStatus::HOLD_MEASUREMENT_REFUSED => {
                            " (not finite or the wrong size)".to_string()
                        }
                        ServoStatus::HOLD_STARTING => " (starting)".to_string(),
                        _ => String::new(),
                    };
                    format!("the servo holds: {words}{detail}")
                }
                None => format!("the servo holds (reason {hold})"),
            },
        }
    }
}

/// The words for a status message's `cause` ([`HoldReason::code`]) when only the code is at
/// hand (a client tool reading `status`): what the code's range says, without the limit and the
/// value (the message carries those, and the supervisor's own sentence in its `text`).
#[must_use]
pub fn cause_text(code: u32) -> String {
    // a client is never required, so 104 and 204 are no causes: read as numbers, as before the
    // supervisor's processes and the bus's were one enum
    let process = |p: u32| {
        Process::from_u32(p)
            .filter(|p| *p != Process::Client)
            .map_or_else(|| format!("process {p}"), |p| p.name().into())
    };
    match code {
        0 => "none".into(),
        100..=199 => format!(
            "not started: the {} process was never heard from",
            process(code - 100)
        ),
        200..=299 => format!(
            "missing: the {} process stopped sending heartbeats",
            process(code - 200)
        ),
        300..=399 => format!("a non-finite value on the {}", topic_name(code - 300)),
        400..=599 => match LimitKind::from_u32((code - 400) / 10) {
            Some(what) => {
                let index = (code - 400) % 10;
                match what {
                    LimitKind::JointPosition | LimitKind::JointSpeed | LimitKind::JointTorque => {
                        format!("{} limit, joint {index}", what.name())
                    }
                    LimitKind::Workspace => format!("workspace box, axis {index}"),
                    _ => format!("{} limit", what.name()),
                }
            }
            None => format!("cause {code} (unknown to this version)"),
        },
        600..=699 => format!("stale: the {} is past its deadline", topic_name(code - 600)),
        700..=799 => format!("samples of the {} missing", topic_name(code - 700)),
        800 => "an operator holds the cell".into(),
        900..=999 => servo_hold_words(code - 900).map_or_else(
            || format!("cause {code} (unknown to this version)"),
            |w| format!("the servo holds: {w}"),
        ),
        _ => format!("cause {code} (unknown to this version)"),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn every_cause_code_reads_back_as_its_reason() {
        let mut reasons = vec![HoldReason::Operator];
        for p in [
            Process::Servo,
            Process::Admittance,
            Process::Supervisor,
            Process::Sim,
        ] {
            reasons.push(HoldReason::NotStarted(p));
            reasons.push(HoldReason::Missing(p));
        }
        for t in 0..5 {
            reasons.push(HoldReason::NotFinite(t));
            reasons.push(HoldReason::Stale {
                topic: t,
                limit: 0.1,
                value: 0.2,
            });
            reasons.push(HoldReason::SequenceGap {
                topic: t,
                missing: 1,
            });
        }
        for k in 0..14 {
            let what = LimitKind::from_u32(k).unwrap();
            assert_eq!(what as u32, k);
            for index in [0, 6] {
                reasons.push(HoldReason::Limit {
                    what,
                    index,
                    limit: 1.0,
                    value: 2.0,
                });
            }
        }
        assert!(LimitKind::from_u32(14).is_none());
        for hold in 1..=9 {
            reasons.push(HoldReason::Servo {
                hold,
                link_state: ServoStatus::LINK_MONITOR,
                link_quality: 2,
            });
        }
        for r in reasons {
            let text = cause_text(r.code());
            assert!(!text.contains("unknown"), "{r:?}: {text}");
            // the process, the topic or the limit the reason names is in the words
            let named = match r {
                HoldReason::NotStarted(p) | HoldReason::Missing(p) => p.name().to_string(),
                HoldReason::NotFinite(t)
                | HoldReason::Stale { topic: t, .. }
                | HoldReason::SequenceGap { topic: t, .. } => topic_name(t).to_string(),
                HoldReason::Limit {
                    what: LimitKind::Workspace,
                    ..
                } => "workspace".to_string(),
                HoldReason::Limit { what, .. } => what.name().to_string(),
                HoldReason::Operator => "operator".to_string(),
                HoldReason::Servo { hold, .. } => servo_hold_words(hold).unwrap().to_string(),
            };
            assert!(text.contains(&named), "{r:?}: {text} does not name {named}");
            // the supervisor's sentence names it too, and fits the status after "holding: "
            assert!(r.text().contains(&named), "{r:?}: {}", r.text());
            assert!(
                "holding: ".len() + r.text().len() <= crate::STATUS_TEXT_LEN,
                "{r:?}: {} does not fit the status",
                r.text()
            );
        }
        assert_eq!(cause_text(0), "none");
        // a client is never a required process: its would-be codes read as numbers
        assert!(cause_text(104).contains("process 4"), "{}", cause_text(104));
        assert!(cause_text(999).contains("unknown"));
        assert!(cause_text(545).contains("unknown"));
    }

    #[test]
    fn the_servos_own_holds_read_as_900_plus_its_reason_with_the_links_words() {
        let servo = |hold, link_state, link_quality| HoldReason::Servo {
            hold,
            link_state,
            link_quality,
        };
        // the codes: 900 + ServoStatus::HOLD_*
        assert_eq!(servo(ServoStatus::HOLD_LINK, 0, 0).code(), 906);
        assert_eq!(servo(ServoStatus::HOLD_INVALID_REFERENCE, 0, 0).code(), 903);
        assert_eq!(servo(ServoStatus::HOLD_STARTING, 0, 0).code(), 909);
        assert_eq!(servo(1000, 0, 0).code(), 999);
        // the link's state and quality in the sentence
        let monitor = servo(ServoStatus::HOLD_LINK, ServoStatus::LINK_MONITOR, 2).text();
        assert_eq!(
            monitor,
            "the servo holds: the robot does not take commands (monitor mode, quality OK)"
        );
        let bad = servo(ServoStatus::HOLD_LINK, ServoStatus::LINK_NOT_READY, 1).text();
        assert!(bad.ends_with("(command mode, quality BAD)"), "{bad}");
        let off = servo(ServoStatus::HOLD_LINK, ServoStatus::LINK_NOT_READY, 3).text();
        assert!(off.ends_with("(drives off, quality PERFECT)"), "{off}");
        let worst = servo(ServoStatus::HOLD_LINK, ServoStatus::LINK_NOT_READY, 0).text();
        assert!(
            "holding: ".len() + worst.len() <= crate::STATUS_TEXT_LEN,
            "{worst}"
        );
        let tare = servo(ServoStatus::HOLD_INVALID_REFERENCE, 0, 3).text();
        assert!(tare.contains("start-up tare"), "{tare}");
        // no limit or value: the status's limit and value stay 0
        assert_eq!(servo(ServoStatus::HOLD_LINK, 1, 2).limit_value(), None);
        // tracking is no hold, and a reason this version does not know reads as a number
        assert!(cause_text(900).contains("unknown"));
        assert!(cause_text(910).contains("unknown"));
        assert!(servo_hold_words(ServoStatus::TRACKING).is_none());
        assert_eq!(servo(42, 0, 0).text(), "the servo holds (reason 42)");
        assert_eq!(link_quality_name(3), "PERFECT");
    }

    #[test]
    fn gain_refusals_round_trip_through_their_codes() {
        for g in GainRefusal::ALL {
            assert_eq!(GainRefusal::from_code(g.code()), Some(g));
            assert_eq!(gain_refusal_text(g.code()), g.words());
        }
        assert_eq!(gain_refusal_text(0), "none");
        assert!(gain_refusal_text(77).contains("unknown"));
    }
}
