//! `admittance.trigger` in lockstep, where the delay from an F/T sample to the first command
//! that used it counts whole servo cycles and is exact (docs/cell.md, "What starts an
//! admittance cycle"). The simulator publishes the sample of cycle `j` with measurement `j`,
//! before the servo's command `j`; with 1 kHz and 500 Hz the admittance runs every second
//! cycle:
//!
//! - the timer: on the cycles `k` that are multiples of 2; the sample of cycle `j` is first used
//!   by command `j` when `j` is even, by command `j + 1` when it is odd (`j mod 2` cycles, at
//!   most the ratio less one);
//! - the sensor: on the cycles whose sample's sequence `s` is a multiple of 2; the sample is
//!   first used `s mod 2` cycles after its own.
//!
//! With both, each reference's newest sample (`CompliantReference::wrench_sequence`, what
//! `cell_latency` measures) reaches the robot in the command of its own cycle: 0 cycles.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bus::{Cell, CompliantReference, FtSample, JointCommand, Process};

use e2e::{Client, Processes, config, unique};

/// What a client saw of a lockstep cell, by servo cycle.
#[derive(Default)]
struct Seen {
    /// Sensor sequence -> the cycle its sample came with.
    sample_cycle: HashMap<u64, u64>,
    /// Reference stamp -> (its cycle, its newest sample's sequence).
    reference: HashMap<u64, (u64, u64)>,
    /// Cycle -> the stamp of the reference its command followed.
    command: HashMap<u64, u64>,
}

/// Runs the lockstep cell with `trigger` and watches `cycles` servo cycles of it tracking.
fn watch(trigger: &str, cycles: u64) -> Seen {
    let name = unique(&format!("trigger-{trigger}"));
    let cfg = config(&name);
    let text = std::fs::read_to_string(&cfg).unwrap();
    assert!(
        text.contains("trigger = \"sensor\""),
        "the shipped file says its trigger"
    );
    std::fs::write(
        &cfg,
        text.replace("trigger = \"sensor\"", &format!("trigger = \"{trigger}\"")),
    )
    .unwrap();
    let _p = Processes::start(&cfg, &name);
    let mut c = Client::open(&name);
    let cell = Cell::open(&name, Process::Client).unwrap();
    let mut ft = cell.subscriber::<FtSample>().unwrap();
    let mut refs = cell.subscriber::<CompliantReference>().unwrap();
    let mut cmds = cell.subscriber::<JointCommand>().unwrap();
    c.until("the cell tracking", Duration::from_secs(60), |c| {
        c.running && c.state.is_some_and(|s| s.mode == 1)
    });
    let mut seen = Seen::default();
    let k0 = c.cycle();
    let t = Instant::now();
    let mut newest = 0;
    while newest < k0 + cycles {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "{trigger}: cycle {newest} of {}",
            k0 + cycles
        );
        let _ = ft.for_each(|s| {
            seen.sample_cycle
                .insert(s.sensor_sequence, s.header.sequence);
        });
        let _ = refs.for_each(|r| {
            seen.reference.insert(
                r.header.timestamp_ns,
                (r.header.sequence, r.wrench_sequence),
            );
        });
        let _ = cmds.for_each(|m| {
            if m.reference_stamp_ns != 0 {
                seen.command.insert(m.header.sequence, m.reference_stamp_ns);
                newest = newest.max(m.header.sequence);
            }
        });
        std::thread::sleep(Duration::from_millis(1));
    }
    seen
}

impl Seen {
    /// Per reference: (its cycle, its newest sample's sequence, the delay in cycles from that
    /// sample's cycle to the first command that followed the reference), where every command
    /// from the sample's cycle to that one was seen.
    fn per_reference(&self) -> Vec<(u64, u64, u64)> {
        let mut out: Vec<(u64, u64, u64)> = self
            .reference
            .iter()
            .filter_map(|(stamp, &(k, s))| {
                let j = *self.sample_cycle.get(&s)?;
                (j..j + 8)
                    .map_while(|c| Some((c, self.command.get(&c)?)))
                    .find(|(_, used)| *used == stamp)
                    .map(|(c, _)| (k, s, c - j))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Per sample: (its cycle, its sequence, the delay in cycles to the first command whose
    /// reference had taken it), where every cycle up to that command was seen.
    fn per_sample(&self) -> Vec<(u64, u64, u64)> {
        let mut out = Vec::new();
        for (&s, &j) in &self.sample_cycle {
            for k in j..j + 8 {
                let Some(stamp) = self.command.get(&k) else {
                    break;
                };
                let Some(&(_, used)) = self.reference.get(stamp) else {
                    break;
                };
                if used >= s {
                    out.push((j, s, k - j));
                    break;
                }
            }
        }
        out.sort_unstable();
        out
    }
}

fn check(trigger: &str, seen: &Seen) {
    let ratio = 2;
    let refs = seen.per_reference();
    let samples = seen.per_sample();
    eprintln!(
        "{trigger}: {} references, {} samples evaluated",
        refs.len(),
        samples.len()
    );
    assert!(refs.len() > 100, "{trigger}: {} references", refs.len());
    assert!(samples.len() > 200, "{trigger}: {} samples", samples.len());
    for &(k, s, delay) in &refs {
        // the admittance's cycles: the timer's on the multiples of the ratio, the sensor's on
        // the samples whose sequence is a multiple of it
        match trigger {
            "timer" => assert_eq!(k % ratio, 0, "timer: a reference of cycle {k}"),
            _ => assert_eq!(
                (s % ratio, seen.sample_cycle.get(&s)),
                (0, Some(&k)),
                "sensor: the reference of cycle {k} took sample {s}"
            ),
        }
        // its newest sample reaches the robot in the command of its own cycle
        assert_eq!(delay, 0, "{trigger}: reference of cycle {k}, sample {s}");
    }
    let mut worst = 0;
    let mut both = [false; 2];
    for &(j, s, delay) in &samples {
        let expected = match trigger {
            "timer" => (ratio - j % ratio) % ratio,
            _ => (ratio - s % ratio) % ratio,
        };
        assert_eq!(
            delay, expected,
            "{trigger}: the sample of cycle {j} (sequence {s}) first used {delay} cycles later"
        );
        worst = worst.max(delay);
        both[delay as usize] = true;
    }
    eprintln!(
        "{trigger}: every sample used within {worst} cycles of its own, exactly as the rule says"
    );
    assert_eq!(worst, ratio - 1, "{trigger}");
    assert!(both[0] && both[1], "{trigger}: both delays seen");
}

#[test]
fn the_delay_from_an_f_t_sample_to_its_first_command_is_exact_for_both_triggers() {
    let timer = watch("timer", 1500);
    check("timer", &timer);
    let sensor = watch("sensor", 1500);
    check("sensor", &sensor);
}
