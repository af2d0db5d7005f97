//! The gateway process (`dqcell gateway`): the `gateway` crate's loop ([`gateway::Gateway`])
//! in the shell every process has (heartbeat, systemd's notify and watchdog, logs). It
//! attaches to the bus as a subscriber that polls every [`bus::CLIENT_POLL_MS`], as the
//! recorder does, so it never slows a writer; no other process needs it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, CycleStats, Heartbeat, Process};

use super::ProcessError;
use crate::plan::Plan;
use crate::shell::{Beat, OnBus};

/// How often the gateway logs what it sent.
const REPORT_PERIOD: Duration = Duration::from_secs(60);

/// The gateway process of `plan`, until `stop`.
pub fn run_gateway(plan: &Plan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let p = Process::Gateway;
    let g = &plan.gateway;
    let cell = Cell::open(&plan.name, p).on_bus(p)?;
    let mut beat = Beat::new(&cell, p)?;
    let mut gateway = gateway::Gateway::open(g, &cell).map_err(ProcessError::Gateway)?;
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "gateway: cell \"{}\" on Zenoh, listening on {}{}; {} topics exported (state at {}), \
         commands {}",
        plan.name,
        g.listen.join(", "),
        if g.connect.is_empty() {
            String::new()
        } else {
            format!(", connecting to {}", g.connect.join(", "))
        },
        gateway.keys().len(),
        g.rate_of("state")
            .map_or("the full rate".to_string(), |hz| format!("{hz} Hz")),
        if g.allow_commands {
            "allowed"
        } else {
            "refused but a hold"
        }
    );
    let poll = Duration::from_millis(bus::CLIENT_POLL_MS);
    let mut last_report = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(poll);
        gateway.cycle();
        beat.send(Heartbeat::RUNNING, CycleStats::default(), false);
        if last_report.elapsed() >= REPORT_PERIOD {
            last_report = Instant::now();
            let (read, sent, failed) = gateway
                .counts()
                .iter()
                .fold((0, 0, 0), |a, c| (a.0 + c.1, a.1 + c.2, a.2 + c.3));
            tracing::info!(
                "gateway: {read} messages read from the bus, {sent} put on Zenoh, {failed} puts \
                 failed since the start{}",
                gateway
                    .ros_summary()
                    .map_or(String::new(), |r| format!("; {r}"))
            );
        }
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
