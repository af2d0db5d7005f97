//! The supervisor's core: the cell's safety policy (`docs/safety.md`). Each cycle the runtime
//! feeds it what the topics said ([`SupervisorCore::check_state`], `check_reference`,
//! `check_wrench`, `check_energy`, freshness, gaps, heartbeats, operator commands) and asks for
//! the [`Verdict`]. Every check has a graded [`Reaction`]:
//!
//! - **warn**: the cell runs on; the cause, limit and value are published;
//! - **hold**: the servo decelerates to rest along its path and keeps position; the cell runs
//!   again by itself once the cause has been clear for [`HOLD_RELEASE_S`];
//! - **stop**: a hold that stays until an operator's reset ([`SupervisorCore::reset`]), even
//!   when the cause has gone.
//!
//! The worst reaction of the cycle wins; among equals, the first cause found is what the operator
//! sees (an operator's own hold before the others); a stop keeps the cause that started it, a
//! hold shows the cause that holds it now. No allocation per cycle.

// The vocabulary of the status's cause codes lives in `bus::cause` (a client reads it without
// this crate); its old paths here stay.
pub use bus::Process;
pub use bus::cause::{HoldReason, LimitKind, Watched, cause_text};
// The reactions and the passivity window's capacity are what `[supervisor]` writes: they live
// with the configuration (`cellconfig`); their paths here stay.
pub use cellconfig::supervisor::{PASSIVITY_SAMPLES, Reaction, Reactions};

/// A hold is released once its cause has been clear this long (s): a cause at the edge of
/// its limit does not make the arm start and stop at the supervisor's rate.
pub const HOLD_RELEASE_S: f64 = 0.5;

/// The supervisor's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Nothing crossed.
    Run,
    /// Run on, with a warning.
    Warn(HoldReason),
    /// Hold, because of the cause.
    Hold(HoldReason),
    /// Hold until an operator's reset.
    Stop(HoldReason),
}

impl Verdict {
    /// The cause, if any.
    #[must_use]
    pub fn cause(&self) -> Option<HoldReason> {
        match self {
            Verdict::Run => None,
            Verdict::Warn(r) | Verdict::Hold(r) | Verdict::Stop(r) => Some(*r),
        }
    }

    /// Whether the servo may move.
    #[must_use]
    pub fn runs(&self) -> bool {
        matches!(self, Verdict::Run | Verdict::Warn(_))
    }
}

/// Which of the configured [`Reactions`] answers a breach: the reactions are configuration
/// (`cellconfig`), the mapping from a cause to its reaction is the supervisor's own.
trait ReactionOf {
    /// The reaction to `reason`.
    fn of(&self, reason: &HoldReason) -> Reaction;
}

impl ReactionOf for Reactions {
    fn of(&self, reason: &HoldReason) -> Reaction {
        match reason {
            HoldReason::NotStarted(_) | HoldReason::Missing(_) => self.heartbeat,
            HoldReason::NotFinite(_) => self.not_finite,
            HoldReason::Stale { .. } => self.stale,
            HoldReason::SequenceGap { .. } => self.sequence_gap,
            HoldReason::Operator => Reaction::Hold,
            // never a breach ([`SupervisorCore::breach`] ignores it): the servo's own hold is
            // shown in the status, not reacted to
            HoldReason::Servo { .. } => Reaction::Warn,
            HoldReason::Limit { what, .. } => match what {
                LimitKind::JointPosition => self.joint_position,
                LimitKind::JointSpeed => self.joint_speed,
                LimitKind::JointTorque => self.joint_torque,
                LimitKind::Workspace => self.workspace,
                LimitKind::LinearSpeed | LimitKind::AngularSpeed => self.cartesian_speed,
                LimitKind::Deviation | LimitKind::DeviationAngle => self.deviation,
                LimitKind::Force | LimitKind::Moment => self.wrench,
                LimitKind::ForceRate | LimitKind::MomentRate => self.wrench_rate,
                LimitKind::Passivity => self.passivity,
                LimitKind::RefusedSamples => self.refused_samples,
            },
        }
    }
}

/// The limits (`[supervisor]`); a limit that is not given is not checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Per joint `(min, max)` positions (rad), already narrowed by the margin.
    pub joint_position: Vec<(f64, f64)>,
    /// Per joint speed limit (rad/s).
    pub joint_speed: Vec<f64>,
    /// Per joint torque limit (N m); empty: not checked.
    pub joint_torque: Vec<f64>,
    /// The workspace box of the end-effector position, `(min, max)` per axis (m).
    pub workspace: [(f64, f64); 3],
    /// The end-effector's linear and angular speed limits (m/s, rad/s).
    pub cartesian_speed: (f64, f64),
    /// The largest `|x_c - x_d|` (m) and angle between them (rad).
    pub deviation: (f64, f64),
    /// The largest compensated force (N).
    pub force: f64,
    /// The largest compensated moment (N m).
    pub moment: f64,
    /// The largest rate of change of the compensated force (N/s) and moment (N m/s).
    pub wrench_rate: (f64, f64),
    /// The passivity monitor: the window (s) and the most energy the admittance may generate
    /// over it (J).
    pub passivity: (f64, f64),
}

/// The supervisor's core.
#[derive(Clone, Debug)]
pub struct SupervisorCore {
    required: Vec<(Process, f64)>,
    last: Vec<Option<f64>>,
    limits: Option<Limits>,
    reactions: Reactions,
    /// This cycle's worst breach and its reaction.
    cycle: Option<(Reaction, HoldReason)>,
    /// The latched stop.
    stopped: Option<HoldReason>,
    /// The hold in effect and when its cause was last seen.
    held: Option<(HoldReason, f64)>,
    operator_hold: bool,
    energy: Vec<(f64, f64)>,
    energy_head: usize,
    energy_len: usize,
    energy_epoch: Option<u64>,
    /// The stored-energy jumps of applied gain changes not yet reached by the account:
    /// `(epoch, first cycle, jump)`.
    gain_jumps: Vec<(u64, u64, f64)>,
    /// The jumps the account has reached (of its epoch), J: taken off `generated`.
    ordered: f64,
    /// The largest jump taken as ordered (J).
    max_gain_jump: f64,
}

impl SupervisorCore {
    /// A supervisor that requires each `(process, deadline_s)`, with the default reactions.
    #[must_use]
    pub fn new(required: &[(Process, f64)]) -> SupervisorCore {
        SupervisorCore {
            required: required.to_vec(),
            last: vec![None; required.len()],
            limits: None,
            reactions: Reactions::default(),
            cycle: None,
            stopped: None,
            held: None,
            operator_hold: false,
            energy: vec![(0.0, 0.0); PASSIVITY_SAMPLES],
            energy_head: 0,
            energy_len: 0,
            energy_epoch: None,
            gain_jumps: Vec::with_capacity(GAIN_JUMPS),
            ordered: 0.0,
            max_gain_jump: DEFAULT_GAIN_JUMP_J,
        }
    }

    /// Takes announced gain changes as ordered only up to a stored-energy jump of `joules`
    /// (`supervisor.gain_change_energy_j`; [`DEFAULT_GAIN_JUMP_J`] otherwise).
    #[must_use]
    pub fn with_gain_change_energy(mut self, joules: f64) -> SupervisorCore {
        self.max_gain_jump = joules;
        self
    }

    /// Also checks `limits`.
    #[must_use]
    pub fn with_limits(mut self, limits: Limits) -> SupervisorCore {
        self.limits = Some(limits);
        self
    }

    /// Reacts to each breach as `reactions` says.
    #[must_use]
    pub fn with_reactions(mut self, reactions: Reactions) -> SupervisorCore {
        self.reactions = reactions;
        self
    }

    /// Records a breach seen this cycle: the worst reaction wins, the first among equals. The
    /// servo's own hold ([`HoldReason::Servo`]) is no breach and is ignored: the supervisor
    /// never holds the servo because the servo holds ([`status`]).
    pub fn breach(&mut self, reason: HoldReason) {
        if matches!(reason, HoldReason::Servo { .. }) {
            return;
        }
        let r = self.reactions.of(&reason);
        // an operator's hold, while it lasts, is what the operator sees among equal holds
        if self
            .cycle
            .is_none_or(|(worst, _)| r > worst || (r == worst && reason == HoldReason::Operator))
        {
            self.cycle = Some((r, reason));
        }
    }

    fn limit(&mut self, what: LimitKind, index: usize, limit: f64, value: f64) {
        self.breach(HoldReason::Limit {
            what,
            index: index as u32,
            limit,
            value,
        });
    }

    /// Checks the robot's state: measured joints `q`, their speeds `qd` and torques `tau`, the
    /// end-effector position `p`.
    pub fn check_state(&mut self, q: &[f64], qd: &[f64], tau: &[f64], p: &[f64; 3]) {
        let Some(l) = self.limits.take() else {
            return;
        };
        for (i, (&x, &(lo, hi))) in q.iter().zip(&l.joint_position).enumerate() {
            if x < lo {
                self.limit(LimitKind::JointPosition, i, lo, x);
            } else if x > hi {
                self.limit(LimitKind::JointPosition, i, hi, x);
            }
        }
        for (i, (&v, &max)) in qd.iter().zip(&l.joint_speed).enumerate() {
            if v.abs() > max {
                self.limit(LimitKind::JointSpeed, i, max, v);
            }
        }
        for (i, (&t, &max)) in tau.iter().zip(&l.joint_torque).enumerate() {
            if t.abs() > max {
                self.limit(LimitKind::JointTorque, i, max, t);
            }
        }
        for (i, (&x, &(lo, hi))) in p.iter().zip(&l.workspace).enumerate() {
            if x < lo {
                self.limit(LimitKind::Workspace, i, lo, x);
            } else if x > hi {
                self.limit(LimitKind::Workspace, i, hi, x);
            }
        }
        self.limits = Some(l);
    }

    /// Checks the end-effector's linear (m/s) and angular (rad/s) speed.
    pub fn check_cartesian_speed(&mut self, linear: f64, angular: f64) {
        let Some((v, w)) = self.limits.as_ref().map(|l| l.cartesian_speed) else {
            return;
        };
        if linear > v {
            self.limit(LimitKind::LinearSpeed, 0, v, linear);
        }
        if angular > w {
            self.limit(LimitKind::AngularSpeed, 0, w, angular);
        }
    }

    /// Checks the deviation of x_c from x_d: distance (m) and angle (rad).
    pub fn check_deviation(&mut self, distance: f64, angle: f64) {
        let Some((d, a)) = self.limits.as_ref().map(|l| l.deviation) else {
            return;
        };
        if distance > d {
            self.limit(LimitKind::Deviation, 0, d, distance);
        }
        if angle > a {
            self.limit(LimitKind::DeviationAngle, 0, a, angle);
        }
    }

    /// Checks the compensated wrench `[f; m]`.
    pub fn check_wrench(&mut self, w: &[f64; 6]) {
        let Some((force, moment)) = self.limits.as_ref().map(|l| (l.force, l.moment)) else {
            return;
        };
        let f = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let m = (w[3] * w[3] + w[4] * w[4] + w[5] * w[5]).sqrt();
        if f > force {
            self.limit(LimitKind::Force, 0, force, f);
        }
        if m > moment {
            self.limit(LimitKind::Moment, 0, moment, m);
        }
    }

    /// Checks the compensated wrench's rate of change: the norms of `(w1 - w0) / dt` (N/s,
    /// N m/s).
    pub fn check_wrench_rate(&mut self, w0: &[f64; 6], w1: &[f64; 6], dt: f64) {
        let Some((fr, mr)) = self.limits.as_ref().map(|l| l.wrench_rate) else {
            return;
        };
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let d = |k: usize| (w1[k] - w0[k]) / dt;
        let f = (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt();
        let m = (d(3) * d(3) + d(4) * d(4) + d(5) * d(5)).sqrt();
        if f > fr {
            self.limit(LimitKind::ForceRate, 0, fr, f);
        }
        if m > mr {
            self.limit(LimitKind::MomentRate, 0, mr, m);
        }
    }

    /// `count` F/T samples were refused by the pipeline since the last cycle.
    pub fn refused_samples(&mut self, count: u64) {
        if count > 0 {
            self.limit(LimitKind::RefusedSamples, 0, 0.0, count as f64);
        }
    }

    /// A gain change the admittance applied (`admittance/gains_in_force`): from servo cycle
    /// `cycle` of the account `epoch` on, the account `generated` carries the change of the
    /// stored energy `jump` (J) that the new storage function gives the same state. That jump
    /// was ordered (a stiffer spring while deflected stores more), not generated by the law's
    /// dynamics: [`SupervisorCore::check_energy_at`] takes it off, so it trips nothing, while
    /// every step's generation before and after the change is watched as ever. Read the gain
    /// changes before the energy account in a cycle (the admittance publishes a change before
    /// the account that carries it), so that no account is seen before its change. At most
    /// [`GAIN_JUMPS`] wait; more are dropped (the oldest kept). A jump larger than
    /// [`SupervisorCore::with_gain_change_energy`]'s bound is not taken off: a deflected spring
    /// made that much stiffer gives the extra energy back into whatever holds the arm, which is
    /// what the monitor is for (it counts as generated, and trips it).
    pub fn gain_change(&mut self, epoch: u64, cycle: u64, jump: f64) {
        if jump.is_finite()
            && jump.abs() <= self.max_gain_jump
            && self.gain_jumps.len() < GAIN_JUMPS
        {
            self.gain_jumps.push((epoch, cycle, jump));
        }
    }

    /// [`SupervisorCore::check_energy`] on the account of servo cycle `cycle` (its message's
    /// sequence), less the gain changes it has reached ([`SupervisorCore::gain_change`]).
    pub fn check_energy_at(&mut self, t: f64, generated: f64, epoch: u64, cycle: u64) {
        if self.energy_epoch != Some(epoch) {
            self.ordered = 0.0;
        }
        let mut ordered = self.ordered;
        self.gain_jumps.retain(|&(e, c, jump)| {
            if e != epoch {
                return false;
            }
            if c <= cycle {
                ordered += jump;
                return false;
            }
            true
        });
        self.ordered = ordered;
        self.check_energy(t, generated - ordered, epoch);
    }

    /// The passivity monitor (Theorem 4.1): the admittance's account `generated` (J, cumulative,
    /// from the process started at `epoch`) at time `t`. The energy generated over the window
    /// is the rise of the account over it; above the threshold, a breach.
    pub fn check_energy(&mut self, t: f64, generated: f64, epoch: u64) {
        let Some((window, threshold)) = self.limits.as_ref().map(|l| l.passivity) else {
            return;
        };
        if !generated.is_finite() {
            self.breach(HoldReason::NotFinite(Watched::Energy as u32));
            return;
        }
        if self.energy_epoch != Some(epoch) {
            // a new account (the admittance restarted): start the window again
            self.energy_epoch = Some(epoch);
            self.energy_len = 0;
        }
        // drop what is older than the window (keep one sample at or before its start)
        while self.energy_len > 1 {
            let second =
                (self.energy_head + PASSIVITY_SAMPLES - self.energy_len + 1) % PASSIVITY_SAMPLES;
            if self.energy[second].0 <= t - window {
                self.energy_len -= 1;
            } else {
                break;
            }
        }
        self.energy[self.energy_head] = (t, generated);
        self.energy_head = (self.energy_head + 1) % PASSIVITY_SAMPLES;
        self.energy_len = (self.energy_len + 1).min(PASSIVITY_SAMPLES);
        // the lowest account in the window: the rise since then is what was generated
        let mut lowest = generated;
        for k in 0..self.energy_len {
            let i = (self.energy_head + PASSIVITY_SAMPLES - 1 - k) % PASSIVITY_SAMPLES;
            lowest = lowest.min(self.energy[i].1);
        }
        let rise = generated - lowest;
        if rise > threshold {
            self.limit(LimitKind::Passivity, 0, threshold, rise);
        }
    }

    /// The newest sample of `topic` is `age` s old, its deadline `deadline` s.
    pub fn check_fresh(&mut self, topic: Watched, age: f64, deadline: f64) {
        if age > deadline {
            self.breach(HoldReason::Stale {
                topic: topic as u32,
                limit: deadline,
                value: age,
            });
        }
    }

    /// `missing` samples of `topic` were skipped.
    pub fn sequence_gap(&mut self, topic: Watched, missing: u64) {
        if missing > 0 {
            self.breach(HoldReason::SequenceGap {
                topic: topic as u32,
                missing,
            });
        }
    }

    /// A heartbeat of `process` at time `t` (s, monotonic).
    pub fn heartbeat(&mut self, process: Process, t: f64) {
        if let Some(k) = self.required.iter().position(|r| r.0 == process) {
            self.last[k] = Some(t);
        }
    }

    /// A value seen on topic `topic` ([`Watched`] index) was not finite.
    pub fn not_finite(&mut self, topic: u32) {
        self.breach(HoldReason::NotFinite(topic));
    }

    /// An operator's hold (`true`) until an operator's resume (`false`).
    pub fn operator_hold(&mut self, on: bool) {
        self.operator_hold = on;
    }

    /// An operator's reset: clears the latched stop (the cell runs again once nothing is
    /// crossed).
    pub fn reset(&mut self) {
        self.stopped = None;
        self.held = None;
    }

    /// The verdict at time `t`, from this cycle's breaches; then starts the next cycle.
    pub fn verdict(&mut self, t: f64) -> Verdict {
        for k in 0..self.required.len() {
            let (process, deadline) = self.required[k];
            match self.last[k] {
                None => self.breach(HoldReason::NotStarted(process)),
                Some(at) if t - at > deadline => self.breach(HoldReason::Missing(process)),
                Some(_) => {}
            }
        }
        if self.operator_hold {
            self.breach(HoldReason::Operator);
        }
        let cycle = self.cycle.take();
        match cycle {
            Some((Reaction::Stop, r)) => {
                self.stopped.get_or_insert(r);
            }
            Some((Reaction::Hold, r)) => {
                // a hold reports the cause of this cycle (the one that still holds it); after
                // the last cause has gone, that one until the release
                self.held = Some((r, t));
            }
            _ => {}
        }
        if let Some(s) = self.stopped {
            return Verdict::Stop(s);
        }
        if let Some((h, seen)) = self.held {
            if t - seen < HOLD_RELEASE_S || matches!(cycle, Some((Reaction::Hold, _))) {
                return Verdict::Hold(h);
            }
            self.held = None;
        }
        match cycle {
            Some((Reaction::Warn, r)) => Verdict::Warn(r),
            _ => Verdict::Run,
        }
    }

    /// Which required processes are alive at `t`, as a bitmask over `Process as u32`.
    #[must_use]
    pub fn alive_mask(&self, t: f64) -> u32 {
        let mut m = 0;
        for ((process, deadline), last) in self.required.iter().zip(&self.last) {
            if last.is_some_and(|at| t - at <= *deadline) {
                m |= 1 << (*process as u32);
            }
        }
        m
    }
}

mod observe;
pub mod status;

/// Gain changes that may wait for the energy account to reach them
/// ([`SupervisorCore::gain_change`]).
pub const GAIN_JUMPS: usize = 8;

/// The largest stored-energy jump of an announced gain change taken as ordered by default (J).
pub const DEFAULT_GAIN_JUMP_J: f64 = 1.0;

pub use observe::{Observer, SequenceGaps, rotation_angle};
pub use status::{SERVO_WORD_GRACE_S, ServoWatch, status_of, status_text};

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn limits() -> Limits {
        Limits {
            joint_position: vec![(-1.0, 1.0); 2],
            joint_speed: vec![0.5; 2],
            joint_torque: vec![50.0; 2],
            workspace: [(-1.0, 1.0), (-1.0, 1.0), (0.0, 1.5)],
            cartesian_speed: (0.25, 1.0),
            deviation: (0.2, 0.5),
            force: 100.0,
            moment: 10.0,
            wrench_rate: (5000.0, 500.0),
            passivity: (1.0, 0.1),
        }
    }

    fn running() -> SupervisorCore {
        let mut s = SupervisorCore::new(&[(Process::Servo, 0.1)]).with_limits(limits());
        s.heartbeat(Process::Servo, 0.0);
        s
    }

    fn calm(s: &mut SupervisorCore) {
        s.check_state(&[0.0; 2], &[0.0; 2], &[0.0; 2], &[0.0, 0.0, 1.0]);
    }

    #[test]
    fn within_every_limit_it_runs() {
        let mut s = running();
        s.check_state(
            &[0.9, -0.9],
            &[0.4, -0.4],
            &[49.0, -49.0],
            &[0.5, -0.5, 1.0],
        );
        s.check_wrench(&[50.0, 50.0, 50.0, 1.0, 1.0, 1.0]);
        s.check_cartesian_speed(0.2, 0.9);
        s.check_deviation(0.1, 0.4);
        s.check_wrench_rate(&[0.0; 6], &[10.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.01);
        s.check_fresh(Watched::State, 0.01, 0.05);
        s.check_energy(0.0, -1.0, 7);
        s.check_energy(0.5, -1.05, 7);
        assert_eq!(s.verdict(0.05), Verdict::Run);
    }

    type Case<'a> = (&'a dyn Fn(&mut SupervisorCore), LimitKind, u32, f64, f64);

    #[test]
    fn each_limit_breach_reports_its_limit_and_value_with_its_default_reaction() {
        let cases: [Case; 12] = [
            (
                &|s| s.check_state(&[0.0, 1.2], &[0.0; 2], &[0.0; 2], &[0.0, 0.0, 1.0]),
                LimitKind::JointPosition,
                1,
                1.0,
                1.2,
            ),
            (
                &|s| s.check_state(&[0.0; 2], &[-0.6, 0.0], &[0.0; 2], &[0.0, 0.0, 1.0]),
                LimitKind::JointSpeed,
                0,
                0.5,
                -0.6,
            ),
            (
                &|s| s.check_state(&[0.0; 2], &[0.0; 2], &[0.0, 60.0], &[0.0, 0.0, 1.0]),
                LimitKind::JointTorque,
                1,
                50.0,
                60.0,
            ),
            (
                &|s| s.check_state(&[0.0; 2], &[0.0; 2], &[0.0; 2], &[0.0, 0.0, -0.1]),
                LimitKind::Workspace,
                2,
                0.0,
                -0.1,
            ),
            (
                &|s| s.check_wrench(&[0.0, 0.0, 120.0, 0.0, 0.0, 0.0]),
                LimitKind::Force,
                0,
                100.0,
                120.0,
            ),
            (
                &|s| s.check_wrench(&[0.0, 0.0, 0.0, 0.0, 11.0, 0.0]),
                LimitKind::Moment,
                0,
                10.0,
                11.0,
            ),
            (
                &|s| s.check_cartesian_speed(0.3, 0.0),
                LimitKind::LinearSpeed,
                0,
                0.25,
                0.3,
            ),
            (
                &|s| s.check_cartesian_speed(0.0, 1.5),
                LimitKind::AngularSpeed,
                0,
                1.0,
                1.5,
            ),
            (
                &|s| s.check_deviation(0.25, 0.0),
                LimitKind::Deviation,
                0,
                0.2,
                0.25,
            ),
            (
                &|s| s.check_wrench_rate(&[0.0; 6], &[60.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.01),
                LimitKind::ForceRate,
                0,
                5000.0,
                6000.0,
            ),
            (
                &|s| {
                    s.check_energy(0.0, -2.0, 1);
                    s.check_energy(0.5, -1.5, 1);
                },
                LimitKind::Passivity,
                0,
                0.1,
                0.5,
            ),
            (
                &|s| s.refused_samples(3),
                LimitKind::RefusedSamples,
                0,
                0.0,
                3.0,
            ),
        ];
        let d = Reactions::default();
        for (apply, what, index, limit, value) in cases {
            let mut s = running();
            apply(&mut s);
            let reason = HoldReason::Limit {
                what,
                index,
                limit,
                value,
            };
            let v = s.verdict(0.05);
            let cause = v.cause().unwrap();
            let HoldReason::Limit {
                what: w,
                index: i,
                limit: l,
                value: x,
            } = cause
            else {
                panic!("{v:?}");
            };
            assert_eq!((w, i), (what, index));
            assert!(
                (l - limit).abs() < 1e-9 && (x - value).abs() < 1e-9,
                "{v:?}"
            );
            assert!(reason.text().contains(&format!("{value:.4}")));
            let expected = d.of(&reason);
            match (expected, v) {
                (Reaction::Warn, Verdict::Warn(_))
                | (Reaction::Hold, Verdict::Hold(_))
                | (Reaction::Stop, Verdict::Stop(_)) => {}
                _ => panic!("{what:?}: {v:?}, expected {expected:?}"),
            }
        }
    }

    #[test]
    fn a_stop_stays_until_reset_a_hold_clears_by_itself_a_warning_at_once() {
        // stop: the workspace
        let mut s = running();
        s.check_state(&[0.0; 2], &[0.0; 2], &[0.0; 2], &[0.0, 0.0, -0.1]);
        let stop = s.verdict(0.01);
        assert!(matches!(stop, Verdict::Stop(_)));
        calm(&mut s);
        assert_eq!(s.verdict(0.02), stop, "cleared, still stopped");
        s.heartbeat(Process::Servo, 5.0);
        assert_eq!(s.verdict(5.0), stop, "seconds later, still stopped");
        s.reset();
        assert_eq!(s.verdict(5.01), Verdict::Run);
        // hold: the deviation; released HOLD_RELEASE_S after the cause cleared
        let mut s = running();
        s.check_deviation(0.3, 0.0);
        let hold = s.verdict(0.0);
        assert!(matches!(hold, Verdict::Hold(_)));
        s.heartbeat(Process::Servo, 0.3);
        assert_eq!(s.verdict(0.3), hold, "within the release time");
        s.heartbeat(Process::Servo, 0.6);
        assert_eq!(s.verdict(0.6), Verdict::Run, "released");
        // warn: refused samples; the cell runs
        let mut s = running();
        s.refused_samples(1);
        assert!(matches!(s.verdict(0.0), Verdict::Warn(_)));
        assert!(s.verdict(0.0).runs());
        assert_eq!(s.verdict(0.01), Verdict::Run);
    }

    #[test]
    fn the_worst_reaction_wins_and_the_first_cause_is_kept() {
        let mut s = running();
        s.refused_samples(1);
        s.check_deviation(0.3, 0.0);
        s.check_wrench(&[0.0, 0.0, 120.0, 0.0, 0.0, 0.0]);
        s.check_wrench(&[0.0, 0.0, 130.0, 0.0, 0.0, 0.0]);
        let v = s.verdict(0.0);
        let Verdict::Stop(HoldReason::Limit { what, value, .. }) = v else {
            panic!("{v:?}");
        };
        assert_eq!(what, LimitKind::Force);
        assert_eq!(value, 120.0, "the first breach is kept");
    }

    #[test]
    fn a_hold_shows_the_cause_that_holds_it_now_and_the_operator_first() {
        let mut s = running();
        s.check_fresh(Watched::Reference, 0.2, 0.05);
        assert!(matches!(
            s.verdict(0.0),
            Verdict::Hold(HoldReason::Stale { .. })
        ));
        // the stale topic clears while the operator holds: the operator's hold is shown
        s.operator_hold(true);
        s.check_fresh(Watched::Reference, 0.2, 0.05);
        assert_eq!(s.verdict(0.01), Verdict::Hold(HoldReason::Operator));
        assert_eq!(s.verdict(0.02), Verdict::Hold(HoldReason::Operator));
    }

    #[test]
    fn reactions_are_configurable() {
        let r = Reactions {
            wrench: Reaction::Warn,
            ..Reactions::default()
        };
        let mut s = running().with_reactions(r);
        s.check_wrench(&[0.0, 0.0, 120.0, 0.0, 0.0, 0.0]);
        assert!(matches!(s.verdict(0.0), Verdict::Warn(_)));
    }

    #[test]
    fn heartbeats_freshness_gaps_non_finite_and_the_operator() {
        let mut s = SupervisorCore::new(&[(Process::Servo, 0.1), (Process::Admittance, 0.1)]);
        assert!(matches!(
            s.verdict(0.0),
            Verdict::Hold(HoldReason::NotStarted(Process::Servo))
        ));
        s.heartbeat(Process::Servo, 0.0);
        s.heartbeat(Process::Admittance, 0.0);
        // released once HOLD_RELEASE_S clear
        assert!(matches!(s.verdict(0.05), Verdict::Hold(_)));
        s.heartbeat(Process::Servo, 0.6);
        s.heartbeat(Process::Admittance, 0.6);
        assert_eq!(s.verdict(0.6), Verdict::Run);
        s.heartbeat(Process::Servo, 0.8);
        assert!(matches!(
            s.verdict(0.8),
            Verdict::Hold(HoldReason::Missing(Process::Admittance))
        ));
        let mut s = running();
        s.check_fresh(Watched::Reference, 0.2, 0.05);
        let v = s.verdict(0.0);
        assert_eq!(
            v,
            Verdict::Hold(HoldReason::Stale {
                topic: Watched::Reference as u32,
                limit: 0.05,
                value: 0.2
            })
        );
        assert_eq!(v.cause().unwrap().code(), 601);
        assert!(v.cause().unwrap().text().contains("200 ms"));
        let mut s = running();
        s.sequence_gap(Watched::RawWrench, 5);
        let v = s.verdict(0.0);
        assert!(matches!(
            v,
            Verdict::Warn(HoldReason::SequenceGap { missing: 5, .. })
        ));
        let mut s = running();
        s.not_finite(Watched::Wrench as u32);
        assert!(matches!(
            s.verdict(0.0),
            Verdict::Stop(HoldReason::NotFinite(2))
        ));
        let mut s = running();
        s.operator_hold(true);
        assert_eq!(s.verdict(0.0), Verdict::Hold(HoldReason::Operator));
        s.heartbeat(Process::Servo, 5.0);
        assert_eq!(s.verdict(5.0), Verdict::Hold(HoldReason::Operator));
        s.operator_hold(false);
        s.heartbeat(Process::Servo, 5.6);
        assert_eq!(s.verdict(5.6), Verdict::Run);
    }

    #[test]
    fn the_passivity_window_forgets_old_energy_and_restarts_with_the_account() {
        let mut s = running();
        // 0.2 J generated slowly over 10 s: 0.02 J per 1 s window, under 0.1 J
        for k in 0..=100 {
            let t = f64::from(k) * 0.1;
            s.heartbeat(Process::Servo, t);
            s.check_energy(t, 0.002 * f64::from(k), 3);
            assert_eq!(s.verdict(t), Verdict::Run, "at {t} s");
        }
        // the account restarts from zero (a new admittance): no false rise
        s.check_energy(10.1, 0.0, 4);
        s.heartbeat(Process::Servo, 10.1);
        assert_eq!(s.verdict(10.1), Verdict::Run);
        // 0.15 J within a window: a breach
        s.check_energy(10.2, 0.15, 4);
        assert!(matches!(s.verdict(10.2), Verdict::Stop(_)));
    }

    #[test]
    fn an_ordered_gain_change_trips_nothing_and_hides_no_generation() {
        let mut s = running();
        // at rest, account flat at -0.5 J (dissipated); cycles 10 per 0.01 s
        for k in 0..50u64 {
            let t = k as f64 * 0.01;
            s.heartbeat(Process::Servo, t);
            s.check_energy_at(t, -0.5, 1, k * 10);
            assert_eq!(s.verdict(t), Verdict::Run);
        }
        // a stiffer spring while deflected: +0.5 J stored from cycle 500 on, announced first
        s.gain_change(1, 500, 0.5);
        // an account of an earlier cycle does not carry it yet
        s.check_energy_at(0.5, -0.5, 1, 490);
        s.heartbeat(Process::Servo, 0.5);
        assert_eq!(s.verdict(0.5), Verdict::Run);
        for k in 50..80u64 {
            let t = k as f64 * 0.01;
            s.heartbeat(Process::Servo, t);
            s.check_energy_at(t, 0.0, 1, k * 10);
            assert_eq!(s.verdict(t), Verdict::Run, "at {t} s");
        }
        // the same jump unannounced is a breach: the monitor still sees the account
        let mut u = running();
        u.check_energy_at(0.0, -0.5, 1, 0);
        u.check_energy_at(0.01, 0.0, 1, 10);
        assert!(matches!(u.verdict(0.01), Verdict::Stop(_)));
        // after the change the law's own generation is watched as ever: 0.15 J more trips it
        s.check_energy_at(0.8, 0.15, 1, 800);
        assert!(matches!(s.verdict(0.8), Verdict::Stop(_)));
        // a jump above the bound (1 J by default) is not taken off: a tenfold stiffer spring at
        // 5 cm stores 2.25 J more, and trips the monitor
        let mut big = running();
        big.check_energy_at(0.0, -0.5, 1, 0);
        big.gain_change(1, 10, 2.25);
        big.check_energy_at(0.01, 1.75, 1, 10);
        assert!(matches!(big.verdict(0.01), Verdict::Stop(_)));
        let mut allowed = running().with_gain_change_energy(3.0);
        allowed.check_energy_at(0.0, -0.5, 1, 0);
        allowed.gain_change(1, 10, 2.25);
        allowed.check_energy_at(0.01, 1.75, 1, 10);
        allowed.heartbeat(Process::Servo, 0.01);
        assert_eq!(allowed.verdict(0.01), Verdict::Run);
        // a change of another account (a restarted admittance) is not taken off this one
        let mut r = running();
        r.gain_change(7, 0, 0.5);
        r.check_energy_at(0.0, 0.0, 8, 0);
        r.check_energy_at(0.01, 0.5, 8, 10);
        assert!(matches!(r.verdict(0.01), Verdict::Stop(_)));
    }

    #[test]
    fn the_servos_own_hold_is_no_breach() {
        let mut s = running();
        s.breach(HoldReason::Servo {
            hold: bus::ServoStatus::HOLD_LINK,
            link_state: bus::ServoStatus::LINK_MONITOR,
            link_quality: 3,
        });
        assert_eq!(s.verdict(0.05), Verdict::Run);
    }

    #[test]
    fn without_limits_nothing_is_checked() {
        let mut s = SupervisorCore::new(&[(Process::Servo, 0.1)]);
        s.heartbeat(Process::Servo, 0.0);
        s.check_state(&[100.0], &[100.0], &[100.0], &[100.0, 0.0, 0.0]);
        s.check_wrench(&[1e6; 6]);
        s.check_cartesian_speed(10.0, 10.0);
        s.check_energy(0.0, 0.0, 1);
        s.check_energy(0.1, 100.0, 1);
        assert_eq!(s.verdict(0.05), Verdict::Run);
    }
}
