//! The simulator's side of each robot link (what the robot is to the link), and the simulated
//! sensor's outputs.
//!
//! A [`RobotMirror`] owns the simulated robot and steps it as its link paces:
//!
//! - [`CabinetMirror`]: the LWR4+'s controller cabinet over FRI (`fri.cabinet`), a measurement
//!   sent every servo period, the commands answered applied to the simulated arm
//!   ([`SimCabinetArm`]);
//! - [`PeriodicMirror`]: the shared-memory topics on the simulator's own periodic loop, the
//!   newest command applied each step (none yet: the arm holds still);
//! - [`LockstepMirror`]: the topics in lockstep: measurement `k` published and `measurement`
//!   notified, then one step when command `k` comes (`measurement` said again when it does not).
//!
//! Each step the sensor's reading goes out through [`SensorOut`] (the `FtSample` topic or an RDT
//! stream), with the faults a client asked for ([`SensorFaults`]).
//!
//! A client may also switch the robot's drives off for a while (`SimFault::DRIVES_OFF`): the
//! arm does not take commands, its brakes hold it (it stands, time goes on, the sensor samples
//! on: [`SimRobot::brake`]). The cabinet powers its drives off (it leaves command mode, and
//! enters it again once they are on, the servo still asking); the shared-memory mirrors mark
//! their measurements invalid, which their links read as "does not take commands" (in lockstep
//! the mirror steps once the servo has answered with nothing, so that time goes on).

use std::time::Duration;

use bus::{Cell, CycleStats, FtSample, JointCommand, JointMeasurement, Process, SimFault, SimPush};
use dq::{PureDualQuat, Vec3};
use fri::{ArmFault, CabinetArm, JOINTS, JointDrive, JointSample};
use model::{ChainData, SerialChain};

use super::shm::LOCKSTEP_TIMEOUT;
use super::{LinkOpenError, SensorOpenError};
use crate::plan::{FriPlan, Plan, SensorPlan};
use crate::shell::{OnBus, cycle_stats, periodic_loop, prepare_rt};
use crate::sim_robot::{SimRobot, SimRobotError};

/// Why a mirror's cycle failed (the simulator stops: a robot that cannot step is not simulated
/// on).
#[derive(Debug)]
pub enum MirrorError {
    /// A measurement or a sensor sample could not be published.
    Publish(bus::PublishError),
    /// The simulated robot refused the step.
    Step(SimRobotError),
}

impl core::fmt::Display for MirrorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MirrorError::Publish(e) => write!(f, "sim: {e}"),
            MirrorError::Step(e) => write!(f, "sim: {e}"),
        }
    }
}

impl std::error::Error for MirrorError {}

/// What the simulator's loop hands each cycle: the pushes and faults clients ask for, and the
/// sensor's output.
pub struct SimIo {
    /// Pushes on the simulated arm (`SimPush`).
    pub pushes: bus::Subscriber<SimPush>,
    /// Faults of the simulated sensor (`SimFault`).
    pub fault_topic: bus::Subscriber<SimFault>,
    /// The faults in effect.
    pub faults: SensorFaults,
    /// Where the sensor's readings go.
    pub ft: SensorOut,
}

impl SimIo {
    /// The pushes asked for since the last cycle, applied to `robot`.
    pub fn apply_pushes(&mut self, robot: &mut SimRobot) {
        let _ = self.pushes.for_each(|p| {
            let w = PureDualQuat::new(
                Vec3::new(p.wrench[0], p.wrench[1], p.wrench[2]),
                Vec3::new(p.wrench[3], p.wrench[4], p.wrench[5]),
            );
            if let Err(e) = robot.push(w, p.duration_s) {
                tracing::warn!("sim: {e}");
            }
        });
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k` and simulated time `t`,
    /// the faults asked for until then applied.
    pub fn emit(&mut self, t: f64, k: u64, wrench: [f64; 6], seq: u64) -> Result<(), MirrorError> {
        self.faults.take(&mut self.fault_topic, t);
        self.ft.emit_faulty(&mut self.faults, t, k, wrench, seq)
    }
}

/// The simulator's side of a robot link.
pub trait RobotMirror {
    /// One cycle as the link paces: wait, step the arm with the command it has, publish what
    /// the robot measures, the sensor's reading through `io`.
    fn cycle(&mut self, io: &mut SimIo) -> Result<(), MirrorError>;

    /// The pace's statistics (the simulator's own loop), when it has one.
    fn cycle_stats(&self) -> CycleStats;

    /// The simulator stops: the mirror logs its counters.
    fn finish(&mut self);
}

/// The mirror of `plan`'s robot link for `robot`, on `cell`; `resumed_at` is the servo cycle a
/// restarted simulator goes on from (lockstep counts from there).
pub fn open(
    plan: &Plan,
    robot: SimRobot,
    cell: &Cell,
    resumed_at: u64,
) -> Result<Box<dyn RobotMirror>, LinkOpenError> {
    Ok(match &plan.robot {
        crate::plan::RobotLinkPlan::Fri(f) => Box::new(CabinetMirror::open(plan, f, robot)?),
        crate::plan::RobotLinkPlan::Shm => Box::new(PeriodicMirror::open(plan, robot, cell)?),
        crate::plan::RobotLinkPlan::Lockstep => {
            Box::new(LockstepMirror::open(plan, robot, cell, resumed_at)?)
        }
    })
}

/// The simulator as the LWR4+'s controller cabinet: FRI on `fri.cabinet`, measurements sent to
/// `fri.local` every servo period, the commands answered applied to the simulated arm.
pub struct CabinetMirror {
    socket: fri::CabinetSocket<SimCabinetArm>,
    lp: rt::PeriodicLoop,
    answer_within: Duration,
    k: u64,
    last_state: Option<(fri::FriState, fri::Quality)>,
    drives_off: bool,
    cycle_s: f64,
}

impl CabinetMirror {
    /// The cabinet of `fri` for `robot`: bound, its loop at the servo's rate, its real-time
    /// settings just below the servo's.
    pub fn open(
        plan: &Plan,
        fri: &FriPlan,
        robot: SimRobot,
    ) -> Result<CabinetMirror, LinkOpenError> {
        let (servo, cabinet) = (fri.local, fri.cabinet);
        let torque = plan.servo.inner.is_torque();
        let cycle_s = 1.0 / plan.servo.rate_hz;
        let arm = SimCabinetArm::new(robot, &plan.chain)?;
        let sim = fri::CabinetSim::new(
            fri::CabinetConfig {
                cycle_s,
                control: if torque {
                    fri::ControlMode::JointImpedance
                } else {
                    fri::ControlMode::Position
                },
                ..fri::CabinetConfig::default()
            },
            arm,
        )
        .map_err(|e| LinkOpenError::Cabinet {
            cabinet,
            reason: format!("{e:?}"),
        })?;
        let socket =
            fri::CabinetSocket::open(cabinet, servo, sim).map_err(|e| LinkOpenError::Cabinet {
                cabinet,
                reason: format!("binding it: {e}"),
            })?;
        // the cabinet is a hard real-time controller: the simulator runs as one, just below the
        // servo, so that its own lateness does not rate the servo's answers late
        let mut rt_settings = plan.servo.rt;
        rt_settings.priority = rt_settings.priority.map(|p| p.saturating_sub(1).max(1));
        rt_settings.cpu = None;
        prepare_rt(&rt_settings, "sim")?;
        let lp = periodic_loop(plan.servo.period_ns, "sim")?;
        tracing::info!(
            "sim: the simulated {} behind an FRI cabinet on {cabinet} ({} control), sending to \
             {servo}",
            plan.chain.name(),
            if torque {
                "joint-impedance"
            } else {
                "joint-position"
            }
        );
        Ok(CabinetMirror {
            socket,
            lp,
            // the answer is awaited up to half a cycle after each measurement (the cabinet
            // expects it within the cycle); one that comes later is still taken before the next
            // tick
            answer_within: Duration::from_secs_f64(0.5 * cycle_s),
            k: 0,
            last_state: None,
            drives_off: false,
            cycle_s,
        })
    }
}

impl RobotMirror for CabinetMirror {
    fn cycle(&mut self, io: &mut SimIo) -> Result<(), MirrorError> {
        self.lp.wait();
        io.apply_pushes(&mut self.socket.sim_mut().arm_mut().robot);
        // the drives as a client asked (the fault taken at the end of the last cycle)
        let off = io.faults.drives_off(self.socket.sim().arm().robot.time());
        if off != self.drives_off {
            self.drives_off = off;
            self.socket.sim_mut().set_drives(!off);
            tracing::info!("sim: the drives {}", if off { "off" } else { "on" });
        }
        match self.socket.cycle(bus::monotonic_ns()) {
            Ok((tick, sent)) => {
                if sent {
                    let _ = self
                        .socket
                        .wait_answer(self.answer_within, bus::monotonic_ns);
                }
                if self.last_state != Some((tick.state, tick.quality)) {
                    tracing::info!("sim: FRI {:?}, quality {:?}", tick.state, tick.quality);
                    self.last_state = Some((tick.state, tick.quality));
                }
            }
            Err(e) => tracing::warn!("sim: FRI: {e}"),
        }
        if self.drives_off {
            // the cabinet does not drive the arm: the brakes hold it, the sensor samples on
            if let Err(e) = self.socket.sim_mut().arm_mut().brake(self.cycle_s) {
                tracing::warn!("sim: {e}");
            }
        }
        self.k += 1;
        let arm = self.socket.sim().arm();
        let (t, wrench, seq) = (arm.robot.time(), arm.wrench, arm.sensor_sequence);
        io.emit(t, self.k, wrench, seq)?;
        self.lp.cycle_done();
        Ok(())
    }

    fn cycle_stats(&self) -> CycleStats {
        cycle_stats(&self.lp.stats().snapshot())
    }

    fn finish(&mut self) {
        let st = self.socket.sim().stats();
        tracing::info!(
            "sim: FRI cabinet: {} sent, {} answered in time, {} missed, {} late, {} foreign, {} \
             drops to MON, {} refused",
            st.sent,
            st.timely,
            st.missed,
            st.late,
            st.foreign,
            st.drops,
            st.refused_jumps + st.refused_flags
        );
    }
}

/// The arm's state after a step, as the shared-memory mirrors publish it.
struct Arm {
    robot: SimRobot,
    n: usize,
    dt: f64,
    q: Vec<f64>,
    zeros: Vec<f64>,
    wrench: [f64; 6],
    seq: u64,
    measurements: bus::Publisher<JointMeasurement>,
    commands: bus::Subscriber<JointCommand>,
}

impl Arm {
    fn new(plan: &Plan, mut robot: SimRobot, cell: &Cell) -> Result<Arm, LinkOpenError> {
        let n = plan.chain.dof();
        let q0 = robot.q().to_vec();
        let zeros = vec![0.0; n];
        // the first measurement: the arm at rest at q0, the sensor's reading there
        let first = robot.step(&q0, &zeros, 1e-9).map_err(LinkOpenError::Sim)?;
        let (wrench, seq) = (first.wrench, first.sensor_sequence);
        let q = first.q.to_vec();
        Ok(Arm {
            robot,
            n,
            dt: 1.0 / plan.servo.rate_hz,
            q,
            zeros,
            wrench,
            seq,
            measurements: cell.publisher().on_bus(Process::Sim)?,
            commands: cell.subscriber().on_bus(Process::Sim)?,
        })
    }

    /// One step with `command` (none: hold still, no torque).
    fn step(&mut self, command: Option<&JointCommand>) -> Result<(), MirrorError> {
        let n = self.n;
        let sample = match command {
            Some(c) => self.robot.step(&c.q[..n], &c.tau[..n], self.dt),
            None => self.robot.step(&self.q, &self.zeros, self.dt),
        }
        .map_err(MirrorError::Step)?;
        self.q.copy_from_slice(sample.q);
        (self.wrench, self.seq) = (sample.wrench, sample.sensor_sequence);
        Ok(())
    }

    /// One step with the drives off: the brakes hold the arm where it is.
    fn brake(&mut self) -> Result<(), MirrorError> {
        let sample = self.robot.brake(self.dt).map_err(MirrorError::Step)?;
        self.q.copy_from_slice(sample.q);
        (self.wrench, self.seq) = (sample.wrench, sample.sensor_sequence);
        Ok(())
    }

    /// Measurement `k` (answering command `answered`) and the sensor's reading out; marked
    /// invalid while the drives are off (`faults`): the arm does not take commands.
    fn publish(&mut self, io: &mut SimIo, k: u64, answered: u64) -> Result<(), MirrorError> {
        let n = self.n;
        let takes_commands = !io.faults.drives_off(self.robot.time());
        let mut m = JointMeasurement {
            header: bus::Header::now(k, takes_commands),
            n: n as u32,
            command_sequence: answered,
            ..JointMeasurement::default()
        };
        m.q[..n].copy_from_slice(&self.q);
        self.measurements
            .publish(&m)
            .map_err(MirrorError::Publish)?;
        let t = self.robot.time();
        io.ft
            .emit_faulty(&mut io.faults, t, k, self.wrench, self.seq)
    }
}

/// The shared-memory topics on the simulator's own periodic loop.
pub struct PeriodicMirror {
    arm: Arm,
    lp: rt::PeriodicLoop,
    last_cmd: Option<JointCommand>,
    k: u64,
}

impl PeriodicMirror {
    /// The mirror of `plan` for `robot` on `cell`.
    pub fn open(
        plan: &Plan,
        robot: SimRobot,
        cell: &Cell,
    ) -> Result<PeriodicMirror, LinkOpenError> {
        let arm = Arm::new(plan, robot, cell)?;
        Ok(PeriodicMirror {
            arm,
            lp: periodic_loop(plan.servo.period_ns, "sim")?,
            last_cmd: None,
            k: 0,
        })
    }
}

impl RobotMirror for PeriodicMirror {
    fn cycle(&mut self, io: &mut SimIo) -> Result<(), MirrorError> {
        self.lp.wait();
        let n = self.arm.n;
        if let Ok(Some(c)) = self.arm.commands.latest()
            && c.all_finite()
            && c.n as usize == n
        {
            self.last_cmd = Some(c);
        }
        io.apply_pushes(&mut self.arm.robot);
        io.faults.take(&mut io.fault_topic, self.arm.robot.time());
        if io.faults.drives_off(self.arm.robot.time()) {
            self.arm.brake()?;
        } else {
            self.arm.step(self.last_cmd.as_ref())?;
        }
        self.k += 1;
        let answered = self.last_cmd.map_or(0, |c| c.header.sequence);
        self.arm.publish(io, self.k, answered)?;
        self.lp.cycle_done();
        Ok(())
    }

    fn cycle_stats(&self) -> CycleStats {
        cycle_stats(&self.lp.stats().snapshot())
    }

    fn finish(&mut self) {}
}

/// The shared-memory topics in lockstep with the servo.
pub struct LockstepMirror {
    arm: Arm,
    ready: bus::Notifier,
    command_event: bus::Listener,
    k: u64,
    started: bool,
}

impl LockstepMirror {
    /// The mirror of `plan` for `robot` on `cell`, counting cycles from `k0`.
    pub fn open(
        plan: &Plan,
        robot: SimRobot,
        cell: &Cell,
        k0: u64,
    ) -> Result<LockstepMirror, LinkOpenError> {
        let arm = Arm::new(plan, robot, cell)?;
        Ok(LockstepMirror {
            arm,
            ready: cell.notifier("measurement").on_bus(Process::Sim)?,
            command_event: cell.listener("command").on_bus(Process::Sim)?,
            k: k0,
            started: false,
        })
    }
}

impl RobotMirror for LockstepMirror {
    fn cycle(&mut self, io: &mut SimIo) -> Result<(), MirrorError> {
        let k = self.k;
        if !self.started {
            // the first measurement, before any command
            self.started = true;
            self.arm.publish(io, k, 0)?;
            let _ = self.ready.notify();
            return Ok(());
        }
        let answered = self
            .command_event
            .wait(2 * LOCKSTEP_TIMEOUT)
            .unwrap_or(false);
        let n = self.arm.n;
        let mut cmd = None;
        let _ = self.arm.commands.for_each(|c| {
            if c.header.sequence == k && c.all_finite() && c.n as usize == n {
                cmd = Some(*c);
            }
        });
        if answered && io.faults.drives_off(self.arm.robot.time()) {
            // the drives are off: the servo answered measurement k with nothing (it does not
            // command an arm that does not take commands); the brakes hold the arm, time goes
            // on. The faults asked for meanwhile apply from the next step.
            io.apply_pushes(&mut self.arm.robot);
            self.arm.brake()?;
            io.faults.take(&mut io.fault_topic, self.arm.robot.time());
            self.k += 1;
            self.arm.publish(io, self.k, self.k - 1)?;
            let _ = self.ready.notify();
            return Ok(());
        }
        let Some(c) = cmd else {
            // not answered yet (or a peer restarted): say it again
            self.arm.publish(io, k, k.saturating_sub(1))?;
            let _ = self.ready.notify();
            return Ok(());
        };
        io.apply_pushes(&mut self.arm.robot);
        io.faults.take(&mut io.fault_topic, self.arm.robot.time());
        self.arm.step(Some(&c))?;
        self.k += 1;
        self.arm.publish(io, self.k, self.k - 1)?;
        let _ = self.ready.notify();
        Ok(())
    }

    fn cycle_stats(&self) -> CycleStats {
        CycleStats::default()
    }

    fn finish(&mut self) {}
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
    pub fn new(robot: SimRobot, chain: &SerialChain) -> Result<SimCabinetArm, LinkOpenError> {
        if chain.dof() != JOINTS {
            return Err(LinkOpenError::Joints {
                expected: JOINTS,
                chain: chain.dof(),
            });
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

impl SimCabinetArm {
    /// One cabinet cycle of `dt` with the drives off: the brakes hold the arm, the sensor
    /// samples on.
    pub fn brake(&mut self, dt: f64) -> Result<(), SimRobotError> {
        let s = self.robot.brake(dt)?;
        self.wrench = s.wrench;
        self.sensor_sequence = s.sensor_sequence;
        Ok(())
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

/// The simulated sensor's faults a client asked for (`SimFault`), applied to its readings, and
/// the robot's drives switched off ([`SensorFaults::drives_off`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct SensorFaults {
    nan_until: f64,
    inf_until: f64,
    freeze_until: f64,
    spike: Option<[f64; 6]>,
    bias: [f64; 6],
    drives_off_until: f64,
}

impl SensorFaults {
    /// The faults asked for on `faults` at simulated time `t`.
    pub fn take(&mut self, faults: &mut bus::Subscriber<SimFault>, t: f64) {
        let _ = faults.for_each(|f| {
            let d = if f.duration_s.is_finite() && f.duration_s > 0.0 {
                f.duration_s
            } else {
                0.0
            };
            let finite = f.value.iter().all(|v| v.is_finite());
            match f.kind {
                SimFault::NAN => self.nan_until = t + d,
                SimFault::INFINITE => self.inf_until = t + d,
                SimFault::FREEZE => self.freeze_until = t + d,
                SimFault::DRIVES_OFF => self.drives_off_until = t + d,
                SimFault::SPIKE if finite => self.spike = Some(f.value),
                SimFault::BIAS_STEP if finite => {
                    for (b, v) in self.bias.iter_mut().zip(f.value) {
                        *b += v;
                    }
                }
                _ => tracing::warn!(
                    "sim: fault {} refused (unknown kind or non-finite value)",
                    f.kind
                ),
            }
        });
    }

    /// Whether the robot's drives are off at simulated time `t` (`SimFault::DRIVES_OFF`): the
    /// arm does not take commands.
    #[must_use]
    pub fn drives_off(&self, t: f64) -> bool {
        t < self.drives_off_until
    }

    /// The reading at `t` with the faults, or `None` while frozen (no new sample).
    pub fn apply(&mut self, t: f64, wrench: [f64; 6]) -> Option<[f64; 6]> {
        if t < self.freeze_until {
            return None;
        }
        let mut w = wrench;
        for (w, b) in w.iter_mut().zip(self.bias) {
            *w += b;
        }
        if let Some(s) = self.spike.take() {
            for (w, s) in w.iter_mut().zip(s) {
                *w += s;
            }
        }
        if t < self.nan_until {
            w = [f64::NAN; 6];
        } else if t < self.inf_until {
            w = [f64::INFINITY; 6];
        }
        Some(w)
    }
}

/// Where the simulator's wrist sensor goes: the `FtSample` topic (and its arrival, the
/// [`super::sensor::FT_EVENT`] event), or an RDT stream on `netft.sensor` as the Net F/T box
/// serves it (the admittance's driver thread then publishes and notifies).
// one value per process, made once
#[allow(clippy::large_enum_variant)]
pub enum SensorOut {
    /// The `FtSample` topic, and the event notified after each sample.
    Shm(bus::Publisher<FtSample>, bus::Notifier),
    /// An RDT stream, as the Net F/T box serves it.
    NetFt(Box<netft::SensorSim<LatestWrench>>),
}

impl SensorOut {
    /// The sensor output of `plan` on `cell`.
    pub fn open(plan: &SensorPlan, cell: &Cell) -> Result<SensorOut, SensorOpenError> {
        match plan {
            SensorPlan::Shm => Ok(SensorOut::Shm(
                cell.publisher().on_bus(Process::Sim)?,
                cell.notifier(super::sensor::FT_EVENT)
                    .on_bus(Process::Sim)?,
            )),
            SensorPlan::Netft(nf) => {
                let sensor = nf.sensor;
                let s = netft::SensorSim::open(
                    netft::SensorSimConfig {
                        local: sensor,
                        rate_hz: nf.rate_hz,
                        calibration: nf.calibration,
                    },
                    LatestWrench::default(),
                )
                .map_err(|source| SensorOpenError::NetftServe { sensor, source })?;
                tracing::info!("sim: the Net F/T sensor served on {sensor}");
                Ok(SensorOut::NetFt(Box::new(s)))
            }
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`, at simulated time
    /// `t`, with the faults in effect.
    pub fn emit_faulty(
        &mut self,
        faults: &mut SensorFaults,
        t: f64,
        k: u64,
        wrench: [f64; 6],
        seq: u64,
    ) -> Result<(), MirrorError> {
        match faults.apply(t, wrench) {
            Some(w) => self.emit(k, w, seq),
            None => Ok(()),
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`.
    pub fn emit(&mut self, k: u64, wrench: [f64; 6], seq: u64) -> Result<(), MirrorError> {
        match self {
            SensorOut::Shm(p, arrived) => {
                let f = FtSample {
                    header: bus::Header::now(k, true),
                    sensor_sequence: seq,
                    wrench,
                };
                p.publish(&f).map_err(MirrorError::Publish)?;
                // a lost wake-up is a late cycle for the admittance (its wait has a timeout),
                // not a reason to stop the arm
                let _ = arrived.notify();
            }
            SensorOut::NetFt(s) => {
                s.source_mut().0 = wrench;
                // a socket error is a lost record for the driver, not a reason to stop the arm
                let _ = s.tick(bus::monotonic_ns());
            }
        }
        Ok(())
    }
}
