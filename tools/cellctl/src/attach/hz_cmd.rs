//! `cellctl hz TOPIC`: rate, sequence gaps and the min/max interval, once a second.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bus::Topic;
use clap::Args;

use super::{CellArg, POLL, Source, Stream, check_topic, emit, input, parse_duration, source};
use crate::CliError;

/// Arguments of `cellctl hz`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl hz state\n  cellctl hz ft/raw --for 5s\n\n\
Gaps are counted per publisher from the header's sequence numbers (heartbeats per sender; \
the other multi-writer topics, goal and sim/push, as one stream). On reference and wrench the \
sequence is the servo cycle they answer, so their gaps are shown as cycle gaps, not losses. Intervals are between the \
publishers' own timestamps, so they do not depend on when cellctl woke up.\n\n\
Exit status: 0 ok, 1 output failed, 2 bad input, 3 no such cell."
)]
pub struct HzArgs {
    /// The topic, as in bus::TOPICS.
    topic: String,
    /// Stop after this long (2s, 500ms, 2); without it, run until Ctrl-C.
    #[arg(long = "for", value_name = "DURATION")]
    for_: Option<String>,
    /// The window of each line.
    #[arg(long, value_name = "DURATION", default_value = "1s")]
    window: String,
    #[command(flatten)]
    cell: CellArg,
}

#[derive(Default)]
struct Window {
    messages: u64,
    lost: u64,
    out_of_order: u64,
    min_ns: Option<u64>,
    max_ns: Option<u64>,
}

#[derive(Default)]
struct Totals {
    messages: u64,
    lost: u64,
}

fn hz<T: Topic + Stream>(
    cell: &Source,
    name: &str,
    run_for: Option<Duration>,
    window: Duration,
) -> Result<(), CliError> {
    let mut sub = cell.subscriber::<T>()?;
    // last (sequence, timestamp) per publisher
    let mut last: HashMap<u32, (u64, u64)> = HashMap::new();
    let start = Instant::now();
    let mut w = Window::default();
    let mut w_start = Instant::now();
    let mut total = Totals::default();
    let mut seen = Vec::new();
    loop {
        let done = super::stopped() || run_for.is_some_and(|d| start.elapsed() >= d);
        if done || w_start.elapsed() >= window {
            let secs = w_start.elapsed().as_secs_f64().max(1e-9);
            let ms =
                |v: Option<u64>| v.map_or("-".to_string(), |n| format!("{:.3}", n as f64 * 1e-6));
            let lost = if super::gaps_are_losses(name) {
                format!("lost {}", w.lost)
            } else {
                // the sequence is the servo cycle answered: gaps are no losses
                format!("cycle gaps {}", w.lost)
            };
            let line = format!(
                "{name}: {:9.1} Hz  {:6} msgs  {lost}{}  interval min {} ms max {} ms  ({} publisher(s))",
                w.messages as f64 / secs,
                w.messages,
                if w.out_of_order > 0 {
                    format!(" (out of order or restarted: {})", w.out_of_order)
                } else {
                    String::new()
                },
                ms(w.min_ns),
                ms(w.max_ns),
                last.len()
            );
            if !emit(&line)? {
                return Ok(());
            }
            total.messages += w.messages;
            total.lost += w.lost;
            w = Window::default();
            w_start = Instant::now();
        }
        if done {
            let secs = start.elapsed().as_secs_f64().max(1e-9);
            emit(&format!(
                "{name}: total {} msgs in {:.1} s ({:.1} Hz), {} {}",
                total.messages,
                secs,
                total.messages as f64 / secs,
                if super::gaps_are_losses(name) {
                    "lost"
                } else {
                    "cycle gaps (the sequence is the servo cycle: not losses)"
                },
                total.lost
            ))?;
            return Ok(());
        }
        seen.clear();
        sub.for_each(|m| seen.push((m.stream(), m.header().sequence, m.header().timestamp_ns)))?;
        if seen.is_empty() {
            std::thread::sleep(POLL);
            continue;
        }
        for &(stream, seq, ts) in &seen {
            w.messages += 1;
            if let Some((s0, t0)) = last.get(&stream).copied() {
                if seq > s0 {
                    w.lost += seq - s0 - 1;
                    let dt = ts.saturating_sub(t0);
                    w.min_ns = Some(w.min_ns.map_or(dt, |m| m.min(dt)));
                    w.max_ns = Some(w.max_ns.map_or(dt, |m| m.max(dt)));
                } else {
                    w.out_of_order += 1;
                }
            }
            last.insert(stream, (seq, ts));
        }
    }
}

/// Runs `cellctl hz`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &HzArgs) -> Result<(), CliError> {
    let topic = check_topic(&args.topic)?;
    let run_for = args
        .for_
        .as_deref()
        .map(|d| parse_duration("--for", d))
        .transpose()?;
    let window = parse_duration("--window", &args.window)?;
    super::install_stop_handler();
    let cell = source(&args.cell.cell)?;
    crate::with_topic!(topic.name, T => hz::<T>(&cell, topic.name, run_for, window),
        _ => Err(input(format!("unknown topic \"{}\"", topic.name))))
}
