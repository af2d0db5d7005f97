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

use ::sim::{Environment, FtSensorParams};
use bus::{
    AdmittanceEnergy, AdmittanceGains, Cell, CellStatus, CompliantReference, CycleStats, FtSample,
    Goal, Heartbeat, JointCommand, JointMeasurement, OperatorCommand, Process, RobotState,
    SimFault, SimPush, SupervisorCommand, WrenchState,
};
use control::admittance::PoseTrajectory;
use dq::{DualQuat, PureDualQuat, UnitDualQuat, Vec3, Vec8};
use model::{Robot, SerialChain};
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

mod admittance;
mod servo;
mod shell;
mod sim;
mod supervisor;

pub use admittance::run_admittance;
pub use servo::run_servo;
pub use sim::run_sim;
pub use supervisor::run_supervisor;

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

/// The angle (rad) of the rotation from `a` to `b`, the double cover folded (`r` and `-r`
/// are one rotation).
fn rotation_angle(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    let phi = (a.rotation().inverse() * b.rotation()).angle();
    phi.min(2.0 * core::f64::consts::PI - phi).abs()
}
