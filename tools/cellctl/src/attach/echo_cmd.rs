//! `cellctl echo TOPIC`: the messages of one topic, decoded, one line each.

use std::time::{Duration, Instant};

use bus::Topic;
use clap::Args;

use super::decode::Decode;
use super::{CellArg, POLL, Source, check_topic, emit, input, source};
use crate::CliError;

/// Arguments of `cellctl echo`.
#[derive(Args, Debug)]
#[command(
    after_help = "Topics: robot/command, robot/measurement, ft/raw, state, wrench, \
reference, goal, supervisor/command, status, heartbeat, sim/push.\n\n\
Examples:\n  cellctl echo state\n  cellctl echo state --json --count 50 | jq .header.sequence\n  \
cellctl echo wrench --rate 10\n\n\
Exit status: 0 ok (Ctrl-C, --count reached, or the reader of standard output went away), \
1 output failed, 2 bad input, 3 no such cell."
)]
pub struct EchoArgs {
    /// The topic, as in bus::TOPICS (e.g. state, wrench, robot/command).
    topic: String,
    /// One JSON object per line: every field under its struct field name.
    #[arg(long)]
    json: bool,
    /// Print at most N messages per second (the others are skipped, not queued).
    #[arg(long, value_name = "N")]
    rate: Option<f64>,
    /// Stop after N messages printed.
    #[arg(long, value_name = "N")]
    count: Option<u64>,
    #[command(flatten)]
    cell: CellArg,
}

fn echo<T: Topic + Decode>(
    cell: &Source,
    json: bool,
    min_interval: Option<Duration>,
    count: Option<u64>,
) -> Result<(), CliError> {
    let mut sub = cell.subscriber::<T>()?;
    let mut printed = 0u64;
    let mut next_allowed = Instant::now();
    let mut pending = Vec::new();
    while !super::stopped() {
        if count.is_some_and(|c| printed >= c) {
            return Ok(());
        }
        pending.clear();
        sub.for_each(|m| pending.push(*m))?;
        if pending.is_empty() {
            std::thread::sleep(POLL);
            continue;
        }
        for m in &pending {
            if let Some(dt) = min_interval {
                let now = Instant::now();
                if now < next_allowed {
                    continue;
                }
                next_allowed = now + dt;
            }
            let line = if json {
                m.json().to_string()
            } else {
                m.human()
            };
            if !emit(&line)? {
                return Ok(());
            }
            printed += 1;
            if count.is_some_and(|c| printed >= c) {
                return Ok(());
            }
        }
    }
    Ok(())
}

/// Runs `cellctl echo`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &EchoArgs) -> Result<(), CliError> {
    let topic = check_topic(&args.topic)?;
    let min_interval = match args.rate {
        None => None,
        Some(r) if r.is_finite() && r > 0.0 => Some(Duration::from_secs_f64(1.0 / r)),
        Some(r) => return Err(input(format!("--rate {r}: must be a number > 0"))),
    };
    if args.count == Some(0) {
        return Err(input("--count 0: must be at least 1"));
    }
    super::install_stop_handler();
    let cell = source(&args.cell.cell)?;
    crate::with_topic!(topic.name, T => echo::<T>(&cell, args.json, min_interval, args.count),
        _ => Err(input(format!("unknown topic \"{}\"", topic.name))))
}
