//! The sensor side: the admittance reads raw wrench samples from the `FtSample` topic, whoever
//! publishes them. With `cell.sensor = "netft"` that is the Net F/T driver's thread in the
//! admittance process ([`run_netft_driver`]); with `"shm"` the simulator itself.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, FtSample, Process};

use crate::plan::NetftPlan;
use crate::shell::{OnBus, SetupError};

/// How long the RDT stream may stay quiet before the driver asks for it again (the box, or
/// the simulator, may have started after the driver, or restarted).
pub const RDT_RESTART_AFTER: Duration = Duration::from_millis(500);

/// Why the sensor link could not be opened.
#[derive(Debug)]
pub enum SensorOpenError {
    /// The Net F/T driver's socket could not be bound (the address in use, or not this host's).
    NetftBind {
        /// The address.
        local: std::net::SocketAddr,
        /// The box.
        sensor: std::net::SocketAddr,
        /// Why.
        source: netft::OpenError,
    },
    /// The simulator's Net F/T server could not be made.
    NetftServe {
        /// Its address.
        sensor: std::net::SocketAddr,
        /// Why.
        source: netft::SimConfigError,
    },
    /// The topic could not be opened.
    Setup(SetupError),
}

impl core::fmt::Display for SensorOpenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SensorOpenError::NetftBind {
                local,
                sensor,
                source,
            } => write!(
                f,
                "netft: binding {local} for the sensor {sensor}: {source}"
            ),
            SensorOpenError::NetftServe { sensor, source } => {
                write!(f, "sim: serving RDT on {sensor}: {source}")
            }
            SensorOpenError::Setup(e) => write!(f, "netft: {e}"),
        }
    }
}

impl std::error::Error for SensorOpenError {}

impl From<SetupError> for SensorOpenError {
    fn from(e: SetupError) -> SensorOpenError {
        SensorOpenError::Setup(e)
    }
}

/// The Net F/T driver of `plan`, bound and streaming (opened before the sensor thread starts,
/// so that a wrong address stops the admittance at once).
pub fn open_netft_driver(plan: &NetftPlan) -> Result<netft::Driver, SensorOpenError> {
    let driver = netft::Driver::open(netft::DriverConfig {
        local: plan.local,
        sensor: plan.sensor,
        calibration: plan.calibration,
    })
    .map_err(|source| SensorOpenError::NetftBind {
        local: plan.local,
        sensor: plan.sensor,
        source,
    })?;
    tracing::info!(
        "admittance: Net F/T driver on {}, sensor {}",
        plan.local,
        plan.sensor
    );
    Ok(driver)
}

/// The event whoever publishes `FtSample` notifies after each sample: the admittance's loop
/// waits on it with `admittance.trigger = "sensor"` ([`crate::trigger`]).
pub const FT_EVENT: &str = "ft";

/// The admittance process's sensor thread: each sample of `driver` published on the raw
/// wrench topic of the cell `cell_name` (`FtSample`, valid unless the box flagged it) and
/// [`FT_EVENT`] notified, the stream asked for again when it stays quiet for
/// [`RDT_RESTART_AFTER`], until `stop`. Returns the driver's counters.
pub fn run_netft_driver(
    cell_name: &str,
    plan: &NetftPlan,
    mut driver: netft::Driver,
    stop: &AtomicBool,
) -> Result<netft::DriverStats, SensorOpenError> {
    let cell = Cell::open(cell_name, Process::Admittance).on_bus(Process::Admittance)?;
    let mut samples = cell.publisher::<FtSample>().on_bus(Process::Admittance)?;
    let arrived = cell.notifier(FT_EVENT).on_bus(Process::Admittance)?;
    let mut last_data = Instant::now();
    let mut biased = !plan.bias_at_start;
    while !stop.load(Ordering::Relaxed) {
        match driver.poll(Duration::from_millis(20)) {
            Ok(netft::Polled::Sample(s)) => {
                last_data = Instant::now();
                if !biased {
                    biased = true;
                    let _ = driver.bias();
                }
                let f = FtSample {
                    header: bus::Header::now(s.sequence, !s.flagged()),
                    sensor_sequence: s.sequence,
                    wrench: s.wrench,
                };
                let _ = samples.publish(&f);
                let _ = arrived.notify();
            }
            Ok(_) => {
                if last_data.elapsed() >= RDT_RESTART_AFTER {
                    last_data = Instant::now();
                    let _ = driver.start();
                }
            }
            Err(e) => {
                tracing::warn!("admittance: Net F/T socket: {e}");
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
    let stats = *driver.stats();
    let _ = driver.close();
    Ok(stats)
}
