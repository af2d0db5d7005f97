//! A record of every wake of a loop (its deadline, lateness and skipped deadlines) in memory
//! reserved up front, for benchmarks that compare parts of one run (the histograms of
//! [`crate::CycleStatistics`] cover a whole run only).

use std::io::Write;

use crate::Wake;

/// One recorded wake: 16 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TracedWake {
    /// The deadline (`CLOCK_MONOTONIC` ns).
    pub deadline_ns: u64,
    /// How late the wake came (ns), saturated at `u32::MAX` (4.3 s).
    pub lateness_ns: u32,
    /// Deadlines skipped, saturated at `u32::MAX`.
    pub missed: u32,
}

/// Wakes in a buffer of fixed capacity: [`WakeTrace::record`] never allocates; wakes beyond
/// the capacity are counted, not kept.
#[derive(Clone, Debug)]
pub struct WakeTrace {
    wakes: Vec<TracedWake>,
    dropped: u64,
}

impl WakeTrace {
    /// Room for `capacity` wakes (16 bytes each), reserved now.
    #[must_use]
    pub fn with_capacity(capacity: usize) -> WakeTrace {
        WakeTrace {
            wakes: Vec::with_capacity(capacity),
            dropped: 0,
        }
    }

    /// Keeps `wake`, or counts it as dropped when the buffer is full. No allocation.
    #[inline]
    pub fn record(&mut self, wake: &Wake) {
        if self.wakes.len() < self.wakes.capacity() {
            self.wakes.push(TracedWake {
                deadline_ns: wake.deadline_ns,
                lateness_ns: u32::try_from(wake.lateness_ns).unwrap_or(u32::MAX),
                missed: u32::try_from(wake.missed).unwrap_or(u32::MAX),
            });
        } else {
            self.dropped += 1;
        }
    }

    /// The wakes kept, oldest first.
    #[must_use]
    pub fn wakes(&self) -> &[TracedWake] {
        &self.wakes
    }

    /// Wakes that came when the buffer was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the wakes as text: a header line `# deadline_ns lateness_ns missed (dropped D)`,
    /// then one line per wake.
    ///
    /// # Errors
    /// The writer's.
    pub fn write_to(&self, mut out: impl Write) -> std::io::Result<()> {
        writeln!(
            out,
            "# deadline_ns lateness_ns missed (dropped {})",
            self.dropped
        )?;
        for w in &self.wakes {
            writeln!(out, "{} {} {}", w.deadline_ns, w.lateness_ns, w.missed)?;
        }
        out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wake(deadline_ns: u64, lateness_ns: u64, missed: u64) -> Wake {
        Wake {
            cycle: 0,
            deadline_ns,
            woke_ns: deadline_ns + lateness_ns,
            lateness_ns,
            missed,
            next_deadline_ns: deadline_ns + (missed + 1) * 1_000_000,
        }
    }

    #[test]
    fn keeps_wakes_up_to_its_capacity_without_growing_and_counts_the_rest() {
        let mut t = WakeTrace::with_capacity(3);
        let cap = t.wakes.capacity();
        for k in 0..(cap as u64 + 2) {
            t.record(&wake(k * 1_000_000, 1000 + k, 0));
        }
        assert_eq!(t.wakes.capacity(), cap, "the buffer grew");
        assert_eq!(t.wakes().len(), cap);
        assert_eq!(t.dropped(), 2);
        assert_eq!(t.wakes()[1].lateness_ns, 1001);
    }

    #[test]
    fn saturates_and_writes_one_line_per_wake() {
        let mut t = WakeTrace::with_capacity(2);
        t.record(&wake(5, 10_000_000_000, 3));
        t.record(&wake(1_000_005, 42, 0));
        t.record(&wake(2_000_005, 42, 0));
        let mut out = Vec::new();
        t.write_to(&mut out).unwrap_or_default();
        let text = String::from_utf8(out).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "# deadline_ns lateness_ns missed (dropped 1)");
        assert_eq!(lines[1], format!("5 {} 3", u32::MAX));
        assert_eq!(lines[2], "1000005 42 0");
        assert_eq!(lines.len(), 3);
    }
}
