//! When the admittance runs a cycle (`admittance.trigger`, [docs/cell.md]): on its own clock
//! (the timer), or on the arrival of an F/T sample (the sensor), at most once per admittance
//! period. Pure: no clock, no I/O, no allocation; the admittance process asks it in real time
//! ([`SensorGate`]), and in lockstep the servo and the admittance both ask [`lockstep_cycle`],
//! so that they agree on which servo cycles are admittance cycles without a message between
//! them.
//!
//! The sensor trigger's decimation counts the sensor's own sequence (the RDT sequence of a Net
//! F/T, the simulator's sample counter): with `d = ceil(sensor rate / admittance.rate_hz)`, the
//! sequence is cut into slots of `d` samples and a cycle runs on the first sample of each slot
//! that arrives (the one whose sequence is a multiple of `d`, unless it was lost). The
//! admittance's period is then `d` sensor periods: never shorter than `1 / rate_hz`, exactly it
//! when the sensor's rate is a multiple of it (1000 Hz and 500 Hz: every second sample). A
//! sensor that stays silent for a period and a half ([`SensorGate::fallback_at_ns`]) gets a
//! cycle without a sample, and one every period from then on, as the timer would run them: the
//! heartbeat goes on and the wrench's own timeout makes the reference invalid. Such a cycle
//! stands for the slot whose sample did not come: a late sample of that slot does not run a
//! second one.
//!
//! [docs/cell.md]: ../../../docs/cell.md

use cellconfig::AdmittanceTrigger;

/// `admittance.trigger`, resolved against the sensor's rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    /// The admittance's own periodic loop at `admittance.rate_hz`; in lockstep, every
    /// `ratio`-th servo cycle (`k` a multiple of it).
    Timer,
    /// The F/T samples: a cycle on the first sample of each slot of `every` samples of the
    /// sensor's sequence.
    Sensor {
        /// Samples per admittance cycle, at least 1.
        every: u64,
    },
}

impl Trigger {
    /// The trigger of `kind` for a sensor at `sensor_hz` and an admittance at `rate_hz` (both
    /// validated finite and positive): the sensor's samples per cycle `ceil(sensor_hz /
    /// rate_hz)`, at least 1 (a rate a part in 10^9 above a whole multiple counts as it).
    #[must_use]
    pub fn resolve(kind: AdmittanceTrigger, sensor_hz: f64, rate_hz: f64) -> Trigger {
        match kind {
            AdmittanceTrigger::Timer => Trigger::Timer,
            AdmittanceTrigger::Sensor => {
                let ratio = sensor_hz / rate_hz;
                let every = if ratio.is_finite() && ratio > 1.0 {
                    (ratio * (1.0 - 1e-9)).ceil() as u64
                } else {
                    1
                };
                Trigger::Sensor {
                    every: every.max(1),
                }
            }
        }
    }

    /// The admittance's period (ns): `timer_ns` (`1 / rate_hz`) for the timer, `every` sensor
    /// periods of `sensor_hz` for the sensor.
    #[must_use]
    pub fn period_ns(&self, timer_ns: u64, sensor_hz: f64) -> u64 {
        match self {
            Trigger::Timer => timer_ns,
            Trigger::Sensor { every } => ((*every as f64) * 1e9 / sensor_hz).round() as u64,
        }
    }

    /// `"sensor"` or `"timer"`, as the configuration says it.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Trigger::Timer => "timer",
            Trigger::Sensor { .. } => "sensor",
        }
    }
}

/// Lockstep: whether servo cycle `k` is an admittance cycle. `sample` is the sensor sequence of
/// the F/T sample published with measurement `k` (`FtSample::header.sequence == k`), if one
/// was. The timer: `k` a multiple of `ratio` (servo cycles per admittance cycle). The sensor:
/// the cycle whose sample's sequence is a multiple of `every`; a cycle without a sample (a
/// frozen sensor) falls back to `k` a multiple of `every`, so a silent sensor still gets the
/// timer's cycles. Both processes see the same samples, so they agree; the rule keeps no state,
/// so a restarted process agrees at once.
#[must_use]
pub fn lockstep_cycle(trigger: Trigger, ratio: u64, k: u64, sample: Option<u64>) -> bool {
    match trigger {
        Trigger::Timer => k.is_multiple_of(ratio.max(1)),
        Trigger::Sensor { every } => {
            let every = every.max(1);
            sample.map_or(k.is_multiple_of(every), |s| s.is_multiple_of(every))
        }
    }
}

/// Why the sensor trigger runs a cycle now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gate {
    /// The first sample of a new slot arrived.
    Sample,
    /// No cycle for a period and a half: one without a new slot's sample.
    Silent,
    /// Not yet: wait for a sample until this time (ns), then ask again.
    Wait {
        /// When the silent sensor's cycle is due.
        until_ns: u64,
    },
}

/// The sensor trigger in real time: asked at each wake with the newest sample that arrived
/// since, it says whether a cycle runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SensorGate {
    every: u64,
    period_ns: u64,
    grace_ns: u64,
    slot: Option<u64>,
    last_run_ns: u64,
    silent: bool,
}

impl SensorGate {
    /// The gate of `every` samples per cycle and the admittance's period `period_ns`, started
    /// at `now_ns` (the first silent cycle is due a period and a half after it).
    #[must_use]
    pub fn new(every: u64, period_ns: u64, now_ns: u64) -> SensorGate {
        SensorGate {
            every: every.max(1),
            period_ns,
            grace_ns: period_ns / 2,
            slot: None,
            last_run_ns: now_ns,
            silent: false,
        }
    }

    /// When a cycle without a sample is due: a period and a half after the last cycle that
    /// had one (a sample a little late is waited for), a period after a cycle without one.
    #[must_use]
    pub fn fallback_at_ns(&self) -> u64 {
        let grace = if self.silent { 0 } else { self.grace_ns };
        self.last_run_ns
            .saturating_add(self.period_ns)
            .saturating_add(grace)
    }

    /// At `now_ns`, with `newest` the sequence of the newest sample that arrived since the last
    /// call (none: no sample), whether a cycle runs. A sample in another slot than the last
    /// cycle's runs one (a sequence that went backwards, a restarted sensor, too); otherwise a
    /// cycle runs once [`SensorGate::fallback_at_ns`] has passed, standing for the next slot.
    pub fn decide(&mut self, now_ns: u64, newest: Option<u64>) -> Gate {
        if let Some(s) = newest {
            let slot = s / self.every;
            if self.slot != Some(slot) {
                self.slot = Some(slot);
                self.last_run_ns = now_ns;
                self.silent = false;
                return Gate::Sample;
            }
        }
        let due = self.fallback_at_ns();
        if now_ns >= due {
            self.last_run_ns = now_ns;
            self.silent = true;
            self.slot = self.slot.map(|s| s.wrapping_add(1));
            return Gate::Silent;
        }
        Gate::Wait { until_ns: due }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_samples_per_cycle_are_the_ratio_of_the_rates_rounded_up() {
        let s = AdmittanceTrigger::Sensor;
        assert_eq!(
            Trigger::resolve(s, 1000.0, 500.0),
            Trigger::Sensor { every: 2 }
        );
        assert_eq!(
            Trigger::resolve(s, 7000.0, 500.0),
            Trigger::Sensor { every: 14 }
        );
        assert_eq!(
            Trigger::resolve(s, 1000.0, 300.0),
            Trigger::Sensor { every: 4 }
        );
        assert_eq!(
            Trigger::resolve(s, 1000.0, 1000.0),
            Trigger::Sensor { every: 1 }
        );
        // a sensor slower than the admittance: every sample
        assert_eq!(
            Trigger::resolve(s, 200.0, 500.0),
            Trigger::Sensor { every: 1 }
        );
        assert_eq!(
            Trigger::resolve(AdmittanceTrigger::Timer, 1000.0, 500.0),
            Trigger::Timer
        );
        // the period: whole sensor periods, never shorter than 1 / rate_hz
        assert_eq!(
            Trigger::Sensor { every: 2 }.period_ns(2 * MS, 1000.0),
            2 * MS
        );
        assert_eq!(
            Trigger::Sensor { every: 4 }.period_ns(3_333_333, 1000.0),
            4 * MS
        );
        assert_eq!(Trigger::Timer.period_ns(3_333_333, 1000.0), 3_333_333);
    }

    #[test]
    fn a_1_khz_sensor_runs_a_500_hz_admittance_on_every_second_sample() {
        let mut g = SensorGate::new(2, 2 * MS, 0);
        let mut runs = Vec::new();
        for s in 0..20u64 {
            // a little jitter on each arrival does not matter: the sequence decides
            let t = s * MS + (s % 3) * 300_000;
            if g.decide(t, Some(s)) == Gate::Sample {
                runs.push(s);
            }
        }
        assert_eq!(runs, (0..20).step_by(2).collect::<Vec<_>>());
    }

    #[test]
    fn a_lost_sample_moves_the_cycle_to_the_next_one_of_its_slot_only() {
        let mut g = SensorGate::new(2, 2 * MS, 0);
        let mut runs = Vec::new();
        for s in [0u64, 1, 2, 3, /* 4 lost */ 5, 6, 7, 8] {
            if g.decide(s * MS, Some(s)) == Gate::Sample {
                runs.push(s);
            }
        }
        assert_eq!(runs, [0, 2, 5, 6, 8]);
        // several samples at one wake: the newest decides, one cycle
        let mut g = SensorGate::new(2, 2 * MS, 0);
        assert_eq!(g.decide(0, Some(0)), Gate::Sample);
        assert_eq!(g.decide(3 * MS, Some(3)), Gate::Sample);
        assert!(matches!(g.decide(3 * MS, None), Gate::Wait { .. }));
    }

    #[test]
    fn at_most_one_cycle_per_slot_whatever_the_wakes() {
        // samples in bursts and repeats: never two cycles in one slot of the sequence
        let mut g = SensorGate::new(3, 3 * MS, 0);
        let mut slots = Vec::new();
        let mut t = 0;
        for s in [0u64, 0, 1, 1, 2, 3, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12] {
            t += 200_000;
            if g.decide(t, Some(s)) == Gate::Sample {
                slots.push(s / 3);
            }
        }
        assert_eq!(slots, [0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_silent_sensor_gets_a_cycle_a_period_and_a_half_after_the_last_then_every_period() {
        let mut g = SensorGate::new(2, 2 * MS, 0);
        assert_eq!(g.decide(0, Some(0)), Gate::Sample);
        assert_eq!(g.decide(MS, Some(1)), Gate::Wait { until_ns: 3 * MS });
        assert_eq!(g.decide(2_999_999, None), Gate::Wait { until_ns: 3 * MS });
        assert_eq!(g.decide(3 * MS, None), Gate::Silent);
        assert_eq!(g.decide(3 * MS + 1, None), Gate::Wait { until_ns: 5 * MS });
        assert_eq!(g.decide(5 * MS, None), Gate::Silent);
        // the sensor back: a sample of the slot a silent cycle stood for does not run again,
        // the next slot's does
        let mut g = SensorGate::new(2, 2 * MS, 0);
        assert_eq!(g.decide(0, Some(0)), Gate::Sample);
        assert_eq!(g.decide(3 * MS, None), Gate::Silent);
        assert!(matches!(g.decide(3 * MS + 100, Some(2)), Gate::Wait { .. }));
        assert!(matches!(g.decide(3 * MS + 200, Some(3)), Gate::Wait { .. }));
        assert_eq!(g.decide(4 * MS, Some(4)), Gate::Sample);
        // a sequence gone backwards (a restarted sensor) runs too
        assert_eq!(g.decide(5 * MS, Some(0)), Gate::Sample);
        // before any sample: silent cycles from the start
        let mut g = SensorGate::new(2, 2 * MS, 5 * MS);
        assert_eq!(g.decide(5 * MS, None), Gate::Wait { until_ns: 8 * MS });
        assert_eq!(g.decide(8 * MS, None), Gate::Silent);
    }

    #[test]
    fn in_lockstep_the_sensor_cycles_are_those_of_the_multiples_of_its_sequence() {
        let sensor = Trigger::Sensor { every: 2 };
        // the simulator's sequence one ahead of the cycle: the odd cycles
        let cycles: Vec<u64> = (0..8)
            .filter(|&k| lockstep_cycle(sensor, 2, k, Some(k + 1)))
            .collect();
        assert_eq!(cycles, [1, 3, 5, 7]);
        // no sample in a cycle: the timer's cycles
        assert!(lockstep_cycle(sensor, 2, 4, None));
        assert!(!lockstep_cycle(sensor, 2, 5, None));
        // the timer ignores the samples
        let timer: Vec<u64> = (0..8)
            .filter(|&k| lockstep_cycle(Trigger::Timer, 2, k, Some(k + 1)))
            .collect();
        assert_eq!(timer, [0, 2, 4, 6]);
        assert!(
            lockstep_cycle(Trigger::Timer, 0, 3, None),
            "a ratio of 0 is 1"
        );
    }
}
