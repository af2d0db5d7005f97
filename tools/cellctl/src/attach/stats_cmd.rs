//! `cellctl stats`: the loops' published cycle statistics (servo from `state`, every process
//! from its heartbeat), and the servo's own word (`servo/status`): its receive-to-answer time
//! and how its robot link is doing (its state and quality, drops to MON, re-arms, missing, late
//! and refused measurements) and why it holds, if it does.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use bus::{CycleStats, Heartbeat, Process, RobotState, ServoStatus};
use clap::Args;
use serde_json::json;

use super::decode::{cycle, cycle_line, link_state_name, servo_hold_name};
use super::{CellArg, POLL, emit, parse_duration, source};
use crate::CliError;

/// Arguments of `cellctl stats`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cellctl stats\n  cellctl stats --json\n\n\
Numbers are since each loop started: lateness is the wake-up minus the deadline, compute the \
time of one cycle's work, both in microseconds (p50/p99/max). The servo's lines from its \
status: the receive-to-answer time (from a measurement received to its answer sent, p50/p99/max \
in microseconds), the robot link's state and quality, its drops to MON, re-arms, missing, late \
and refused measurements, and why the servo holds (or tracking).\n\n\
Exit status: 0 ok, 1 output failed (or nothing published within --wait), 2 bad input, 3 no \
such cell.")]
pub struct StatsArgs {
    /// One JSON object: {"servo": {"source": ..., "cycles": ..., "status": {"answer_p50_us":
    /// ..., "drops": ..., ...}}, ...}.
    #[arg(long)]
    json: bool,
    /// How long to collect heartbeats (they come every few tens of ms).
    #[arg(long, value_name = "DURATION", default_value = "1s")]
    wait: String,
    #[command(flatten)]
    cell: CellArg,
}

/// Runs `cellctl stats`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &StatsArgs) -> Result<(), CliError> {
    let wait = parse_duration("--wait", &args.wait)?;
    super::install_stop_handler();
    let cell = source(&args.cell.cell)?;
    let mut states = cell.subscriber::<RobotState>()?;
    let mut beats = cell.subscriber::<Heartbeat>()?;
    let mut servo_status = cell.subscriber::<ServoStatus>()?;
    let mut state: Option<RobotState> = None;
    let mut link: Option<ServoStatus> = None;
    let mut by_process: BTreeMap<u32, Heartbeat> = BTreeMap::new();
    let start = Instant::now();
    while start.elapsed() < wait && !super::stopped() {
        let mut any = false;
        if let Some(s) = states.latest()? {
            state = Some(s);
            any = true;
        }
        if let Some(s) = servo_status.latest()? {
            link = Some(s);
            any = true;
        }
        any |= beats.for_each(|h| {
            by_process.insert(h.process, *h);
        })? > 0;
        let have_all = state.is_some()
            && [Process::Servo, Process::Admittance]
                .iter()
                .all(|p| by_process.contains_key(&(*p as u32)));
        if have_all && start.elapsed() > Duration::from_millis(300) {
            break;
        }
        if !any {
            std::thread::sleep(Duration::from_millis(2).max(POLL));
        }
    }
    let mut rows: Vec<(String, &'static str, CycleStats)> = Vec::new();
    // the servo's state carries the newest numbers; its heartbeat the same, less often
    let servo_state = state.filter(|s| s.cycle.cycles > 0);
    if let Some(s) = &servo_state {
        rows.push(("servo".into(), "state", s.cycle));
    }
    for (p, h) in &by_process {
        let name =
            Process::from_u32(*p).map_or_else(|| format!("process {p}"), |p| p.name().into());
        if !(name == "servo" && servo_state.is_some()) {
            rows.push((name, "heartbeat", h.cycle));
        }
    }
    if rows.is_empty() && link.is_none() {
        return Err(CliError::Output(format!(
            "cell \"{}\": no cycle statistics published within {:.1} s",
            cell.name(),
            wait.as_secs_f64()
        )));
    }
    if args.json {
        let mut obj = serde_json::Map::new();
        for (name, source, c) in &rows {
            let mut v = cycle(c);
            if let Some(m) = v.as_object_mut() {
                m.insert("source".into(), json!(source));
            }
            obj.insert(name.clone(), v);
        }
        if let Some(l) = &link {
            let servo = obj
                .entry("servo")
                .or_insert_with(|| json!({"source": "servo/status"}));
            if let Some(m) = servo.as_object_mut() {
                m.insert("status".into(), link_json(l));
            }
        }
        emit(&serde_json::Value::Object(obj).to_string())?;
        return Ok(());
    }
    let link_lines = link.as_ref().map(link_lines);
    let mut link_shown = false;
    for (name, source, c) in &rows {
        let line = if c.cycles == 0 {
            format!(
                "{name:<11} ({source:<9}) no loop statistics (zeros: no periodic loop, or lockstep, \
                 where the loops run on the simulator's beat)"
            )
        } else {
            format!("{name:<11} ({source:<9}) {}", cycle_line(c))
        };
        if !emit(&line)? {
            return Ok(());
        }
        if name == "servo"
            && let Some(lines) = &link_lines
        {
            link_shown = true;
            for l in lines {
                if !emit(l)? {
                    return Ok(());
                }
            }
        }
    }
    if !link_shown && let Some(lines) = &link_lines {
        for l in lines {
            if !emit(l)? {
                break;
            }
        }
    }
    Ok(())
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

/// The servo's status in `--json`: the receive-to-answer time (us), the link, why it holds.
fn link_json(s: &ServoStatus) -> serde_json::Value {
    json!({
        "answer_p50_us": us(s.answer_p50_ns),
        "answer_p99_us": us(s.answer_p99_ns),
        "answer_max_us": us(s.answer_max_ns),
        "answered": s.answered,
        "link_state": s.link_state,
        "link_state_name": link_state_name(s.link_state),
        "link_quality": s.link_quality,
        "link_quality_name": bus::cause::link_quality_name(s.link_quality),
        "drops": s.drops,
        "rearms": s.rearms,
        "missing": s.missing,
        "late": s.late,
        "refused": s.refused,
        "hold": s.hold,
        "hold_name": servo_hold_name(s.hold),
    })
}

/// The servo's status as two lines: its receive-to-answer time; its link and why it holds.
fn link_lines(s: &ServoStatus) -> [String; 2] {
    [
        format!(
            "{:<11} ({:<9}) answer {:.1}/{:.1}/{:.1} us ({} answered)",
            "servo",
            "status",
            us(s.answer_p50_ns),
            us(s.answer_p99_ns),
            us(s.answer_max_ns),
            s.answered
        ),
        format!(
            "{:<11} ({:<9}) {}, quality {}; {} drops to MON, {} re-arms, {} missing, {} late, {} \
             refused; {}",
            "servo link",
            "status",
            link_state_name(s.link_state),
            bus::cause::link_quality_name(s.link_quality),
            s.drops,
            s.rearms,
            s.missing,
            s.late,
            s.refused,
            if s.hold == ServoStatus::TRACKING {
                "tracking".to_string()
            } else {
                format!("holding: {}", servo_hold_name(s.hold))
            }
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_servos_status_reads_as_its_answer_time_and_its_link() {
        let s = ServoStatus {
            hold: ServoStatus::HOLD_LINK,
            link_state: ServoStatus::LINK_MONITOR,
            link_quality: 2,
            answer_p50_ns: 60_000,
            answer_p99_ns: 111_000,
            answer_max_ns: 2_400_000,
            answered: 12_345,
            drops: 3,
            rearms: 2,
            missing: 40,
            late: 7,
            refused: 1,
            ..ServoStatus::default()
        };
        let [answer, link] = link_lines(&s);
        assert_eq!(
            answer,
            "servo       (status   ) answer 60.0/111.0/2400.0 us (12345 answered)"
        );
        assert_eq!(
            link,
            "servo link  (status   ) monitor, quality OK; 3 drops to MON, 2 re-arms, 40 missing, \
             7 late, 1 refused; holding: link not taking commands"
        );
        let v = link_json(&s);
        assert_eq!(v["answer_p99_us"], 111.0);
        assert_eq!(v["drops"], 3);
        assert_eq!(v["rearms"], 2);
        assert_eq!(v["link_quality_name"], "OK");
        assert_eq!(v["hold_name"], "link not taking commands");
    }
}
