//! The robot and sensor links over their wire protocols (the hardware-in-the-loop swap): what
//! the servo, the admittance and the simulator add around `crates/fri` and `crates/netft` so
//! that the same servo binary drives the LWR4+'s cabinet or the simulator's, and the same
//! admittance reads the Net F/T box or the simulated sensor.
//!
//! - [`FriServo`]: the servo's side of FRI. One cycle per measurement: [`FriServo::receive`],
//!   then the servo computes its command from that measurement, then [`FriServo::answer`]
//!   sends it in answer to the same measurement. It asks the cabinet for command mode once
//!   measurements come, and again after a drop once the quality has been PERFECT for
//!   `fri.rearm_after_s`. The torque path sends `tau - g(q)`: in joint-impedance control the
//!   cabinet compensates gravity itself.
//! - [`SimCabinetArm`]: the simulated arm behind the simulator's cabinet ([`fri::CabinetArm`]),
//!   with the cabinet's gravity compensation in joint-impedance control.
//! - [`LatestWrench`]: the simulated sensor's reading, served by [`netft::SensorSim`].
//! - [`run_netft_driver`]: the admittance process's sensor thread: the Net F/T driver
//!   publishing the raw wrench topic (`FtSample`), restarting the stream when it goes quiet.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, FtSample, Process};
use fri::{
    ArmFault, CabinetArm, FriState, JOINTS, JointDrive, JointSample, MeasurementDatagram, Quality,
    Received, RemoteClient, RemoteConfig, RemoteSocket, Reply, Target,
};
use model::{ChainData, SerialChain};

use crate::config::CellConfig;
use crate::process::RuntimeError;
use crate::sim_robot::SimRobot;

/// The servo's side of FRI: a [`RemoteSocket`] bound to `fri.local`, accepting only
/// `fri.cabinet`.
#[derive(Debug)]
pub struct FriServo {
    socket: RemoteSocket,
    chain: SerialChain,
    data: ChainData,
    torque: bool,
    rearm_after_ns: u64,
    perfect_since: Option<u64>,
    /// Measurements accepted, extended past FRI's u16 sequence: the servo's cycle counter.
    pub cycles: u64,
    target: [f64; JOINTS],
}

/// One accepted measurement, as the servo uses it.
#[derive(Clone, Copy, Debug)]
pub struct FriMeasurement {
    /// The measured joints (rad).
    pub q: [f64; JOINTS],
    /// The measured joint torques (N m).
    pub tau: [f64; JOINTS],
    /// The position the cabinet commands now (rad): where the servo holds while the cabinet
    /// does not take commands.
    pub commanded: [f64; JOINTS],
    /// Whether a command answering it is carried out (CMD, quality >= OK, drives on).
    pub may_command: bool,
    /// The interface state and quality.
    pub state: FriState,
    /// See `state`.
    pub quality: Quality,
}

impl FriServo {
    /// Opens the socket of `config`'s `[fri]` for `chain`, in torque mode or not; `timeout`
    /// bounds each wait for a measurement.
    pub fn open(
        config: &CellConfig,
        chain: &SerialChain,
        timeout: Duration,
    ) -> Result<FriServo, RuntimeError> {
        let (local, cabinet) = config.fri_addresses().map_err(RuntimeError)?;
        let Some(fri_cfg) = &config.fri else {
            return Err(RuntimeError("no [fri] table".into()));
        };
        if chain.dof() != JOINTS {
            return Err(RuntimeError(format!(
                "FRI drives a {JOINTS}-joint LWR4+; {} has {} joints",
                chain.name(),
                chain.dof()
            )));
        }
        let client = RemoteClient::new(RemoteConfig {
            late_factor: fri_cfg.late_factor,
            default_cycle_s: 1.0 / config.servo.rate_hz,
            ..RemoteConfig::default()
        })
        .map_err(|e| RuntimeError(format!("fri: {e:?}")))?;
        let socket = RemoteSocket::open(local, cabinet, client, Some(timeout)).map_err(|e| {
            RuntimeError(format!(
                "fri: binding {local} for the cabinet {cabinet}: {e}"
            ))
        })?;
        Ok(FriServo {
            socket,
            chain: chain.clone(),
            data: ChainData::new(chain),
            torque: config.servo.inner.is_torque(),
            rearm_after_ns: (fri_cfg.rearm_after_s * 1e9) as u64,
            perfect_since: None,
            cycles: 0,
            target: [0.0; JOINTS],
        })
    }

    /// The address bound.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The client's counters.
    #[must_use]
    pub fn stats(&self) -> &fri::RemoteStats {
        self.socket.client().stats()
    }

    /// Waits (up to the timeout) for the next measurement from the cabinet; `None` when none
    /// came (or a datagram was dropped: see [`FriServo::stats`]). Manages the request for
    /// command mode.
    pub fn receive(&mut self) -> Result<Option<FriMeasurement>, RuntimeError> {
        let got = self
            .socket
            .receive(bus::monotonic_ns)
            .map_err(|e| RuntimeError(format!("fri: receive: {e}")))?;
        if got != Received::Measurement {
            return Ok(None);
        }
        let client = self.socket.client_mut();
        let Some(m) = client.pending().copied() else {
            return Ok(None);
        };
        self.cycles += 1;
        let now = bus::monotonic_ns();
        // command mode: asked for at once, and again after a drop once the link is healthy
        let dropped = m.krl.bool(fri::KRL_BOOL_DROPPED);
        if m.intf.quality == Quality::Perfect && !dropped {
            let since = *self.perfect_since.get_or_insert(now);
            if !client.command_mode_requested()
                && (client.stats().drops == 0 || now.saturating_sub(since) >= self.rearm_after_ns)
            {
                client.request_command_mode(true);
            }
        } else {
            self.perfect_since = None;
            if client.stats().drops == 0 && !client.command_mode_requested() {
                client.request_command_mode(true);
            }
        }
        Ok(Some(measurement_of(&m, client.may_command())))
    }

    /// Answers the measurement received with `command` (joint positions, or torques in torque
    /// mode) or, when `None`, with the position the cabinet commands now. A non-finite command
    /// is refused by the client and the cabinet's position is echoed instead.
    pub fn answer(&mut self, command: Option<&[f64]>) -> Result<Option<Reply>, RuntimeError> {
        let target = match command {
            Some(v) if v.len() == JOINTS => {
                self.target.copy_from_slice(v);
                if self.torque {
                    // the cabinet compensates gravity in joint-impedance control
                    let q = self
                        .socket
                        .client()
                        .pending()
                        .map(|m| m.data.msr_jnt_pos.map(f64::from));
                    if let Some(q) = q
                        && let Ok(g) = model::dynamics::gravity(&self.chain, &mut self.data, &q)
                    {
                        for (t, g) in self.target.iter_mut().zip(g.iter()) {
                            *t -= g;
                        }
                    }
                    Target::JointTorque(self.target)
                } else {
                    Target::JointPosition(self.target)
                }
            }
            _ => Target::Hold,
        };
        let client = self.socket.client_mut();
        if client.set_target(target).is_err() {
            // refused as non-finite: hold (the client echoes the cabinet's position)
            let _ = client.set_target(Target::Hold);
        }
        self.socket
            .answer()
            .map_err(|e| RuntimeError(format!("fri: answer: {e}")))
    }
}

fn measurement_of(m: &MeasurementDatagram, may_command: bool) -> FriMeasurement {
    FriMeasurement {
        q: m.data.msr_jnt_pos.map(f64::from),
        tau: m.data.msr_jnt_trq.map(f64::from),
        commanded: m.data.commanded_joint_position().map(f64::from),
        may_command,
        state: m.intf.state,
        quality: m.intf.quality,
    }
}

/// The normalized damping of KUKA's joint impedance is a damping ratio; the simulator turns it
/// into N m s/rad with this effective joint inertia (kg m^2), `d = 2 zeta sqrt(k I)`.
pub const IMPEDANCE_INERTIA: f64 = 1.0;

/// The simulated LWR4+ behind the simulator's cabinet: joint-position control steps the
/// position-actuated arm; joint-impedance control gives the torque-actuated arm
/// `k (q_cmd - q) - d qd + tau_add + g(q)`, the cabinet's own gravity compensation included.
#[derive(Debug)]
pub struct SimCabinetArm {
    /// The simulated robot (arm, sensor, environment, pushes).
    pub robot: SimRobot,
    chain: SerialChain,
    data: ChainData,
    tau: [f64; JOINTS],
    zeros: [f64; JOINTS],
    /// The wrist sensor's last reading (sensor frame, `[f; m]`) and its counter.
    pub wrench: [f64; 6],
    /// See `wrench`.
    pub sensor_sequence: u64,
}

impl SimCabinetArm {
    /// The arm of `robot` (a 7-joint chain).
    pub fn new(robot: SimRobot, chain: &SerialChain) -> Result<SimCabinetArm, RuntimeError> {
        if chain.dof() != JOINTS {
            return Err(RuntimeError(format!(
                "the simulated cabinet drives a {JOINTS}-joint arm; {} has {}",
                chain.name(),
                chain.dof()
            )));
        }
        Ok(SimCabinetArm {
            robot,
            chain: chain.clone(),
            data: ChainData::new(chain),
            tau: [0.0; JOINTS],
            zeros: [0.0; JOINTS],
            wrench: [0.0; 6],
            sensor_sequence: 0,
        })
    }
}

impl CabinetArm for SimCabinetArm {
    fn sample(&self) -> JointSample {
        let mut s = JointSample::default();
        s.q.copy_from_slice(self.robot.q());
        s.tau = self.tau;
        s
    }

    fn apply(&mut self, drive: &JointDrive, dt: f64) -> Result<(), ArmFault> {
        let sample = match drive {
            JointDrive::Position { q } => self.robot.step(q, &self.zeros, dt),
            JointDrive::Impedance {
                q,
                stiffness,
                damping,
                tau,
            } => {
                let q_msr: [f64; JOINTS] =
                    core::array::from_fn(|i| self.robot.q().get(i).copied().unwrap_or(0.0));
                let qd = self.robot.qd();
                let g = model::dynamics::gravity(&self.chain, &mut self.data, &q_msr)
                    .map_err(|_| ArmFault)?;
                for i in 0..JOINTS {
                    let d = 2.0 * damping[i] * (stiffness[i] * IMPEDANCE_INERTIA).sqrt();
                    self.tau[i] = stiffness[i] * (q[i] - q_msr[i])
                        - d * qd.get(i).copied().unwrap_or(0.0)
                        + tau[i]
                        + g[i];
                }
                self.robot.step(q, &self.tau, dt)
            }
        };
        let s = sample.map_err(|_| ArmFault)?;
        self.wrench = s.wrench;
        self.sensor_sequence = s.sensor_sequence;
        Ok(())
    }
}

/// The simulated sensor's newest reading, for [`netft::SensorSim`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LatestWrench(pub [f64; 6]);

impl netft::WrenchSource for LatestWrench {
    fn wrench(&mut self, _t_s: f64) -> [f64; 6] {
        self.0
    }
}

/// How long the RDT stream may stay quiet before the driver asks for it again (the box, or
/// the simulator, may have started after the driver, or restarted).
pub const RDT_RESTART_AFTER: Duration = Duration::from_millis(500);

/// The Net F/T driver of `[netft]`, bound and streaming (opened before the sensor thread
/// starts, so that a wrong address stops the admittance at once).
pub fn open_netft_driver(config: &CellConfig) -> Result<netft::Driver, RuntimeError> {
    let (local, sensor) = config.netft_addresses().map_err(RuntimeError)?;
    let Some(n) = &config.netft else {
        return Err(RuntimeError("no [netft] table".into()));
    };
    let calibration = netft::Calibration::new(n.counts_per_force, n.counts_per_torque)
        .map_err(|e| RuntimeError(format!("netft: {e:?}")))?;
    let driver = netft::Driver::open(netft::DriverConfig {
        local,
        sensor,
        calibration,
    })
    .map_err(|e| {
        RuntimeError(format!(
            "netft: binding {local} for the sensor {sensor}: {e}"
        ))
    })?;
    tracing::info!("admittance: Net F/T driver on {local}, sensor {sensor}");
    Ok(driver)
}

/// The admittance process's sensor thread: each sample of `driver` published on the raw
/// wrench topic (`FtSample`, valid unless the box flagged it), the stream asked for again
/// when it stays quiet for [`RDT_RESTART_AFTER`], until `stop`. Returns the driver's counters.
pub fn run_netft_driver(
    config: &CellConfig,
    mut driver: netft::Driver,
    stop: &AtomicBool,
) -> Result<netft::DriverStats, RuntimeError> {
    let bias_at_start = config.netft.as_ref().is_some_and(|n| n.bias_at_start);
    let cell = Cell::open(&config.cell.name, Process::Admittance)
        .map_err(|e| RuntimeError(format!("netft: {e}")))?;
    let mut samples = cell
        .publisher::<FtSample>()
        .map_err(|e| RuntimeError(format!("netft: {e}")))?;
    let mut last_data = Instant::now();
    let mut biased = !bias_at_start;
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
