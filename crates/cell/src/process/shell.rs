//! The shared shell of every process: heartbeat, systemd notify and watchdog, real-time set-up.

#[allow(clippy::wildcard_imports)]
use super::*;

pub(super) fn cycle_stats(s: &rt::CycleStatsSnapshot) -> CycleStats {
    CycleStats {
        cycles: s.cycles,
        overruns: s.overruns,
        lateness_p50_ns: s.lateness_p50_ns,
        lateness_p99_ns: s.lateness_p99_ns,
        lateness_max_ns: s.lateness_max_ns,
        compute_p50_ns: s.compute_p50_ns,
        compute_p99_ns: s.compute_p99_ns,
        compute_max_ns: s.compute_max_ns,
    }
}

/// The service manager's side (systemd `Type=notify`, through the `sd-notify` crate): `READY=1`
/// once, when the first cycle has run, and `WATCHDOG=1` from the cycle loop at a third of
/// `WatchdogSec`, so a hung loop stops them and is restarted. Nothing when not under a service
/// manager (`NOTIFY_SOCKET` unset).
pub(super) struct ServiceManager {
    ready: bool,
    watchdog: Option<Duration>,
    last_watchdog: Option<std::time::Instant>,
}

impl ServiceManager {
    fn new() -> ServiceManager {
        ServiceManager {
            ready: false,
            watchdog: sd_notify::watchdog_enabled(),
            last_watchdog: None,
        }
    }

    /// A cycle ran (`cycled`), or the loop is alive but still waiting for its inputs.
    fn tick(&mut self, cycled: bool, now: std::time::Instant) {
        if cycled && !self.ready {
            self.ready = true;
            // a failed notification is the service manager's to notice (its start times out)
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
        }
        if let Some(w) = self.watchdog
            && self.ready
            && self.last_watchdog.is_none_or(|t| now - t >= w / 3)
        {
            self.last_watchdog = Some(now);
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
        }
    }

    fn stopping(&self) {
        if self.ready {
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
        }
    }
}

/// A heartbeat sender, rate-limited to [`HEARTBEAT_PERIOD`], and the service manager's
/// notifications that go with it.
pub(super) struct Beat {
    publisher: bus::Publisher<Heartbeat>,
    process: Process,
    last: Option<std::time::Instant>,
    manager: ServiceManager,
}

impl Beat {
    pub(super) fn new(cell: &Cell, process: Process) -> Result<Beat, RuntimeError> {
        Ok(Beat {
            publisher: tri!(cell.publisher::<Heartbeat>(), "heartbeat"),
            process,
            last: None,
            manager: ServiceManager::new(),
        })
    }

    pub(super) fn send(&mut self, state: u32, cycle: CycleStats, force: bool) {
        let now = std::time::Instant::now();
        if state == Heartbeat::STOPPING {
            self.manager.stopping();
        } else {
            self.manager.tick(
                state == Heartbeat::RUNNING || state == Heartbeat::HOLDING,
                now,
            );
        }
        if !force && self.last.is_some_and(|t| now - t < HEARTBEAT_PERIOD) {
            return;
        }
        self.last = Some(now);
        let mut hb = Heartbeat {
            process: self.process as u32,
            state,
            cycle,
            ..Heartbeat::default()
        };
        // a lost heartbeat is the supervisor's business, not a reason to stop the loop
        let _ = self.publisher.publish_stamped(&mut hb, true);
    }
}

pub(super) fn prepare_rt(config: &rt::LoopConfig, what: &str) -> Result<(), RuntimeError> {
    match rt::prepare(config) {
        Ok(applied) => {
            tracing::info!("{what}: {applied}");
            Ok(())
        }
        Err(e) => Err(RuntimeError(format!("{what}: {e}"))),
    }
}
