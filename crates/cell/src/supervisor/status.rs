//! What the cell's status says: the supervisor's verdict, or, while the verdict lets the servo
//! run, the servo's own hold (`servo/status`, [`bus::ServoStatus`]).
//!
//! The servo holds by itself when its robot link does not take commands, when it has no fresh
//! valid reference or measurement, or when no fresh `run` reaches it. The supervisor does not
//! react to that (its command stays `run`: a hold it ordered because the servo holds would
//! latch, the servo holding because the supervisor says hold); it only says so. The status is
//! then `HOLDING` with the cause `900 + ServoStatus::hold` ([`HoldReason::Servo`]), so that it
//! never says "running" while the servo holds. Two cases read otherwise:
//!
//! - a `servo/status` older than its deadline is not reported: the servo's heartbeat says
//!   whether the servo is alive (cause 200), the status's age is not reported twice;
//! - the servo's hold for want of a supervisor `run` within [`ServoWatch::new`]'s grace of the
//!   supervisor saying run again is the release under way (the servo has not had the word yet,
//!   its next cycle takes it): the status goes on saying the hold it said (the supervisor's
//!   cause that has just cleared), not "running", and not a fault of the servo's.
//!
//! The servo counts a reference marked invalid as one not fresh (`HOLD_STALE_REFERENCE`); the
//! supervisor sees the reference itself ([`ServoWatch::reference`]) and, when the newest is
//! marked invalid (the admittance's start-up tare, a stale wrench), says so (903), not "older
//! than its horizon" (902).

use bus::ServoStatus;

use super::{HoldReason, Verdict};

/// How long after the supervisor says run again a servo still holding for want of a `run` is
/// taken as not having had the word yet (s), beyond two of the supervisor's cycles: the servo
/// takes the newest word each cycle, a loaded machine or a lockstep cycle waiting for a peer
/// may take it later.
pub const SERVO_WORD_GRACE_S: f64 = 0.05;

/// The supervisor's reading of the servo's own word, `servo/status`.
#[derive(Clone, Copy, Debug)]
pub struct ServoWatch {
    grace_ns: u64,
    deadline_ns: u64,
    newest: Option<ServoStatus>,
    run_since_ns: Option<u64>,
    reference_valid: Option<bool>,
    last_held: Option<HoldReason>,
}

impl ServoWatch {
    /// A watch that reads a `servo/status` up to `deadline_s` old, and the servo's hold for want
    /// of a supervisor `run` only once the supervisor has said run for `grace_s`.
    #[must_use]
    pub fn new(grace_s: f64, deadline_s: f64) -> ServoWatch {
        let ns = |s: f64| (s.max(0.0) * 1e9) as u64;
        ServoWatch {
            grace_ns: ns(grace_s),
            deadline_ns: ns(deadline_s),
            newest: None,
            run_since_ns: None,
            reference_valid: None,
            last_held: None,
        }
    }

    /// The newest compliant reference off the topic was marked `valid` (or not).
    pub fn reference(&mut self, valid: bool) {
        self.reference_valid = Some(valid);
    }

    /// A `servo/status` off the topic (the newest of the cycle).
    pub fn servo(&mut self, status: &ServoStatus) {
        if status.header.is_valid() {
            self.newest = Some(*status);
        }
    }

    /// The hold the status shows with `verdict` (the verdict of this cycle, at `now_ns`) beyond
    /// the verdict's own: `None` when the verdict holds or stops (its own cause is shown), when
    /// the servo tracks, or when its status is older than the deadline (or none came); the
    /// servo's own hold ([`HoldReason::Servo`]) otherwise; and while the servo holds for want of
    /// a `run` the supervisor has been saying for less than the grace, the cause the supervisor
    /// held with last (the release under way; the servo's own reason if there was none).
    pub fn hold(&mut self, verdict: &Verdict, now_ns: u64) -> Option<HoldReason> {
        if !verdict.runs() {
            self.run_since_ns = None;
            self.last_held = verdict.cause();
            return None;
        }
        let run_since = *self.run_since_ns.get_or_insert(now_ns);
        let s = self.newest?;
        let stamp = s.header.timestamp_ns;
        if now_ns.saturating_sub(stamp) > self.deadline_ns || s.hold == ServoStatus::TRACKING {
            return None;
        }
        let servo = |hold| HoldReason::Servo {
            hold,
            link_state: s.link_state,
            link_quality: s.link_quality,
        };
        if s.hold == ServoStatus::HOLD_SUPERVISOR && stamp < run_since.saturating_add(self.grace_ns)
        {
            return Some(self.last_held.unwrap_or(servo(s.hold)));
        }
        // a reference marked invalid is not fresh to the servo: the supervisor, which sees it,
        // names it
        let hold =
            if s.hold == ServoStatus::HOLD_STALE_REFERENCE && self.reference_valid == Some(false) {
                ServoStatus::HOLD_INVALID_REFERENCE
            } else {
                s.hold
            };
        Some(servo(hold))
    }
}

/// The status of `verdict` with the hold beyond it `servo` ([`ServoWatch::hold`]: the servo's
/// own, or a release under way): its state (`CellStatus::*`) and its cause. That hold turns a
/// running verdict (`Run`, `Warn`) into `HOLDING` with its cause; a hold or a stop of the
/// supervisor's own keeps its cause.
#[must_use]
pub fn status_of(verdict: &Verdict, servo: Option<HoldReason>) -> (u32, Option<HoldReason>) {
    use bus::CellStatus;
    match (verdict, servo) {
        (Verdict::Run | Verdict::Warn(_), Some(s)) => (CellStatus::HOLDING, Some(s)),
        (Verdict::Run, None) => (CellStatus::RUNNING, None),
        (Verdict::Warn(r), None) => (CellStatus::RUNNING, Some(*r)),
        (Verdict::Hold(r), _) => (CellStatus::HOLDING, Some(*r)),
        (Verdict::Stop(r), _) => (CellStatus::STOPPED, Some(*r)),
    }
}

/// The status's sentence for `verdict` with the hold beyond it `servo` ([`status_of`]).
#[must_use]
pub fn status_text(verdict: &Verdict, servo: Option<HoldReason>) -> String {
    match (verdict, servo) {
        (Verdict::Run | Verdict::Warn(_), Some(s)) => format!("holding: {}", s.text()),
        (Verdict::Run, None) => "running".to_string(),
        (Verdict::Warn(r), None) => format!("running; warning: {}", r.text()),
        (Verdict::Hold(r), _) => format!("holding: {}", r.text()),
        (Verdict::Stop(r), _) => format!("stopped until reset: {}", r.text()),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use bus::{CellStatus, Header, Process};

    use super::*;
    use crate::supervisor::SupervisorCore;

    const MS: u64 = 1_000_000;

    fn servo_status(hold: u32, at_ns: u64) -> ServoStatus {
        ServoStatus {
            header: Header::new(1, at_ns, true),
            hold,
            link_state: ServoStatus::LINK_MONITOR,
            link_quality: 3,
            ..ServoStatus::default()
        }
    }

    #[test]
    fn a_servo_holding_by_itself_makes_the_status_hold_but_never_the_command() {
        let mut core = SupervisorCore::new(&[(Process::Servo, 0.1)]);
        let mut watch = ServoWatch::new(0.05, 0.1);
        let mut t_ns = 1000 * MS;
        for k in 0..100 {
            let t = t_ns as f64 * 1e-9;
            core.heartbeat(Process::Servo, t);
            // the servo holds all along: its link does not take commands
            watch.servo(&servo_status(ServoStatus::HOLD_LINK, t_ns - MS));
            let verdict = core.verdict(t);
            let servo = watch.hold(&verdict, t_ns);
            let (state, cause) = status_of(&verdict, servo);
            // the command runs (the supervisor has no cause of its own), the status holds with
            // the servo's cause
            assert_eq!(verdict, Verdict::Run, "cycle {k}");
            assert_eq!(state, CellStatus::HOLDING);
            assert_eq!(cause.unwrap().code(), 906);
            assert_eq!(
                status_text(&verdict, servo),
                "holding: the servo holds: the robot does not take commands (monitor mode, \
                 quality PERFECT)"
            );
            t_ns += 10 * MS;
        }
        // the servo tracks again: running
        watch.servo(&servo_status(ServoStatus::TRACKING, t_ns - MS));
        let t = t_ns as f64 * 1e-9;
        core.heartbeat(Process::Servo, t);
        let verdict = core.verdict(t);
        assert_eq!(verdict, Verdict::Run);
        let servo = watch.hold(&verdict, t_ns);
        assert_eq!(status_of(&verdict, servo), (CellStatus::RUNNING, None));
        assert_eq!(status_text(&verdict, servo), "running");
    }

    #[test]
    fn the_supervisors_own_hold_keeps_its_cause_and_a_stale_servo_status_is_not_reported() {
        let mut watch = ServoWatch::new(0.05, 0.1);
        watch.servo(&servo_status(ServoStatus::HOLD_SUPERVISOR, 990 * MS));
        let hold = Verdict::Hold(HoldReason::Operator);
        assert_eq!(watch.hold(&hold, 1000 * MS), None);
        assert_eq!(
            status_of(&hold, watch.hold(&hold, 1000 * MS)),
            (CellStatus::HOLDING, Some(HoldReason::Operator))
        );
        let stop = Verdict::Stop(HoldReason::NotFinite(2));
        assert_eq!(status_of(&stop, None).0, CellStatus::STOPPED);
        // a status 0.2 s old: the servo's heartbeat tells whether it is alive
        watch.servo(&servo_status(ServoStatus::HOLD_LINK, 800 * MS));
        assert_eq!(watch.hold(&Verdict::Run, 1000 * MS), None);
        // none at all: nothing to report
        let mut fresh = ServoWatch::new(0.05, 0.1);
        assert_eq!(fresh.hold(&Verdict::Run, 1000 * MS), None);
        // an invalid one is not taken
        let mut bad = servo_status(ServoStatus::HOLD_LINK, 999 * MS);
        bad.header = Header::new(1, 999 * MS, false);
        fresh.servo(&bad);
        assert_eq!(fresh.hold(&Verdict::Run, 1000 * MS), None);
    }

    #[test]
    fn a_release_under_way_shows_the_hold_that_cleared_within_the_grace() {
        let mut watch = ServoWatch::new(0.05, 0.1);
        let hold = Verdict::Hold(HoldReason::Operator);
        assert_eq!(watch.hold(&hold, 1000 * MS), None);
        // the supervisor says run at 1010 ms; the servo's status (stamped before it had the
        // word) says it holds for want of one: the status goes on holding, for the operator
        watch.servo(&servo_status(ServoStatus::HOLD_SUPERVISOR, 1009 * MS));
        let shown = watch.hold(&Verdict::Run, 1010 * MS);
        assert_eq!(shown, Some(HoldReason::Operator));
        assert_eq!(
            status_text(&Verdict::Run, shown),
            "holding: an operator holds the cell"
        );
        watch.servo(&servo_status(ServoStatus::HOLD_SUPERVISOR, 1019 * MS));
        assert_eq!(
            watch.hold(&Verdict::Run, 1020 * MS),
            Some(HoldReason::Operator)
        );
        // the servo has the word: running
        watch.servo(&servo_status(ServoStatus::TRACKING, 1021 * MS));
        assert_eq!(watch.hold(&Verdict::Run, 1030 * MS), None);
        // a supervisor starting into run, with no hold of its own before: the servo's reason
        let mut fresh = ServoWatch::new(0.05, 0.1);
        fresh.servo(&servo_status(ServoStatus::HOLD_SUPERVISOR, 999 * MS));
        assert_eq!(fresh.hold(&Verdict::Run, 1000 * MS).unwrap().code(), 904);
        // still so 50 ms after the run: no run reaches the servo, the status says so
        watch.servo(&servo_status(ServoStatus::HOLD_SUPERVISOR, 1061 * MS));
        let servo = watch.hold(&Verdict::Run, 1062 * MS).unwrap();
        assert_eq!(servo.code(), 904);
        assert!(servo.text().contains("no fresh run"), "{}", servo.text());
        // another reason of the servo's is reported at once
        let mut watch = ServoWatch::new(0.05, 0.1);
        watch.servo(&servo_status(ServoStatus::HOLD_INVALID_REFERENCE, 999 * MS));
        let servo = watch.hold(&Verdict::Run, 1000 * MS).unwrap();
        assert_eq!(servo.code(), 903);
        // the servo's "not fresh" is the reference's invalid mark when the supervisor sees one
        // (the start-up tare), its age otherwise
        watch.servo(&servo_status(ServoStatus::HOLD_STALE_REFERENCE, 1009 * MS));
        watch.reference(false);
        assert_eq!(watch.hold(&Verdict::Run, 1010 * MS).unwrap().code(), 903);
        watch.reference(true);
        assert_eq!(watch.hold(&Verdict::Run, 1010 * MS).unwrap().code(), 902);
        // a warning with the servo holding: holding, the servo's cause
        let warn = Verdict::Warn(HoldReason::Limit {
            what: crate::supervisor::LimitKind::RefusedSamples,
            index: 0,
            limit: 0.0,
            value: 1.0,
        });
        assert_eq!(
            status_of(&warn, Some(servo)),
            (CellStatus::HOLDING, Some(servo))
        );
        assert_eq!(status_of(&warn, None).0, CellStatus::RUNNING);
    }
}
