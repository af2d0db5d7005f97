//! The process runtimes: each core of this crate attached to the cell's topics (`crates/bus`)
//! and driven by its loop (`crates/rt`), in one of two modes.
//!
//! - **Real time** (`cell.lockstep = false`): every process runs its own periodic loop at its
//!   configured rate and reads the newest sample of each topic; nobody waits for anybody.
//! - **Lockstep** (`cell.lockstep = true`, with the simulator): one servo cycle `k` is one
//!   simulator step. The simulator publishes measurement `k` and notifies `measurement`; the
//!   servo publishes robot state `k`, and on an admittance cycle (`k` a multiple of the rate
//!   ratio) notifies `state` and waits for the reference stamped `k`; it then publishes command
//!   `k` and notifies `command`; the simulator steps with it. Every number is then a function
//!   of the configuration alone. A peer that does not answer within [`LOCKSTEP_TIMEOUT`] is
//!   treated as absent for that cycle (the servo holds, the simulator re-sends), so a dead
//!   process never hangs the others. Ages are counted in cycles (the reference's horizon in
//!   servo periods), wall time only for heartbeats.
//!
//! Every process publishes a heartbeat every [`HEARTBEAT_PERIOD`], and the supervisor's
//! command is obeyed only while fresh: without a live supervisor saying `run`, the servo holds.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::{
    AdmittanceEnergy, AdmittanceGains, Cell, CellStatus, CompliantReference, CycleStats, FtSample,
    Goal, Heartbeat, JointCommand, JointMeasurement, OperatorCommand, Process, RobotState,
    SimFault, SimPush, SupervisorCommand, WrenchState,
};
use control::admittance::PoseTrajectory;
use dq::{DualQuat, PureDualQuat, UnitDualQuat, Vec3, Vec8};
use model::{Robot, SerialChain};
use sim::{Environment, FtSensorParams};
use wrench::{RawSample, WrenchConfig, WrenchParams, WrenchPipeline};

use crate::admittance::{AdmittanceCore, AdmittanceCycle};
use crate::config::{CellConfig, Link, SensorLink};
use crate::link::{FriServo, LatestWrench, SimCabinetArm};
use crate::servo::{ServoCore, ServoInput, ServoMode};
use crate::sim_robot::SimRobot;
use crate::supervisor::{HoldReason, SupervisorCore, Verdict};

/// How long a lockstep peer is waited for before it counts as absent for the cycle.
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_millis(50);
/// How long the servo waits for an FRI measurement before it counts the cycle as missing
/// (several cabinet cycles; the heartbeat goes on meanwhile).
pub const FRI_RECEIVE_TIMEOUT: Duration = Duration::from_millis(20);
/// How long a starting simulator looks for the cell's last robot state to resume from.
pub const RESUME_WAIT: Duration = Duration::from_millis(300);
/// With this variable set to a file name, the servo's periodic loop keeps every wake (deadline,
/// lateness, skipped deadlines; [`rt::WakeTrace`]) and writes them there when it stops: the
/// recorder benchmark compares parts of one run with it. Not for production: it holds
/// [`SERVO_TRACE_S`] of wakes in memory (16 bytes each).
pub const SERVO_TRACE_ENV: &str = "DQCELL_SERVO_TRACE";
/// The longest trace kept (s at the servo's rate): 30 minutes, 29 MB at 1 kHz.
pub const SERVO_TRACE_S: f64 = 1800.0;
/// How often a process sends its heartbeat (wall time).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(10);

/// Why a process could not start or had to end.
#[derive(Debug)]
pub struct RuntimeError(pub String);

impl core::fmt::Display for RuntimeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RuntimeError {}

fn fail(context: &str) -> impl Fn(&dyn core::fmt::Display) -> RuntimeError + '_ {
    move |e| RuntimeError(format!("{context}: {e}"))
}

macro_rules! tri {
    ($e:expr, $ctx:expr) => {
        $e.map_err(|e| fail($ctx)(&e))?
    };
}

/// The robot of the configuration, a serial arm.
pub fn load_chain(config_path: &str, config: &CellConfig) -> Result<SerialChain, RuntimeError> {
    struct Fs;
    impl model::DescriptionSource for Fs {
        fn read(&mut self, path: &str) -> Result<String, String> {
            std::fs::read_to_string(path).map_err(|e| e.to_string())
        }
    }
    let file = CellConfig::resolve(config_path, &config.cell.robot);
    let desc = tri!(model::description::load(&mut Fs, &file), "robot");
    match desc.robot {
        Robot::Serial(c) => Ok(c),
        Robot::BimanualMobile(_) => Err(RuntimeError(format!(
            "{file}: a cell drives one serial arm; this is a two-arm robot"
        ))),
    }
}

/// The wrench pipeline's configuration file of the cell, as written.
pub fn load_wrench_config(
    config_path: &str,
    config: &CellConfig,
) -> Result<WrenchConfig, RuntimeError> {
    let file = CellConfig::resolve(config_path, &config.admittance.wrench);
    let text = tri!(std::fs::read_to_string(&file), &file);
    let mut cfg: WrenchConfig =
        toml::from_str(&text).map_err(|e| RuntimeError(format!("{file}: {}", e.message())))?;
    // the pipeline's clock is the sensor's rate: the RDT stream's, or one sample per servo
    // period from the simulator's topic
    cfg.sample_rate_hz = match (&config.cell.sensor, &config.netft) {
        (SensorLink::Netft, Some(n)) => n.rate_hz,
        _ => config.servo.rate_hz,
    };
    Ok(cfg)
}

/// The wrench pipeline's validated parameters.
pub fn load_wrench(config_path: &str, config: &CellConfig) -> Result<WrenchParams, RuntimeError> {
    let cfg = load_wrench_config(config_path, config)?;
    WrenchParams::try_new(&cfg).map_err(|e| {
        RuntimeError(format!(
            "{}: {e}",
            CellConfig::resolve(config_path, &config.admittance.wrench)
        ))
    })
}

fn pose_of(v: &[f64; 8]) -> DualQuat {
    DualQuat::from_vec8(&Vec8::from_column_slice(v))
}

fn vec8_of(x: &DualQuat) -> [f64; 8] {
    let v = x.vec8();
    core::array::from_fn(|k| v[k])
}

fn cycle_stats(s: &rt::CycleStatsSnapshot) -> CycleStats {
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
struct Beat {
    publisher: bus::Publisher<Heartbeat>,
    process: Process,
    last: Option<std::time::Instant>,
    manager: ServiceManager,
}

impl Beat {
    fn new(cell: &Cell, process: Process) -> Result<Beat, RuntimeError> {
        Ok(Beat {
            publisher: tri!(cell.publisher::<Heartbeat>(), "heartbeat"),
            process,
            last: None,
            manager: ServiceManager::new(),
        })
    }

    fn send(&mut self, state: u32, cycle: CycleStats, force: bool) {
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

fn prepare_rt(config: &rt::LoopConfig, what: &str) -> Result<(), RuntimeError> {
    match rt::prepare(config) {
        Ok(applied) => {
            tracing::info!("{what}: {applied}");
            Ok(())
        }
        Err(e) => Err(RuntimeError(format!("{what}: {e}"))),
    }
}

fn apply_pushes(robot: &mut SimRobot, pushes: &mut bus::Subscriber<SimPush>) {
    let _ = pushes.for_each(|p| {
        let w = PureDualQuat::new(
            Vec3::new(p.wrench[0], p.wrench[1], p.wrench[2]),
            Vec3::new(p.wrench[3], p.wrench[4], p.wrench[5]),
        );
        if let Err(e) = robot.push(w, p.duration_s) {
            tracing::warn!("sim: {e}");
        }
    });
}

/// The simulated sensor's faults a client asked for (`SimFault`), applied to its readings.
#[derive(Clone, Copy, Debug, Default)]
struct SensorFaults {
    nan_until: f64,
    inf_until: f64,
    freeze_until: f64,
    spike: Option<[f64; 6]>,
    bias: [f64; 6],
}

impl SensorFaults {
    fn take(&mut self, faults: &mut bus::Subscriber<SimFault>, t: f64) {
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

    /// The reading at `t` with the faults, or `None` while frozen (no new sample).
    fn apply(&mut self, t: f64, wrench: [f64; 6]) -> Option<[f64; 6]> {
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

/// Where the simulator's wrist sensor goes: the `FtSample` topic, or an RDT stream on
/// `netft.sensor` as the Net F/T box serves it.
enum SensorOut {
    Shm(bus::Publisher<FtSample>),
    NetFt(Box<netft::SensorSim<LatestWrench>>),
}

impl SensorOut {
    fn open(config: &CellConfig, cell: &Cell) -> Result<SensorOut, RuntimeError> {
        match config.cell.sensor {
            SensorLink::Shm => Ok(SensorOut::Shm(tri!(cell.publisher::<FtSample>(), "sim"))),
            SensorLink::Netft => {
                let (_, sensor) = config.netft_addresses().map_err(RuntimeError)?;
                let Some(n) = &config.netft else {
                    return Err(RuntimeError("sim: no [netft] table".into()));
                };
                let calibration = netft::Calibration::new(n.counts_per_force, n.counts_per_torque)
                    .map_err(|e| RuntimeError(format!("sim: netft: {e:?}")))?;
                let s = netft::SensorSim::open(
                    netft::SensorSimConfig {
                        local: sensor,
                        rate_hz: n.rate_hz,
                        calibration,
                    },
                    LatestWrench::default(),
                )
                .map_err(|e| RuntimeError(format!("sim: serving RDT on {sensor}: {e}")))?;
                tracing::info!("sim: the Net F/T sensor served on {sensor}");
                Ok(SensorOut::NetFt(Box::new(s)))
            }
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`, at simulated time
    /// `t`, with the faults in effect.
    fn emit_faulty(
        &mut self,
        faults: &mut SensorFaults,
        t: f64,
        k: u64,
        wrench: [f64; 6],
        seq: u64,
    ) -> Result<(), RuntimeError> {
        match faults.apply(t, wrench) {
            Some(w) => self.emit(k, w, seq),
            None => Ok(()),
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`.
    fn emit(&mut self, k: u64, wrench: [f64; 6], seq: u64) -> Result<(), RuntimeError> {
        match self {
            SensorOut::Shm(p) => {
                let f = FtSample {
                    header: bus::Header::now(k, true),
                    sensor_sequence: seq,
                    wrench,
                };
                tri!(p.publish(&f), "sim");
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

/// The simulator as the LWR4+'s controller cabinet: FRI on `fri.cabinet`, measurements sent to
/// `fri.local` every servo period, the commands answered applied to the simulated arm.
fn run_sim_cabinet(
    config: &CellConfig,
    chain: &SerialChain,
    robot: SimRobot,
    (ft, fault_topic): (&mut SensorOut, &mut bus::Subscriber<SimFault>),
    pushes: &mut bus::Subscriber<SimPush>,
    beat: &mut Beat,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let (servo, cabinet) = config.fri_addresses().map_err(RuntimeError)?;
    let torque = config.servo.inner.is_torque();
    let cycle_s = 1.0 / config.servo.rate_hz;
    let arm = SimCabinetArm::new(robot, chain)?;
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
    .map_err(|e| RuntimeError(format!("sim: cabinet: {e:?}")))?;
    let mut socket = fri::CabinetSocket::open(cabinet, servo, sim)
        .map_err(|e| RuntimeError(format!("sim: binding the cabinet's {cabinet}: {e}")))?;
    // the cabinet is a hard real-time controller: the simulator runs as one, just below the
    // servo, so that its own lateness does not rate the servo's answers late
    let mut rt_settings = config.servo.rt;
    rt_settings.priority = rt_settings.priority.map(|p| p.saturating_sub(1).max(1));
    rt_settings.cpu = None;
    prepare_rt(&rt_settings.loop_config(config.servo.rate_hz), "sim")?;
    let mut lp = tri!(rt::PeriodicLoop::new((cycle_s * 1e9).round() as u64), "sim");
    // the answer is awaited up to half a cycle after each measurement (the cabinet expects it
    // within the cycle); one that comes later is still taken before the next tick
    let answer_within = Duration::from_secs_f64(0.5 * cycle_s);
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "sim: the simulated {} behind an FRI cabinet on {cabinet} ({} control), sending to {servo}",
        chain.name(),
        if torque {
            "joint-impedance"
        } else {
            "joint-position"
        }
    );
    let mut k: u64 = 0;
    let mut last_state = None;
    let mut faults = SensorFaults::default();
    while !stop.load(Ordering::Relaxed) {
        lp.wait();
        apply_pushes(&mut socket.sim_mut().arm_mut().robot, pushes);
        match socket.cycle(bus::monotonic_ns()) {
            Ok((tick, sent)) => {
                if sent {
                    let _ = socket.wait_answer(answer_within, bus::monotonic_ns);
                }
                if last_state != Some((tick.state, tick.quality)) {
                    tracing::info!("sim: FRI {:?}, quality {:?}", tick.state, tick.quality);
                    last_state = Some((tick.state, tick.quality));
                }
            }
            Err(e) => tracing::warn!("sim: FRI: {e}"),
        }
        k += 1;
        let arm = socket.sim().arm();
        let t = arm.robot.time();
        faults.take(fault_topic, t);
        ft.emit_faulty(&mut faults, t, k, arm.wrench, arm.sensor_sequence)?;
        lp.cycle_done();
        beat.send(
            Heartbeat::RUNNING,
            cycle_stats(&lp.stats().snapshot()),
            false,
        );
    }
    let st = socket.sim().stats();
    tracing::info!(
        "sim: FRI cabinet: {} sent, {} answered in time, {} missed, {} late, {} foreign, {} drops \
         to MON, {} refused",
        st.sent,
        st.timely,
        st.missed,
        st.late,
        st.foreign,
        st.drops,
        st.refused_jumps + st.refused_flags
    );
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// The simulated robot process.
pub fn run_sim(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let Some(s) = &config.sim else {
        return Err(RuntimeError("the configuration has no [sim] table".into()));
    };
    let sensor = FtSensorParams {
        sensor_in_flange: UnitDualQuat::IDENTITY,
        tool_mass: s.tool_mass,
        tool_com: Vec3::new(s.tool_com[0], s.tool_com[1], s.tool_com[2]),
        bias: s.bias,
        noise_std: s.noise_std,
        resolution: s.resolution,
        seed: s.seed,
    };
    let torque = config.servo.inner.is_torque();
    let cell = tri!(Cell::open(&config.cell.name, Process::Sim), "sim");
    // a restarted simulator resumes the arm where the cell last measured it (a robot does not
    // jump because its simulator restarted): the robot state's history holds it
    let resumed = {
        let mut states = tri!(cell.subscriber::<RobotState>(), "sim");
        let until = std::time::Instant::now() + RESUME_WAIT;
        let mut last = None;
        while last.is_none() && std::time::Instant::now() < until {
            if let Ok(Some(st)) = states.latest()
                && st.all_finite()
                && st.n as usize == chain.dof()
                && st.mode != RobotState::STARTING
            {
                last = Some(st);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        last
    };
    let q0: Vec<f64> = match &resumed {
        Some(st) => {
            tracing::info!(
                "sim: resuming the arm at the last measured joints (servo cycle {})",
                st.header.sequence
            );
            st.q[..chain.dof()].to_vec()
        }
        None => s.q0.clone(),
    };
    let mut robot = tri!(
        SimRobot::new(&chain, &q0, torque, s.lag_s, sensor, Environment::Free),
        "sim"
    );
    let mut ft = SensorOut::open(config, &cell)?;
    let mut pushes = tri!(cell.subscriber::<SimPush>(), "sim");
    let mut fault_topic = tri!(cell.subscriber::<SimFault>(), "sim");
    let mut faults = SensorFaults::default();
    let mut beat = Beat::new(&cell, Process::Sim)?;
    let dt = 1.0 / config.servo.rate_hz;
    let n = chain.dof();
    if config.cell.link == Link::Fri {
        return run_sim_cabinet(
            config,
            &chain,
            robot,
            (&mut ft, &mut fault_topic),
            &mut pushes,
            &mut beat,
            stop,
        );
    }
    let mut measurements = tri!(cell.publisher::<JointMeasurement>(), "sim");
    let mut commands = tri!(cell.subscriber::<JointCommand>(), "sim");
    let publish = |k: u64,
                   answered: u64,
                   q: &[f64],
                   wrench: [f64; 6],
                   seq: u64,
                   measurements: &mut bus::Publisher<JointMeasurement>,
                   ft: &mut SensorOut,
                   faults: &mut SensorFaults,
                   t: f64|
     -> Result<(), RuntimeError> {
        let mut m = JointMeasurement {
            header: bus::Header::now(k, true),
            n: n as u32,
            command_sequence: answered,
            ..JointMeasurement::default()
        };
        m.q[..n].copy_from_slice(q);
        tri!(measurements.publish(&m), "sim");
        ft.emit_faulty(faults, t, k, wrench, seq)
    };
    let q0 = robot.q().to_vec();
    let zeros = vec![0.0; n];
    // the first measurement: the arm at rest at q0, the sensor's reading there
    let first = tri!(robot.step(&q0, &zeros, 1e-9), "sim");
    let (mut wrench, mut seq) = (first.wrench, first.sensor_sequence);
    let mut q = first.q.to_vec();
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "sim: the simulated {} at its start joints, {} mode, {}",
        chain.name(),
        if torque { "torque" } else { "position" },
        if config.cell.lockstep {
            "lockstep"
        } else {
            "real time"
        }
    );
    if config.cell.lockstep {
        let ready = tri!(cell.notifier("measurement"), "sim");
        let command_event = tri!(cell.listener("command"), "sim");
        // resumed: the cycle count goes on from the servo's last
        let mut k: u64 = resumed.map_or(0, |st| st.header.sequence);
        publish(
            k,
            0,
            &q,
            wrench,
            seq,
            &mut measurements,
            &mut ft,
            &mut faults,
            robot.time(),
        )?;
        let _ = ready.notify();
        while !stop.load(Ordering::Relaxed) {
            beat.send(Heartbeat::RUNNING, CycleStats::default(), false);
            let _ = command_event.wait(2 * LOCKSTEP_TIMEOUT);
            let mut cmd = None;
            let _ = commands.for_each(|c| {
                if c.header.sequence == k && c.all_finite() && c.n as usize == n {
                    cmd = Some(*c);
                }
            });
            let Some(c) = cmd else {
                // not answered yet (or a peer restarted): say it again
                publish(
                    k,
                    k.saturating_sub(1),
                    &q,
                    wrench,
                    seq,
                    &mut measurements,
                    &mut ft,
                    &mut faults,
                    robot.time(),
                )?;
                let _ = ready.notify();
                continue;
            };
            apply_pushes(&mut robot, &mut pushes);
            faults.take(&mut fault_topic, robot.time());
            let sample = tri!(robot.step(&c.q[..n], &c.tau[..n], dt), "sim");
            q.copy_from_slice(sample.q);
            (wrench, seq) = (sample.wrench, sample.sensor_sequence);
            k += 1;
            let t = robot.time();
            publish(
                k,
                k - 1,
                &q,
                wrench,
                seq,
                &mut measurements,
                &mut ft,
                &mut faults,
                t,
            )?;
            let _ = ready.notify();
        }
    } else {
        let mut lp = tri!(rt::PeriodicLoop::new((dt * 1e9).round() as u64), "sim");
        let mut last_cmd: Option<JointCommand> = None;
        let mut k: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            lp.wait();
            if let Ok(Some(c)) = commands.latest()
                && c.all_finite()
                && c.n as usize == n
            {
                last_cmd = Some(c);
            }
            apply_pushes(&mut robot, &mut pushes);
            faults.take(&mut fault_topic, robot.time());
            // no command yet: hold where it is, no torque
            let sample = match &last_cmd {
                Some(c) => tri!(robot.step(&c.q[..n], &c.tau[..n], dt), "sim"),
                None => tri!(robot.step(&q, &zeros, dt), "sim"),
            };
            q.copy_from_slice(sample.q);
            k += 1;
            let answered = last_cmd.map_or(0, |c| c.header.sequence);
            let (w, sq) = (sample.wrench, sample.sensor_sequence);
            let t = robot.time();
            publish(
                k,
                answered,
                &q,
                w,
                sq,
                &mut measurements,
                &mut ft,
                &mut faults,
                t,
            )?;
            lp.cycle_done();
            beat.send(
                Heartbeat::RUNNING,
                cycle_stats(&lp.stats().snapshot()),
                false,
            );
        }
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// The servo process.
pub fn run_servo(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let n = chain.dof();
    let mut core = tri!(
        ServoCore::new(
            &chain,
            &config.servo.inner,
            config.servo.filter_alpha,
            config.servo.hold_deceleration,
        )
        .and_then(|c| c.with_hold_time(config.servo.hold_time_s)),
        "servo"
    );
    let cell = tri!(Cell::open(&config.cell.name, Process::Servo), "servo");
    // the robot link: FRI (the servo publishes what it measures, for the cell's observers) or
    // the simulator's topics
    let over_fri = config.cell.link == Link::Fri;
    let mut fri = if over_fri {
        prepare_rt(&config.servo.rt.loop_config(config.servo.rate_hz), "servo")?;
        let f = FriServo::open(config, &chain, FRI_RECEIVE_TIMEOUT)?;
        tracing::info!(
            "servo: FRI on {}, accepting the cabinet {} only",
            f.local_addr()
                .map_or_else(|| "?".to_string(), |a| a.to_string()),
            config.fri.as_ref().map_or("?", |f| f.cabinet.as_str())
        );
        Some(f)
    } else {
        None
    };
    let mut measured = if over_fri {
        Some(tri!(cell.publisher::<JointMeasurement>(), "servo"))
    } else {
        None
    };
    let mut measurements = tri!(cell.subscriber::<JointMeasurement>(), "servo");
    let mut fri_stats = rt::CycleStatistics::new();
    let mut last_rx_ns: Option<u64> = None;
    let mut references = tri!(cell.subscriber::<CompliantReference>(), "servo");
    let mut supervisor = tri!(cell.subscriber::<SupervisorCommand>(), "servo");
    let mut commands = tri!(cell.publisher::<JointCommand>(), "servo");
    let mut states = tri!(cell.publisher::<RobotState>(), "servo");
    let mut beat = Beat::new(&cell, Process::Servo)?;
    let period_ns = (1e9 / config.servo.rate_hz).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let ratio = (config.servo.rate_hz / config.admittance.rate_hz)
        .round()
        .max(1.0) as u64;
    let supervisor_timeout_ns = (config.servo.supervisor_timeout_s * 1e9) as u64;
    let lockstep = config.cell.lockstep;
    let mut last_run_ns: Option<u64> = None;
    let mut reference: Option<CompliantReference> = None;
    let torque = config.servo.inner.is_torque();
    // real time: the periodic loop; lockstep: the simulator's beat; FRI: the cabinet's
    let mut lp = if lockstep || over_fri {
        None
    } else {
        prepare_rt(&config.servo.rt.loop_config(config.servo.rate_hz), "servo")?;
        Some(tri!(rt::PeriodicLoop::new(period_ns), "servo"))
    };
    // every wake of the periodic loop, for a benchmark (docs/performance.md)
    let mut trace = match (&lp, std::env::var_os(SERVO_TRACE_ENV)) {
        (Some(_), Some(path)) => {
            let capacity = (config.servo.rate_hz * SERVO_TRACE_S) as usize;
            tracing::info!(
                "servo: tracing up to {capacity} wakes into {} ({SERVO_TRACE_ENV})",
                path.to_string_lossy()
            );
            Some((path, rt::WakeTrace::with_capacity(capacity)))
        }
        _ => None,
    };
    let measurement_event = if lockstep {
        Some(tri!(cell.listener("measurement"), "servo"))
    } else {
        None
    };
    let command_ready = tri!(cell.notifier("command"), "servo");
    let state_ready = tri!(cell.notifier("state"), "servo");
    let reference_event = if lockstep {
        Some(tri!(cell.listener("reference"), "servo"))
    } else {
        None
    };
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!("servo: {} at {} Hz", chain.name(), config.servo.rate_hz);
    let mut last_k: Option<u64> = None;
    let mut last_command: Option<JointCommand> = None;
    let mut pose_data = model::ChainData::new(&chain);
    while !stop.load(Ordering::Relaxed) {
        // the measurement of this cycle
        let mut link_hold: Option<[f64; 7]> = None;
        let mut robot_commanded: Option<[f64; 7]> = None;
        let m = if let Some(f) = &mut fri {
            let got = match f.receive() {
                Ok(g) => g,
                Err(e) => {
                    tracing::warn!("servo: {e}");
                    None
                }
            };
            let Some(fm) = got else {
                beat.send(
                    if f.cycles == 0 {
                        Heartbeat::STARTING
                    } else {
                        Heartbeat::HOLDING
                    },
                    cycle_stats(&fri_stats.snapshot()),
                    false,
                );
                continue;
            };
            let now = bus::monotonic_ns();
            if let Some(prev) = last_rx_ns {
                // lateness: how much later than one cycle after the previous measurement it
                // came; a gap of whole cycles counts the measurements missed
                let gap = now.saturating_sub(prev);
                let cycles = (gap + period_ns / 2) / period_ns.max(1);
                fri_stats.record_wake(gap.saturating_sub(period_ns), cycles.saturating_sub(1));
            }
            last_rx_ns = Some(now);
            if !fm.may_command {
                link_hold = Some(fm.commanded);
            }
            robot_commanded = Some(fm.commanded);
            let mut jm = JointMeasurement {
                header: bus::Header::new(f.cycles, now, true),
                n: n as u32,
                command_sequence: f.cycles.saturating_sub(1),
                ..JointMeasurement::default()
            };
            jm.q[..n].copy_from_slice(&fm.q[..n]);
            jm.tau[..n].copy_from_slice(&fm.tau[..n]);
            if let Some(p) = &mut measured {
                let _ = p.publish(&jm);
            }
            Some(jm)
        } else if let Some(lp) = &mut lp {
            let wake = lp.wait();
            if let Some((_, t)) = &mut trace {
                t.record(&wake);
            }
            match measurements.latest() {
                Ok(Some(m)) => Some(m),
                _ => None,
            }
        } else {
            let ev = measurement_event.as_ref();
            let _ = ev.map(|l| l.wait(LOCKSTEP_TIMEOUT));
            let mut newest = None;
            let _ = measurements.for_each(|m| newest = Some(*m));
            if newest.is_none() {
                let _ = states.update_connections();
            }
            if let (Some(m), Some(c)) = (&newest, &last_command)
                && Some(m.header.sequence) == last_k
            {
                // the simulator says cycle k again: it missed our command; send it again
                let _ = commands.publish(c);
                let _ = command_ready.notify();
                continue;
            }
            newest
        };
        let Some(m) = m else {
            // a late subscriber (a restarted simulator looking for where the arm was) gets the
            // state's history when the publisher acts
            let _ = states.update_connections();
            beat.send(Heartbeat::STARTING, CycleStats::default(), false);
            continue;
        };
        if !(m.all_finite() && m.n as usize == n) {
            // nothing is sent on a measurement that cannot be trusted (FRI: the cabinet's own
            // position is echoed)
            if let Some(f) = &mut fri {
                let _ = f.answer(None);
            }
            beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
            continue;
        }
        let k = m.header.sequence;
        last_k = Some(k);
        let now_ns = bus::monotonic_ns();
        if let Ok(Some(s)) = supervisor.latest() {
            if s.command == SupervisorCommand::RUN && s.header.is_valid() {
                last_run_ns = Some(s.header.timestamp_ns);
            } else {
                last_run_ns = None;
            }
        }
        let supervised =
            last_run_ns.is_some_and(|t| now_ns.saturating_sub(t) <= supervisor_timeout_ns);
        // publish the state first: the admittance of this cycle reads it
        let mut state = RobotState {
            n: n as u32,
            mode: core.mode() as u32,
            ..RobotState::default()
        };
        state.q[..n].copy_from_slice(&m.q[..n]);
        let (_, qd_hat) = core.filtered();
        state.qd[..n].copy_from_slice(qd_hat);
        // the pose at this measurement (the core's is of the last cycle), in both modes
        if let Ok(x) = model::kinematics::forward_kinematics(&chain, &mut pose_data, &m.q[..n]) {
            state.pose = vec8_of(&x.dual_quat());
        }
        if let Some(lp) = &lp {
            state.cycle = cycle_stats(&lp.stats().snapshot());
        } else if over_fri {
            state.cycle = cycle_stats(&fri_stats.snapshot());
        }
        state.header = bus::Header::new(k, now_ns, true);
        let _ = states.publish(&state);
        if lockstep && k.is_multiple_of(ratio) {
            let _ = state_ready.notify();
            // wait for the reference of this cycle
            let deadline = std::time::Instant::now() + LOCKSTEP_TIMEOUT;
            loop {
                let _ = references.for_each(|r| reference = Some(*r));
                if reference.is_some_and(|r| r.header.sequence >= k) {
                    break;
                }
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                if left.is_zero() {
                    break;
                }
                let _ = reference_event.as_ref().map(|l| l.wait(left));
            }
        } else if let Ok(Some(r)) = references.latest() {
            reference = Some(r);
        }
        let input_reference = reference.map(|r| {
            let age_ns = if lockstep {
                k.saturating_sub(r.header.sequence) * period_ns
            } else {
                r.header.age_ns(now_ns)
            };
            let fresh = r.header.is_valid() && r.all_finite() && age_ns <= r.valid_for_ns;
            let traj = PoseTrajectory {
                x: UnitDualQuat::new_unchecked(pose_of(&r.x)),
                dx: pose_of(&r.dx),
                ddx: pose_of(&r.ddx),
            };
            (traj, fresh)
        });
        let input = ServoInput {
            q: &m.q[..n],
            reference: input_reference,
            hold: !supervised,
            link_hold: link_hold.as_ref().map(|q| &q[..n]),
            commanded: robot_commanded.as_ref().map(|q| &q[..n]),
        };
        let mut answered = false;
        if let Some(cmd) = core.step(&input, dt) {
            let mut c = JointCommand {
                header: bus::Header::new(k, bus::monotonic_ns(), true),
                n: n as u32,
                mode: if torque {
                    JointCommand::MODE_TORQUE
                } else {
                    JointCommand::MODE_POSITION
                },
                ..JointCommand::default()
            };
            c.q[..n].copy_from_slice(&cmd.q);
            c.qd[..n].copy_from_slice(&cmd.qd);
            c.tau[..n].copy_from_slice(&cmd.tau);
            if core.mode() == ServoMode::Tracking {
                c.reference_stamp_ns = reference.map_or(0, |r| r.header.timestamp_ns);
            }
            // non-finite numbers never reach the robot
            if c.all_finite() {
                if let Some(f) = &mut fri {
                    answered = true;
                    let to_robot = if link_hold.is_some() {
                        None
                    } else if torque {
                        Some(&c.tau[..n])
                    } else {
                        Some(&c.q[..n])
                    };
                    if let Err(e) = f.answer(to_robot) {
                        tracing::warn!("servo: {e}");
                    }
                }
                let _ = commands.publish(&c);
                let _ = command_ready.notify();
                last_command = Some(c);
            }
        }
        if let (Some(f), false) = (&mut fri, answered) {
            // every measurement is answered: without a command, the cabinet's own position
            if let Err(e) = f.answer(None) {
                tracing::warn!("servo: {e}");
            }
        }
        if let (Some(_), Some(t)) = (&fri, last_rx_ns) {
            fri_stats.record_compute(bus::monotonic_ns().saturating_sub(t));
        }
        let hb_state = match core.mode() {
            ServoMode::Tracking => Heartbeat::RUNNING,
            ServoMode::Holding => Heartbeat::HOLDING,
            ServoMode::Starting => Heartbeat::STARTING,
        };
        let stats = match &mut lp {
            Some(lp) => {
                lp.cycle_done();
                cycle_stats(&lp.stats().snapshot())
            }
            None if over_fri => cycle_stats(&fri_stats.snapshot()),
            None => CycleStats::default(),
        };
        beat.send(hb_state, stats, false);
    }
    if let Some(f) = &fri {
        let st = f.stats();
        tracing::info!(
            "servo: FRI: {} measurements answered ({} commanded, {} echoed), {} missing, {} late, \
             {} malformed, {} out of order, {} foreign, {} drops to MON",
            st.answered,
            st.commanded,
            st.echoed,
            st.missing,
            st.late,
            st.malformed,
            st.out_of_order,
            st.foreign,
            st.drops
        );
    }
    if let Some((path, t)) = &trace {
        match std::fs::File::create(path).and_then(|f| t.write_to(std::io::BufWriter::new(f))) {
            Ok(()) => tracing::info!(
                "servo: {} wakes written to {} ({} beyond the trace's capacity)",
                t.wakes().len(),
                path.to_string_lossy(),
                t.dropped()
            ),
            Err(e) => tracing::warn!(
                "servo: cannot write the wake trace {}: {e}",
                path.to_string_lossy()
            ),
        }
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// The admittance process; with `cell.sensor = "netft"`, its sensor thread reads the Net F/T
/// box and publishes the raw wrench topic that the admittance's loop reads.
pub fn run_admittance(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    if config.cell.sensor != SensorLink::Netft {
        return run_admittance_loop(config_path, config, stop);
    }
    let driver = crate::link::open_netft_driver(config)?;
    let quit = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let sensor = scope.spawn(|| {
            // the sensor's thread runs at the admittance's real-time priority (a starved
            // driver loses records and lets the wrench go stale: the soak on a loaded machine
            // showed both); the policy is per thread, so it is set here
            prepare_rt(
                &config.admittance.rt.loop_config(config.admittance.rate_hz),
                "admittance: Net F/T thread",
            )?;
            crate::link::run_netft_driver(config, driver, &quit)
        });
        let result = run_admittance_loop(config_path, config, stop);
        quit.store(true, Ordering::Relaxed);
        match sensor.join() {
            Ok(Ok(st)) => tracing::info!(
                "admittance: Net F/T: {} samples, {} missing in {} gaps, {} out of order, {} \
                 malformed, {} foreign, {} flagged",
                st.yielded,
                st.missing,
                st.gaps,
                st.out_of_order,
                st.malformed,
                st.foreign,
                st.status_flagged
            ),
            Ok(Err(e)) => tracing::error!("admittance: {e}"),
            Err(_) => tracing::error!("admittance: the Net F/T thread ended abnormally"),
        }
        result
    })
}

fn run_admittance_loop(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let n = chain.dof();
    let pipeline = WrenchPipeline::new(load_wrench(config_path, config)?);
    let mut core = tri!(
        AdmittanceCore::new(
            &chain,
            &config.admittance.law,
            pipeline,
            config.admittance.wrench_timeout_s,
        ),
        "admittance"
    );
    if config.admittance.tare_at_start {
        tri!(core.tare_at_start(), "admittance");
    }
    let cell = tri!(
        Cell::open(&config.cell.name, Process::Admittance),
        "admittance"
    );
    let mut states = tri!(cell.subscriber::<RobotState>(), "admittance");
    let mut ft = tri!(cell.subscriber::<FtSample>(), "admittance");
    let mut goals = tri!(cell.subscriber::<Goal>(), "admittance");
    let mut gains = tri!(cell.subscriber::<AdmittanceGains>(), "admittance");
    let mut operator = tri!(cell.subscriber::<OperatorCommand>(), "admittance");
    let mut references = tri!(cell.publisher::<CompliantReference>(), "admittance");
    let mut wrenches = tri!(cell.publisher::<WrenchState>(), "admittance");
    let mut energies = tri!(cell.publisher::<AdmittanceEnergy>(), "admittance");
    let started_ns = bus::monotonic_ns();
    let goal_limits = config.supervisor.goal_limits();
    let running_law = config.admittance.law.clone();
    let mut beat = Beat::new(&cell, Process::Admittance)?;
    let lockstep = config.cell.lockstep;
    let period_ns = (1e9 / config.admittance.rate_hz).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let horizon_ns = (config.admittance.reference_horizon_s * 1e9).round() as u64;
    let mut lp = if lockstep {
        None
    } else {
        prepare_rt(
            &config.admittance.rt.loop_config(config.admittance.rate_hz),
            "admittance",
        )?;
        Some(tri!(rt::PeriodicLoop::new(period_ns), "admittance"))
    };
    let state_event = if lockstep {
        Some(tri!(cell.listener("state"), "admittance"))
    } else {
        None
    };
    let reference_ready = tri!(cell.notifier("reference"), "admittance");
    let mut samples: Vec<RawSample> = Vec::with_capacity(64);
    let mut last_seq: Option<u64> = None;
    let mut last_state: Option<u64> = None;
    let mut pending_goal: Option<Goal> = None;
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "admittance: {:?} at {} Hz",
        config.admittance.law,
        config.admittance.rate_hz
    );
    let ratio = (config.servo.rate_hz / config.admittance.rate_hz)
        .round()
        .max(1.0) as u64;
    while !stop.load(Ordering::Relaxed) {
        let state = if let Some(lp) = &mut lp {
            lp.wait();
            states.latest().ok().flatten()
        } else {
            let _ = state_event.as_ref().map(|l| l.wait(LOCKSTEP_TIMEOUT));
            let mut newest = None;
            let _ = states.for_each(|s| {
                if s.header.sequence.is_multiple_of(ratio) {
                    newest = Some(*s);
                }
            });
            newest.filter(|s| Some(s.header.sequence) != last_state)
        };
        let Some(state) = state else {
            beat.send(Heartbeat::STARTING, CycleStats::default(), false);
            continue;
        };
        if !(state.all_finite() && state.n as usize == n) {
            beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
            continue;
        }
        last_state = Some(state.header.sequence);
        // goals: validated by the core; a refused one leaves the goal in effect. Before the first
        // cycle there is no goal yet (it starts at the measured pose): a goal already waiting
        // (the topic's history, for a restarted admittance) is kept for after it
        let _ = goals.for_each(|g| pending_goal = Some(*g));
        let starting = core.is_starting();
        if let (Some(g), false, Some(goal)) = (pending_goal, starting, core.goal_mut()) {
            pending_goal = None;
            // within the supervisor's workspace and speeds: refused outside, slowed down
            // when too fast
            let result = if g.kind == Goal::KIND_TARGET {
                goal.move_to_within(&pose_of(&g.x), g.duration_s, &goal_limits)
                    .map(|used| {
                        if used > g.duration_s {
                            tracing::warn!(
                                "admittance: goal slowed down to the speed limits: {used:.2} s \
                                 instead of {:.2} s",
                                g.duration_s
                            );
                        }
                    })
            } else {
                goal.set_sample_within(
                    &pose_of(&g.x),
                    &pose_of(&g.dx),
                    &pose_of(&g.ddx),
                    &goal_limits,
                )
            };
            if let Err(e) = result {
                tracing::warn!("admittance: {e}");
            }
        }
        // a new gain set: validated, refused sets leave the running gains
        let _ = gains.for_each(|g| match gains_of(g, &running_law) {
            Ok(law) => match core.set_gains(&law) {
                Ok(()) => tracing::info!("admittance: new gains: {law:?}"),
                Err(e) => tracing::warn!("admittance: gain set refused: {e}"),
            },
            Err(e) => tracing::warn!("admittance: gain set refused: {e}"),
        });
        // an operator's tare or tool change (validated by the pipeline)
        let _ = operator.for_each(|c| match c.command {
            OperatorCommand::TARE => match core.pipeline_mut().tare() {
                Ok(()) => tracing::info!("admittance: taring"),
                Err(e) => tracing::warn!("admittance: tare refused: {e}"),
            },
            OperatorCommand::TOOL => {
                let tool = wrench::ToolParams {
                    mass: c.values[0],
                    center_of_mass: [c.values[1], c.values[2], c.values[3]],
                };
                match core.pipeline_mut().change_tool(&tool) {
                    Ok(()) => tracing::info!("admittance: tool changed: {tool:?}"),
                    Err(e) => tracing::warn!("admittance: tool change refused: {e}"),
                }
            }
            _ => {}
        });
        samples.clear();
        let _ = ft.for_each(|s| {
            // a sample the sensor flagged (Net F/T status) is not passed on
            if samples.len() < samples.capacity()
                && s.header.is_valid()
                && (!lockstep || s.header.sequence <= state.header.sequence)
                && last_seq.is_none_or(|l| s.sensor_sequence > l)
            {
                samples.push(RawSample {
                    sequence: s.sensor_sequence,
                    wrench: s.wrench,
                });
            }
        });
        if let Some(s) = samples.last() {
            last_seq = Some(s.sequence);
        }
        let out = match core.step(
            &AdmittanceCycle {
                q: &state.q[..n],
                samples: &samples,
            },
            dt,
        ) {
            Ok(o) => o,
            Err(e) => {
                tracing::warn!("admittance: {e}");
                continue;
            }
        };
        let now_ns = bus::monotonic_ns();
        let r = CompliantReference {
            // stamped with the servo cycle it answers (lockstep counts ages in cycles)
            header: bus::Header::new(state.header.sequence, now_ns, out.valid),
            x: vec8_of(&out.reference.x.dual_quat()),
            dx: vec8_of(&out.reference.dx),
            ddx: vec8_of(&out.reference.ddx),
            valid_for_ns: horizon_ns,
            goal: vec8_of(&out.desired.x.dual_quat()),
            wrench_sequence: last_seq.unwrap_or(0),
        };
        if r.all_finite() {
            let _ = references.publish(&r);
        }
        let _ = reference_ready.notify();
        let counts = *core.pipeline().invalid_counts();
        let c = out.compensated.map_or([0.0; 6], |c| c.vec6());
        let w = WrenchState {
            header: bus::Header::new(state.header.sequence, now_ns, out.compensated.is_some()),
            raw: out.raw,
            compensated: c,
            removed: out.compensated.map_or([0.0; 6], |c| c.removed),
            invalid_samples: counts.total(),
            last_error: out.last_error.map_or(0, wrench_error_code),
            not_finite_samples: u32::try_from(counts.not_finite).unwrap_or(u32::MAX),
        };
        let _ = wrenches.publish(&w);
        let e = AdmittanceEnergy {
            header: bus::Header::new(state.header.sequence, now_ns, true),
            energy: out.energy,
            port_power: out.port_power,
            port_work: out.port_work,
            generated: out.generated,
            started_ns,
        };
        if e.all_finite() {
            let _ = energies.publish(&e);
        }
        let stats = match &mut lp {
            Some(lp) => {
                lp.cycle_done();
                cycle_stats(&lp.stats().snapshot())
            }
            None => CycleStats::default(),
        };
        beat.send(
            if out.valid {
                Heartbeat::RUNNING
            } else {
                Heartbeat::HOLDING
            },
            stats,
            false,
        );
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// The angle (rad) of the rotation from `a` to `b`, the double cover folded (`r` and `-r`
/// are one rotation).
fn rotation_angle(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    let phi = (a.rotation().inverse() * b.rotation()).angle();
    phi.min(2.0 * core::f64::consts::PI - phi).abs()
}

/// `WrenchState.last_error`: 1 frozen sequence, 2 backwards sequence, 3 not finite, 4 beyond
/// the rated range, 5 the pose not finite.
fn wrench_error_code(e: wrench::WrenchStepError) -> u32 {
    use wrench::WrenchStepError as E;
    match e {
        E::SequenceFrozen { .. } => 1,
        E::SequenceBackwards { .. } => 2,
        E::NotFinite { .. } => 3,
        E::OutOfRange { .. } => 4,
        E::PoseNotFinite => 5,
    }
}

/// The gain set of a message, as the running law's kind (another law is refused).
fn gains_of(
    g: &AdmittanceGains,
    running: &crate::admittance::AdmittanceLaw,
) -> Result<crate::admittance::AdmittanceLaw, String> {
    use crate::admittance::AdmittanceLaw as L;
    let rot = [g.stiffness[0], g.stiffness[1], g.stiffness[2]];
    let trans = [g.stiffness[3], g.stiffness[4], g.stiffness[5]];
    let law = match (g.law, running) {
        (AdmittanceGains::ACLOG, L::Aclog { .. }) => L::Aclog {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        (AdmittanceGains::ACLOG_ONLY, L::AclogOnly { .. }) => L::AclogOnly {
            inertia: g.inertia,
            damping: g.damping,
            stiffness: g.stiffness,
        },
        (AdmittanceGains::ACIM, L::Acim { .. }) => L::Acim {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        (k, _) => {
            return Err(format!(
                "law {k} is not the running law ({running:?}); the law is not switched while running"
            ));
        }
    };
    Ok(law)
}

/// The supervisor process: the safety policy of [`crate::supervisor`] over the cell's topics
/// (`docs/safety.md`).
pub fn run_supervisor(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    use crate::supervisor::Watched;
    let chain = load_chain(config_path, config)?;
    let sup = &config.supervisor;
    let n = chain.dof();
    if !sup.joint_torque.is_empty() && sup.joint_torque.len() != n {
        return Err(RuntimeError(format!(
            "{config_path}: supervisor.joint_torque has {} values; {} has {n} joints",
            sup.joint_torque.len(),
            chain.name()
        )));
    }
    let limits = crate::supervisor::Limits {
        joint_position: chain
            .active_limits()
            .map(|l| {
                (
                    l.position_min + sup.joint_margin,
                    l.position_max - sup.joint_margin,
                )
            })
            .collect(),
        joint_speed: vec![sup.joint_speed; n],
        joint_torque: sup.joint_torque.clone(),
        workspace: [
            (sup.workspace[0], sup.workspace[1]),
            (sup.workspace[2], sup.workspace[3]),
            (sup.workspace[4], sup.workspace[5]),
        ],
        cartesian_speed: (sup.linear_speed, sup.angular_speed),
        deviation: (sup.deviation, sup.deviation_angle),
        force: sup.force,
        moment: sup.moment,
        wrench_rate: (sup.force_rate, sup.moment_rate),
        passivity: (sup.passivity_window_s, sup.passivity_threshold_j),
    };
    let deadline = config.supervisor.heartbeat_deadline_s;
    let mut required = vec![
        (crate::supervisor::Process::Servo, deadline),
        (crate::supervisor::Process::Admittance, deadline),
    ];
    if config.cell.simulated {
        required.push((crate::supervisor::Process::Sim, deadline));
    }
    let mut core = SupervisorCore::new(&required)
        .with_limits(limits)
        .with_reactions(sup.reactions);
    let cell = tri!(
        Cell::open(&config.cell.name, Process::Supervisor),
        "supervisor"
    );
    let mut beats = tri!(cell.subscriber::<Heartbeat>(), "supervisor");
    let mut states = tri!(cell.subscriber::<RobotState>(), "supervisor");
    let mut references = tri!(cell.subscriber::<CompliantReference>(), "supervisor");
    let mut wrenches = tri!(cell.subscriber::<WrenchState>(), "supervisor");
    let mut raw = tri!(cell.subscriber::<FtSample>(), "supervisor");
    let mut energies = tri!(cell.subscriber::<AdmittanceEnergy>(), "supervisor");
    let mut operator = tri!(cell.subscriber::<OperatorCommand>(), "supervisor");
    let mut commands = tri!(cell.publisher::<SupervisorCommand>(), "supervisor");
    let mut status = tri!(cell.publisher::<CellStatus>(), "supervisor");
    let mut beat = Beat::new(&cell, Process::Supervisor)?;
    let period_ns = (1e9 / config.supervisor.rate_hz).round() as u64;
    let servo_period = 1.0 / config.servo.rate_hz;
    let topic_deadline = sup.topic_deadline_s;
    let mut lp = tri!(rt::PeriodicLoop::new(period_ns), "supervisor");
    let origin = std::time::Instant::now();
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    let mut last_text = String::new();
    let mut prev_state: Option<(u64, UnitDualQuat)> = None;
    let mut prev_wrench: Option<(u64, [f64; 6])> = None;
    let mut refused_before: Option<(u64, u32)> = None;
    let mut last_raw: Option<u64> = None;
    // the newest timestamp of each watched topic, once it has spoken
    let mut seen_ns: [Option<u64>; 5] = [None; 5];
    while !stop.load(Ordering::Relaxed) {
        lp.wait();
        let t = origin.elapsed().as_secs_f64();
        let now_ns = bus::monotonic_ns();
        let _ = beats.for_each(|h| {
            let p = crate::supervisor::Process::from_u32(h.process);
            if let Some(p) = p
                && h.state != Heartbeat::STOPPING
            {
                core.heartbeat(p, t);
            }
        });
        let _ = operator.for_each(|c| match c.command {
            OperatorCommand::HOLD => core.operator_hold(true),
            OperatorCommand::RESUME => core.operator_hold(false),
            OperatorCommand::RESET => core.reset(),
            _ => {}
        });
        // the robot's state: limits, then the end-effector's speed against the last cycle's
        let mut finite = true;
        let mut newest_state = None;
        let _ = states.for_each(|s| {
            finite &= s.all_finite();
            newest_state = Some(*s);
        });
        if !finite {
            core.not_finite(Watched::State as u32);
        } else if let Some(s) = newest_state
            && s.n as usize == n
        {
            seen_ns[0] = Some(s.header.timestamp_ns);
            if s.mode != RobotState::STARTING {
                let x = UnitDualQuat::new_unchecked(pose_of(&s.pose));
                let p = x.translation();
                core.check_state(&s.q[..n], &s.qd[..n], &s.tau[..n], &[p[0], p[1], p[2]]);
                if let Some((k0, x0)) = prev_state
                    && s.header.sequence > k0
                {
                    let dt = (s.header.sequence - k0) as f64 * servo_period;
                    let v = (p - x0.translation()).norm() / dt;
                    let w = rotation_angle(&x0, &x) / dt;
                    core.check_cartesian_speed(v, w);
                }
                prev_state = Some((s.header.sequence, x));
            }
        }
        // the reference: finite, and how far the admittance has bent x_d
        let mut finite = true;
        let mut newest_ref = None;
        let _ = references.for_each(|r| {
            finite &= r.all_finite();
            newest_ref = Some(*r);
        });
        if !finite {
            core.not_finite(Watched::Reference as u32);
        } else if let Some(r) = newest_ref {
            seen_ns[1] = Some(r.header.timestamp_ns);
            if r.header.is_valid() {
                let x_c = UnitDualQuat::new_unchecked(pose_of(&r.x));
                let x_d = UnitDualQuat::new_unchecked(pose_of(&r.goal));
                core.check_deviation(
                    (x_c.translation() - x_d.translation()).norm(),
                    rotation_angle(&x_c, &x_d),
                );
            }
        }
        // the wrench: magnitude, rate against the last cycle's, samples the pipeline refused
        let mut finite = true;
        let mut newest_wrench = None;
        let _ = wrenches.for_each(|s| {
            finite &= s.all_finite();
            newest_wrench = Some(*s);
        });
        if !finite {
            core.not_finite(Watched::Wrench as u32);
        } else if let Some(w) = newest_wrench {
            seen_ns[2] = Some(w.header.timestamp_ns);
            // refused samples since the last cycle; a non-finite one is a broken sensor
            let (delta, nan) = refused_before.map_or((0, 0), |(b, nb)| {
                (
                    w.invalid_samples.saturating_sub(b),
                    w.not_finite_samples.saturating_sub(nb),
                )
            });
            if nan > 0 {
                core.not_finite(Watched::RawWrench as u32);
            }
            core.refused_samples(delta);
            refused_before = Some((w.invalid_samples, w.not_finite_samples));
            if w.header.is_valid() {
                core.check_wrench(&w.compensated);
                if let Some((k0, w0)) = prev_wrench
                    && w.header.sequence > k0
                {
                    let dt = (w.header.sequence - k0) as f64 * servo_period;
                    core.check_wrench_rate(&w0, &w.compensated, dt);
                }
                prev_wrench = Some((w.header.sequence, w.compensated));
            }
        }
        // the raw samples: finite, and whether the sensor's sequence skipped
        // (a full buffer may have overflowed: the gap to the previous cycle's last sample is then
        // the supervisor's own loss, not the sensor's, and is not counted)
        let mut finite = true;
        let mut missing = 0;
        let mut boundary = 0;
        let mut batch = 0usize;
        let previous = last_raw;
        let _ = raw.for_each(|s| {
            finite &= s.all_finite();
            seen_ns[3] = Some(s.header.timestamp_ns);
            if let Some(l) = last_raw
                && s.sensor_sequence > l + 1
            {
                if batch == 0 && previous == Some(l) {
                    boundary = s.sensor_sequence - l - 1;
                } else {
                    missing += s.sensor_sequence - l - 1;
                }
            }
            batch += 1;
            last_raw = Some(s.sensor_sequence);
        });
        if batch < <FtSample as bus::Topic>::SETTINGS.buffer {
            missing += boundary;
        }
        if !finite {
            core.not_finite(Watched::RawWrench as u32);
        }
        core.sequence_gap(Watched::RawWrench, missing);
        // the passivity monitor
        let mut newest_energy = None;
        let _ = energies.for_each(|e| newest_energy = Some(*e));
        if let Some(e) = newest_energy {
            seen_ns[4] = Some(e.header.timestamp_ns);
            core.check_energy(t, e.generated, e.started_ns);
        }
        // freshness of every topic that has spoken
        for (k, ts) in seen_ns.iter().enumerate() {
            if let (Some(ts), Some(topic)) = (ts, Watched::from_u32(k as u32)) {
                let age = now_ns.saturating_sub(*ts) as f64 * 1e-9;
                core.check_fresh(topic, age, topic_deadline);
            }
        }
        let verdict = core.verdict(t);
        let mut cmd = SupervisorCommand {
            command: match verdict {
                Verdict::Run | Verdict::Warn(_) => SupervisorCommand::RUN,
                Verdict::Hold(_) => SupervisorCommand::HOLD,
                Verdict::Stop(_) => SupervisorCommand::STOP,
            },
            ..SupervisorCommand::default()
        };
        let _ = commands.publish_stamped(&mut cmd, true);
        let mut st = CellStatus {
            state: match verdict {
                Verdict::Run | Verdict::Warn(_) => CellStatus::RUNNING,
                Verdict::Hold(_) => CellStatus::HOLDING,
                Verdict::Stop(_) => CellStatus::STOPPED,
            },
            cause: verdict.cause().map_or(0, HoldReason::code),
            alive: core.alive_mask(t),
            ..CellStatus::default()
        };
        if let Some((limit, value)) = verdict.cause().and_then(HoldReason::limit_value) {
            st.limit = limit;
            st.value = value;
        }
        let text = match verdict {
            Verdict::Run => "running".to_string(),
            Verdict::Warn(r) => format!("running; warning: {}", r.text()),
            Verdict::Hold(r) => holding_text(r),
            Verdict::Stop(r) => format!("stopped until reset: {}", r.text()),
        };
        st.set_text(&text);
        if text != last_text {
            match verdict {
                Verdict::Run => tracing::info!("supervisor: {text}"),
                Verdict::Warn(_) | Verdict::Hold(_) => tracing::warn!("supervisor: {text}"),
                Verdict::Stop(_) => tracing::error!("supervisor: {text}"),
            }
            last_text = text;
        }
        let _ = status.publish_stamped(&mut st, true);
        lp.cycle_done();
        beat.send(
            Heartbeat::RUNNING,
            cycle_stats(&lp.stats().snapshot()),
            false,
        );
    }
    // leaving: tell the servo to hold before going
    let mut cmd = SupervisorCommand {
        command: SupervisorCommand::HOLD,
        ..SupervisorCommand::default()
    };
    let _ = commands.publish_stamped(&mut cmd, true);
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

fn holding_text(r: HoldReason) -> String {
    format!("holding: {}", r.text())
}
