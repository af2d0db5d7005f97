//! The export policy: which topics leave the host, and at what rate.
//!
//! Every topic of [`bus::TOPICS`] but [`remote::NEVER_EXPORTED`] is exported; each has a
//! [`RateLimiter`] at its configured rate (`[gateway.rates]`). The list of message types is
//! [`visit_all`]: the exporter is built by visiting it, and skips the never-exported ones
//! itself ([`remote::exportable`]), whatever a caller asks.

/// Something done once per message type of the cell ([`visit_all`]).
pub trait TopicVisitor {
    /// Called for topic type `T`.
    fn visit<T: bus::Topic>(&mut self);
}

/// Visits every message type of the cell, in [`bus::TOPICS`] order.
pub fn visit_all(v: &mut impl TopicVisitor) {
    use bus::{
        AdmittanceEnergy, AdmittanceGains, AdmittanceGainsInForce, CellStatus, CompliantReference,
        FtSample, Goal, Heartbeat, InnerLoopConditioning, JointCommand, JointMeasurement,
        OperatorCommand, RobotState, ServoStatus, SimFault, SimPush, SupervisorCommand,
        WrenchState,
    };
    v.visit::<JointCommand>();
    v.visit::<JointMeasurement>();
    v.visit::<FtSample>();
    v.visit::<RobotState>();
    v.visit::<WrenchState>();
    v.visit::<CompliantReference>();
    v.visit::<Goal>();
    v.visit::<SupervisorCommand>();
    v.visit::<CellStatus>();
    v.visit::<Heartbeat>();
    v.visit::<SimPush>();
    v.visit::<OperatorCommand>();
    v.visit::<AdmittanceEnergy>();
    v.visit::<AdmittanceGains>();
    v.visit::<SimFault>();
    v.visit::<ServoStatus>();
    v.visit::<AdmittanceGainsInForce>();
    v.visit::<InnerLoopConditioning>();
}

/// The names of the exported topics, in [`bus::TOPICS`] order.
#[must_use]
pub fn exported() -> Vec<&'static str> {
    bus::TOPICS
        .iter()
        .map(|t| t.name)
        .filter(|n| remote::exportable(n))
        .collect()
}

/// Lets through at most `rate` messages per second of a topic, by the messages' own
/// timestamps: a message passes when it is due, and the next one is due a period after the
/// previous due time (not after the message), so that a source faster than the rate is
/// delivered at the rate itself, however its messages fall. A message up to half a period
/// early passes (a source at about the rate is not halved by its jitter); after a silence of
/// more than a period the schedule starts again from the message (no burst to catch up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateLimiter {
    /// The period (ns); 0: every message passes.
    period_ns: u64,
    /// When the next message is due (ns); `None` before the first.
    due_ns: Option<u64>,
}

impl RateLimiter {
    /// A limiter at `rate_hz` (`None`: the full rate, every message).
    #[must_use]
    pub fn new(rate_hz: Option<f64>) -> RateLimiter {
        let period_ns = match rate_hz {
            Some(hz) if hz.is_finite() && hz > 0.0 => (1e9 / hz).round().max(1.0) as u64,
            _ => 0,
        };
        RateLimiter {
            period_ns,
            due_ns: None,
        }
    }

    /// Whether a message stamped `t_ns` passes.
    pub fn admit(&mut self, t_ns: u64) -> bool {
        if self.period_ns == 0 {
            return true;
        }
        let p = self.period_ns;
        let Some(due) = self.due_ns else {
            self.due_ns = Some(t_ns.saturating_add(p));
            return true;
        };
        if t_ns.saturating_add(p / 2) < due {
            return false;
        }
        self.due_ns = Some(if t_ns >= due.saturating_add(p) {
            // silent for more than a period: start again from this message
            t_ns.saturating_add(p)
        } else {
            due + p
        });
        true
    }

    /// The period (ns); 0 for the full rate.
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// Messages at `source_hz` for `seconds`, with a deterministic jitter of up to `jitter`
    /// of a source period; returns how many passed a limiter at `rate`.
    fn delivered(rate: Option<f64>, source_hz: f64, seconds: f64, jitter: f64) -> usize {
        let mut l = RateLimiter::new(rate);
        let n = (source_hz * seconds) as u64;
        let period = 1e9 / source_hz;
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        (0..n)
            .filter(|&k| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let u = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let t = 1e9 + k as f64 * period + jitter * period * u;
                l.admit(t as u64)
            })
            .count()
    }

    #[test]
    fn a_faster_source_is_delivered_within_two_percent_of_the_rate() {
        for (rate, source, jitter) in [
            (100.0, 1000.0, 0.0),
            (100.0, 1000.0, 0.9),
            (100.0, 150.0, 0.3),
            (100.0, 333.0, 0.5),
            (30.0, 500.0, 0.9),
            (250.0, 1000.0, 0.2),
        ] {
            let seconds = 20.0;
            let got = delivered(Some(rate), source, seconds, jitter) as f64 / seconds;
            assert!(
                (got - rate).abs() <= 0.02 * rate,
                "{rate} Hz of a {source} Hz source (jitter {jitter}): {got} Hz"
            );
        }
    }

    #[test]
    fn a_source_at_about_the_rate_passes_whole_and_full_rate_passes_everything() {
        // a jitter of up to a quarter of a period either way: nothing is dropped
        assert_eq!(delivered(Some(100.0), 100.0, 10.0, 0.5), 1000);
        // slower than the rate: everything
        assert_eq!(delivered(Some(100.0), 40.0, 10.0, 0.2), 400);
        // the full rate
        assert_eq!(delivered(None, 1000.0, 5.0, 0.9), 5000);
        assert_eq!(RateLimiter::new(None).period_ns(), 0);
        assert_eq!(RateLimiter::new(Some(0.0)).period_ns(), 0);
    }

    #[test]
    fn after_a_silence_the_schedule_restarts_from_the_message_without_a_burst() {
        let mut l = RateLimiter::new(Some(100.0));
        let ms = 1_000_000;
        assert!(l.admit(0));
        assert!(!l.admit(ms));
        assert!(l.admit(10 * ms));
        // a second of silence, then 1 kHz again: the first message, then on the rate again
        // (one of them half a period early at the most)
        let passed: Vec<u64> = (1010..1100)
            .map(|k| k * ms)
            .filter(|&t| l.admit(t))
            .collect();
        assert_eq!(passed.first(), Some(&(1010 * ms)));
        assert!(passed.len() <= 10, "{passed:?}");
        assert!(passed[1] - passed[0] >= 5 * ms, "{passed:?}");
        for w in passed[1..].windows(2) {
            assert_eq!(w[1] - w[0], 10 * ms, "{passed:?}");
        }
    }

    #[test]
    fn the_visited_types_are_every_topic_and_the_exported_ones_leave_out_the_never_exported() {
        struct Names(Vec<&'static str>);
        impl TopicVisitor for Names {
            fn visit<T: bus::Topic>(&mut self) {
                self.0.push(T::NAME);
            }
        }
        let mut v = Names(Vec::new());
        visit_all(&mut v);
        let all: Vec<&str> = bus::TOPICS.iter().map(|t| t.name).collect();
        assert_eq!(v.0, all);
        let out = exported();
        for t in bus::TOPICS {
            assert_eq!(
                out.contains(&t.name),
                !remote::NEVER_EXPORTED.contains(&t.name),
                "{}",
                t.name
            );
        }
        assert_eq!(out.len(), bus::TOPICS.len() - remote::NEVER_EXPORTED.len());
    }
}
