//! `cellctl status`: the supervisor's state, and for hold or stop the cause, the limit, the
//! value and the text; the processes alive.

use std::time::{Duration, Instant};

use bus::{CellStatus, Process};
use clap::Args;
use serde_json::json;

use super::decode::{Decode, cell_state, processes};
use super::{CellArg, emit, parse_duration, source};
use crate::CliError;

/// Arguments of `cellctl status`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl status\n  cellctl status --json\n\n\
Exit status: 0 ok (whatever the cell's state), 1 output failed or no status from the \
supervisor within --wait, 2 bad input, 3 no such cell."
)]
pub struct StatusArgs {
    /// One JSON object: the status message's fields plus state_name, cause_text, alive_processes.
    #[arg(long)]
    json: bool,
    /// How long to wait for the supervisor's status (it publishes at 100 Hz).
    #[arg(long, value_name = "DURATION", default_value = "1s")]
    wait: String,
    #[command(flatten)]
    cell: CellArg,
}

/// The supervisor's cause code (`bus::cause::HoldReason::code`) in words: the bus's reading of
/// the codes, the vocabulary the supervisor writes them with.
#[must_use]
pub fn cause_text(cause: u32) -> String {
    bus::cause::cause_text(cause)
}

/// Runs `cellctl status`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &StatusArgs) -> Result<(), CliError> {
    let wait = parse_duration("--wait", &args.wait)?;
    super::install_stop_handler();
    let cell = source(&args.cell.cell)?;
    let mut sub = cell.subscriber::<CellStatus>()?;
    let start = Instant::now();
    let (status, received) = loop {
        if let Some(s) = sub.latest()? {
            break (s, Instant::now());
        }
        if start.elapsed() >= wait || super::stopped() {
            return Err(CliError::Output(format!(
                "cell \"{}\": no status from the supervisor within {:.1} s ({})",
                cell.name(),
                wait.as_secs_f64(),
                match cell.has_process(Process::Supervisor) {
                    Some(true) => "its process is alive but publishes nothing",
                    Some(false) => "no supervisor process is alive",
                    None => "the gateway does not say whether its process is alive",
                }
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    // the admittance's gains in force (the topic's last value), if it answers within 100 ms
    let gains = {
        let mut g = cell.subscriber::<bus::AdmittanceGainsInForce>()?;
        let until = Instant::now() + Duration::from_millis(100);
        loop {
            if let Some(m) = g.latest()? {
                break Some(m);
            }
            if Instant::now() >= until {
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    let age_s = cell.age_s(&status.header, received);
    let alive = processes(status.alive);
    let state = cell_state(status.state);
    let faulted = matches!(status.state, CellStatus::HOLDING | CellStatus::STOPPED);
    if args.json {
        let mut v = status.json();
        if let Some(m) = v.as_object_mut() {
            m.insert("state_name".into(), json!(state));
            m.insert("cause_text".into(), json!(cause_text(status.cause)));
            m.insert("alive_processes".into(), json!(alive));
            m.insert("age_s".into(), json!(age_s));
            if let Some(g) = &gains {
                m.insert("gains_in_force".into(), g.json());
            }
        }
        emit(&v.to_string())?;
        return Ok(());
    }
    let mut lines = vec![format!(
        "cell \"{}\": {state}  (status #{}, {:.0} ms old{})",
        cell.name(),
        status.header.sequence,
        age_s * 1e3,
        if age_s > 1.0 {
            ": STALE, the supervisor stopped publishing"
        } else {
            ""
        }
    )];
    if faulted || status.cause != 0 {
        lines.push(format!(
            "cause: {} ({})",
            status.cause,
            cause_text(status.cause)
        ));
        lines.push(format!("limit: {}  value: {}", status.limit, status.value));
    }
    lines.push(format!("text: {}", status.text()));
    lines.push(format!(
        "alive (the supervisor's heartbeat watch): {}",
        if alive.is_empty() {
            "none".to_string()
        } else {
            alive.join(", ")
        }
    ));
    if let Some(g) = &gains {
        let law = super::gains_cmd::law_of(g).map_or_else(
            || format!("law number {}", g.law),
            |l| l.kind().name().to_string(),
        );
        lines.push(format!(
            "gains in force ({law}): inertia {:?} damping {:?} stiffness {:?}",
            g.inertia, g.damping, g.stiffness
        ));
    }
    for l in lines {
        if !emit(&l)? {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes() {
        assert_eq!(cause_text(0), "none");
        assert!(cause_text(201).contains("admittance"));
        assert!(cause_text(103).contains("sim"));
        assert!(cause_text(302).contains("wrench"));
        assert!(cause_text(413).contains("joint speed") && cause_text(413).ends_with('3'));
        assert!(cause_text(430).contains("force"));
        // the servo's own holds
        assert!(cause_text(906).contains("does not take commands"));
        assert!(cause_text(903).contains("invalid"));
        assert!(cause_text(999).contains("unknown"));
    }
}
