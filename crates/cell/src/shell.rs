//! The shared shell of every process: the heartbeat, systemd's notify and watchdog, the
//! real-time set-up of a loop, and the errors of setting them up. Below `process` and `link`,
//! which both use it.

use std::time::Duration;

use bus::{Cell, CycleStats, Heartbeat, Process};

/// How often a process sends its heartbeat (wall time).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(10);

/// What of the cell's shared memory failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BusError {
    /// The node could not be opened.
    Open(bus::CellOpenError),
    /// A topic's port could not be created.
    Port(bus::PortError),
    /// An event could not be created.
    Event(bus::EventError),
    /// A message could not be published.
    Publish(bus::PublishError),
}

impl core::fmt::Display for BusError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BusError::Open(e) => write!(f, "{e}"),
            BusError::Port(e) => write!(f, "{e}"),
            BusError::Event(e) => write!(f, "{e}"),
            BusError::Publish(e) => write!(f, "{e}"),
        }
    }
}

impl From<bus::CellOpenError> for BusError {
    fn from(e: bus::CellOpenError) -> BusError {
        BusError::Open(e)
    }
}

impl From<bus::PortError> for BusError {
    fn from(e: bus::PortError) -> BusError {
        BusError::Port(e)
    }
}

impl From<bus::EventError> for BusError {
    fn from(e: bus::EventError) -> BusError {
        BusError::Event(e)
    }
}

impl From<bus::PublishError> for BusError {
    fn from(e: bus::PublishError) -> BusError {
        BusError::Publish(e)
    }
}

/// Why a process's shell (its topics, its loop, its real-time settings) could not be set up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SetupError {
    /// The cell's shared memory: the node, a topic or an event could not be made, or a message
    /// not sent (see the cause: another cell of this name built from another version,
    /// `/dev/shm` full or not writable, another user's files).
    Bus {
        /// The process.
        process: Process,
        /// What failed.
        source: BusError,
    },
    /// The loop's real-time settings were refused (`policy = "required"` in `[servo.rt]` or
    /// `[admittance.rt]`): give the process the permission, or relax the policy.
    Realtime {
        /// The process, or its thread (`admittance: Net F/T thread`).
        what: &'static str,
        /// What was refused.
        source: rt::RtSetupError,
    },
    /// The periodic loop could not be made (its period is out of range).
    Loop {
        /// The process.
        what: &'static str,
        /// Why.
        source: rt::PeriodicLoopNewError,
    },
}

impl core::fmt::Display for SetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SetupError::Bus { process, source } => write!(f, "{}: {source}", process.name()),
            SetupError::Realtime { what, source } => write!(f, "{what}: {source}"),
            SetupError::Loop { what, source } => write!(f, "{what}: {source:?}"),
        }
    }
}

impl std::error::Error for SetupError {}

/// `?` on a bus operation of a process.
pub trait OnBus<T> {
    /// The error as `process`'s set-up error.
    fn on_bus(self, process: Process) -> Result<T, SetupError>;
}

impl<T, E: Into<BusError>> OnBus<T> for Result<T, E> {
    fn on_bus(self, process: Process) -> Result<T, SetupError> {
        self.map_err(|e| SetupError::Bus {
            process,
            source: e.into(),
        })
    }
}

/// A loop's statistics as the bus carries them.
#[must_use]
pub fn cycle_stats(s: &rt::CycleStatsSnapshot) -> CycleStats {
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
struct ServiceManager {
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
pub struct Beat {
    publisher: bus::Publisher<Heartbeat>,
    process: Process,
    last: Option<std::time::Instant>,
    manager: ServiceManager,
}

impl Beat {
    /// The heartbeat of `process` on `cell`.
    pub fn new(cell: &Cell, process: Process) -> Result<Beat, SetupError> {
        Ok(Beat {
            publisher: cell.publisher::<Heartbeat>().on_bus(process)?,
            process,
            last: None,
            manager: ServiceManager::new(),
        })
    }

    /// Sends `state` with the loop's statistics, unless one went out less than
    /// [`HEARTBEAT_PERIOD`] ago (`force`: now, whatever the period).
    pub fn send(&mut self, state: u32, cycle: CycleStats, force: bool) {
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

/// Applies a loop's real-time settings to the calling thread (and `mlockall`), logging what was
/// applied or downgraded; `what` names the process or thread.
pub fn prepare_rt(config: &rt::LoopConfig, what: &'static str) -> Result<(), SetupError> {
    match rt::prepare(config) {
        Ok(applied) => {
            tracing::info!("{what}: {applied}");
            Ok(())
        }
        Err(source) => Err(SetupError::Realtime { what, source }),
    }
}

/// A periodic loop of `period_ns` for `what`.
pub fn periodic_loop(period_ns: u64, what: &'static str) -> Result<rt::PeriodicLoop, SetupError> {
    rt::PeriodicLoop::new(period_ns).map_err(|source| SetupError::Loop { what, source })
}
