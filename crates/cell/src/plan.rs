//! The resolved plan: the configuration as written (`config/cell.toml`, [`crate::config`]) with
//! the command line's overrides applied, validated once, and turned into what the processes run
//! on, before anything starts.
//!
//! Resolving loads the robot chain, loads and validates the wrench pipeline's file, parses every
//! address, turns the links into enums that carry their own data, and sizes the supervisor's
//! limits to the chain. A process receives a [`Plan`] and never sees an optional section or
//! re-parses a string. Errors name the file, the line and the key ([`PlanError`]).

use std::net::SocketAddr;

use dq::{UnitDualQuat, Vec3};
use model::{Robot, SerialChain};
use sim::FtSensorParams;
use wrench::{WrenchConfig, WrenchParams};

use crate::admittance::AdmittanceLaw;
use crate::config::{CellConfig, ConfigError, Link, SensorLink};
use crate::goal::GoalLimits;
use crate::servo::InnerLoop;
use crate::supervisor::{Limits, Process, Reactions};
use crate::trigger::Trigger;

/// The Zenoh gateway's plan (`[gateway]`): the `gateway` crate's, which runs on it.
pub use gateway::GatewayPlan;

/// What the command line changes in the configuration as written; applied before it is
/// validated, so that the result is checked as a whole.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Overrides {
    /// `--lockstep`: lockstep with the simulator (implies `sim`).
    pub lockstep: bool,
    /// `--sim`: against the simulator over shared memory, whatever the links say.
    pub sim: bool,
    /// `--cell NAME`: the cell's name.
    pub cell: Option<String>,
}

/// Why a plan could not be made.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanError {
    /// The configuration file is refused: its file, line and key are in the error.
    Config(ConfigError),
    /// A command-line override cannot apply to this configuration (the flag, and why).
    Override {
        /// The flag, as typed (`--sim`, `--cell`).
        flag: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The robot description named by `cell.robot` cannot be used.
    Robot {
        /// The description's file.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// The wrench pipeline's file named by `admittance.wrench` cannot be used.
    Wrench {
        /// The wrench file.
        file: String,
        /// What is wrong.
        reason: String,
    },
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::Config(e) => write!(f, "{e}"),
            PlanError::Override { flag: _, reason } => f.write_str(reason),
            PlanError::Robot { file: _, reason } => f.write_str(reason),
            PlanError::Wrench { file, reason } => write!(f, "{file}: {reason}"),
        }
    }
}

impl std::error::Error for PlanError {}

impl From<ConfigError> for PlanError {
    fn from(e: ConfigError) -> PlanError {
        PlanError::Config(e)
    }
}

/// The servo's side of FRI, resolved (`[fri]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FriPlan {
    /// The address the servo binds.
    pub local: SocketAddr,
    /// The cabinet's address and port: datagrams from anywhere else are dropped.
    pub cabinet: SocketAddr,
    /// A measurement later than this many cycles counts late.
    pub late_factor: f64,
    /// After a drop to MON, command mode is asked for again after this long PERFECT (s).
    pub rearm_after_s: f64,
}

/// How the servo reaches the robot, with what each way needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobotLinkPlan {
    /// KUKA FRI over UDP: the cabinet paces the servo.
    Fri(FriPlan),
    /// The simulator's shared-memory topics, the servo's own periodic loop pacing.
    Shm,
    /// The simulator's shared-memory topics in lockstep: the simulator's events pace every
    /// loop (deterministic; for tests).
    Lockstep,
}

impl RobotLinkPlan {
    /// Whether every loop runs on the simulator's clock.
    #[must_use]
    pub fn is_lockstep(&self) -> bool {
        matches!(self, RobotLinkPlan::Lockstep)
    }
}

/// The Net F/T box's RDT stream, resolved (`[netft]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NetftPlan {
    /// The address the driver binds.
    pub local: SocketAddr,
    /// The box's address and RDT port.
    pub sensor: SocketAddr,
    /// The box's counts per N and per N m.
    pub calibration: netft::Calibration,
    /// The records per second the simulator serves.
    pub rate_hz: f64,
    /// Ask the box for its software bias when the driver starts.
    pub bias_at_start: bool,
}

/// Where the wrist wrench comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorPlan {
    /// The Net F/T box's RDT stream (the real box or the simulator serving it).
    Netft(NetftPlan),
    /// The `FtSample` topic, published by the simulator.
    Shm,
}

/// The simulated robot and its sensor (`[sim]`), resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct SimPlan {
    /// The initial joints (rad), one per joint of the chain.
    pub q0: Vec<f64>,
    /// The position servo's first-order lag (s).
    pub lag_s: f64,
    /// The wrist sensor's model.
    pub sensor: FtSensorParams,
    /// The noise seed (also the soak's random pushes).
    pub seed: u64,
}

/// The servo's plan.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoPlan {
    /// Its rate (Hz).
    pub rate_hz: f64,
    /// Its period (ns).
    pub period_ns: u64,
    /// The joint filter's `alpha` (5.3).
    pub filter_alpha: f64,
    /// The hold's deceleration (rad/s^2).
    pub hold_deceleration: f64,
    /// A hold brings the arm to rest within this time (s).
    pub hold_time_s: f64,
    /// How old the supervisor's last `run` may be (ns).
    pub supervisor_timeout_ns: u64,
    /// The inner loop.
    pub inner: InnerLoop,
    /// The loop's real-time settings.
    pub rt: rt::LoopConfig,
    /// Servo cycles per admittance cycle (at least 1).
    pub admittance_ratio: u64,
    /// What starts an admittance cycle: in lockstep the servo asks the same rule as the
    /// admittance which cycles those are ([`crate::trigger::lockstep_cycle`]).
    pub admittance_trigger: Trigger,
}

/// The admittance's plan.
#[derive(Clone, Debug, PartialEq)]
pub struct AdmittancePlan {
    /// Its rate (Hz).
    pub rate_hz: f64,
    /// Its period (ns).
    pub period_ns: u64,
    /// How long a published reference stays valid (ns).
    pub reference_horizon_ns: u64,
    /// How old the newest valid wrench may be (s).
    pub wrench_timeout_s: f64,
    /// The wrench pipeline's file as written (its clock set to the sensor's rate).
    pub wrench_config: WrenchConfig,
    /// The wrench pipeline's validated parameters.
    pub wrench: WrenchParams,
    /// Tare before the first motion.
    pub tare_at_start: bool,
    /// The law and its gains.
    pub law: AdmittanceLaw,
    /// The loop's real-time settings (also the Net F/T thread's).
    pub rt: rt::LoopConfig,
    /// What a goal may ask for (the supervisor's workspace and speeds).
    pub goal_limits: GoalLimits,
    /// The range of a gain set taken while running (`[supervisor.gain_bounds]`).
    pub gain_bounds: control::admittance::GainBounds,
    /// Servo cycles per admittance cycle (at least 1).
    pub servo_ratio: u64,
    /// What starts a cycle (`admittance.trigger`); with the sensor, `period_ns` is its samples
    /// per cycle times the sensor's period.
    pub trigger: Trigger,
}

/// The supervisor's plan.
#[derive(Clone, Debug, PartialEq)]
pub struct SupervisorPlan {
    /// Its rate (Hz).
    pub rate_hz: f64,
    /// Its period (ns).
    pub period_ns: u64,
    /// The limits, sized to the chain.
    pub limits: Limits,
    /// The reaction to each kind of breach.
    pub reactions: Reactions,
    /// The processes the cell needs, each with its heartbeat deadline (s).
    pub required: Vec<(Process, f64)>,
    /// How old a watched topic's newest sample may be (s).
    pub topic_deadline_s: f64,
    /// The servo's period (s): the robot state's and the wrench's sequences count servo cycles.
    pub servo_period_s: f64,
    /// The largest stored-energy jump of an announced gain change taken off the passivity
    /// account (J, `supervisor.gain_change_energy_j`).
    pub gain_change_energy_j: f64,
}

/// The cell, resolved: what every process runs on.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The configuration file it came from (for messages and for the children of `up`).
    pub file: String,
    /// The cell's name (topics under `dqcell/<name>/`).
    pub name: String,
    /// The log filter of `cell.log`.
    pub log: Option<String>,
    /// The robot: a serial arm.
    pub chain: SerialChain,
    /// How the servo reaches it.
    pub robot: RobotLinkPlan,
    /// Where the wrench comes from.
    pub sensor: SensorPlan,
    /// The simulated robot, when the simulator is this cell's robot (`cell.simulated`).
    pub sim: Option<SimPlan>,
    /// The servo.
    pub servo: ServoPlan,
    /// The admittance.
    pub admittance: AdmittancePlan,
    /// The supervisor.
    pub supervisor: SupervisorPlan,
    /// The Zenoh gateway (off unless `[gateway] enabled`).
    pub gateway: GatewayPlan,
}

fn period_ns(rate_hz: f64) -> u64 {
    (1e9 / rate_hz).round() as u64
}

impl Plan {
    /// Reads `path`, applies `overrides`, validates and resolves it.
    pub fn load(path: &str, overrides: &Overrides) -> Result<Plan, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.to_string(),
            line: 0,
            reason: format!("cannot read it: {e}"),
        })?;
        Plan::from_text(path, &text, overrides)
    }

    /// [`Plan::load`] of `text`, read from `file`.
    pub fn from_text(file: &str, text: &str, overrides: &Overrides) -> Result<Plan, PlanError> {
        let mut config = CellConfig::parse_as_written(file, text)?;
        apply(&mut config, file, overrides)?;
        config.validate(file, text)?;
        Plan::resolve(file, text, &config)
    }

    fn resolve(file: &str, text: &str, c: &CellConfig) -> Result<Plan, PlanError> {
        let chain = load_chain(file, c)?;
        let n = chain.dof();
        let fail = |table: &str, key: &str, reason: String| {
            PlanError::Config(ConfigError::at(file, text, table, key, reason))
        };
        // the links, with their data (the addresses were checked by the validation)
        let robot = match (c.cell.link, c.cell.lockstep, &c.fri) {
            (Link::Fri, _, Some(f)) => {
                let (local, cabinet) = c.fri_addresses().map_err(|r| fail("fri", "local", r))?;
                if n != fri::JOINTS {
                    return Err(PlanError::Robot {
                        file: CellConfig::resolve(file, &c.cell.robot),
                        reason: format!(
                            "FRI drives a {}-joint LWR4+; {} has {n} joints",
                            fri::JOINTS,
                            chain.name()
                        ),
                    });
                }
                RobotLinkPlan::Fri(FriPlan {
                    local,
                    cabinet,
                    late_factor: f.late_factor,
                    rearm_after_s: f.rearm_after_s,
                })
            }
            (Link::Fri, _, None) => {
                return Err(fail("cell", "link", "\"fri\" needs a [fri] table".into()));
            }
            (Link::Shm, true, _) => RobotLinkPlan::Lockstep,
            (Link::Shm, false, _) => RobotLinkPlan::Shm,
        };
        let sensor = match (c.cell.sensor, &c.netft) {
            (SensorLink::Netft, Some(nf)) => {
                let (local, sensor) = c.netft_addresses().map_err(|r| fail("netft", "local", r))?;
                let calibration =
                    netft::Calibration::new(nf.counts_per_force, nf.counts_per_torque)
                        .map_err(|e| fail("netft", "counts_per_force", format!("{e:?}")))?;
                SensorPlan::Netft(NetftPlan {
                    local,
                    sensor,
                    calibration,
                    rate_hz: nf.rate_hz,
                    bias_at_start: nf.bias_at_start,
                })
            }
            (SensorLink::Netft, None) => {
                return Err(fail(
                    "cell",
                    "sensor",
                    "\"netft\" needs a [netft] table".into(),
                ));
            }
            (SensorLink::Shm, _) => SensorPlan::Shm,
        };
        let sim = match (&c.sim, c.cell.simulated) {
            (Some(s), true) => {
                if s.q0.len() != n {
                    return Err(fail(
                        "sim",
                        "q0",
                        format!("{} values; {} has {n} joints", s.q0.len(), chain.name()),
                    ));
                }
                Some(SimPlan {
                    q0: s.q0.clone(),
                    lag_s: s.lag_s,
                    sensor: FtSensorParams {
                        sensor_in_flange: UnitDualQuat::IDENTITY,
                        tool_mass: s.tool_mass,
                        tool_com: Vec3::new(s.tool_com[0], s.tool_com[1], s.tool_com[2]),
                        bias: s.bias,
                        noise_std: s.noise_std,
                        resolution: s.resolution,
                        seed: s.seed,
                    },
                    seed: s.seed,
                })
            }
            _ => None,
        };
        // the wrench pipeline: its clock is the sensor's rate (the RDT stream's, or one sample
        // per servo period from the simulator's topic)
        let wrench_file = CellConfig::resolve(file, &c.admittance.wrench);
        let wrench_text = std::fs::read_to_string(&wrench_file).map_err(|e| PlanError::Wrench {
            file: wrench_file.clone(),
            reason: e.to_string(),
        })?;
        let mut wrench_config: WrenchConfig =
            toml::from_str(&wrench_text).map_err(|e| PlanError::Wrench {
                file: wrench_file.clone(),
                reason: e.message().to_string(),
            })?;
        wrench_config.sample_rate_hz = match &sensor {
            SensorPlan::Netft(nf) => nf.rate_hz,
            SensorPlan::Shm => c.servo.rate_hz,
        };
        let wrench = WrenchParams::try_new(&wrench_config).map_err(|e| PlanError::Wrench {
            file: wrench_file.clone(),
            reason: e.to_string(),
        })?;
        let sup = &c.supervisor;
        if !sup.joint_torque.is_empty() && sup.joint_torque.len() != n {
            return Err(fail(
                "supervisor",
                "joint_torque",
                format!(
                    "{} values; {} has {n} joints",
                    sup.joint_torque.len(),
                    chain.name()
                ),
            ));
        }
        let limits = Limits {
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
        let deadline = sup.heartbeat_deadline_s;
        let mut required = vec![(Process::Servo, deadline), (Process::Admittance, deadline)];
        if c.cell.simulated {
            required.push((Process::Sim, deadline));
        }
        let ratio = (c.servo.rate_hz / c.admittance.rate_hz).round().max(1.0) as u64;
        // the sensor's rate is the wrench pipeline's clock
        let sensor_hz = wrench_config.sample_rate_hz;
        let trigger = Trigger::resolve(c.admittance.trigger, sensor_hz, c.admittance.rate_hz);
        // the ROS 2 view (when on) describes the chain loaded here, its wrench in the control
        // frame of the wrench file
        let gateway = GatewayPlan::resolve(
            file,
            text,
            c,
            &c.cell.name,
            cellconfig::commands::chain_reach(chain.params()),
        )?
        .with_robot(
            &CellConfig::resolve(file, &c.cell.robot),
            &chain,
            wrench_config.control_in_flange,
        );
        Ok(Plan {
            file: file.to_string(),
            name: c.cell.name.clone(),
            log: c.cell.log.clone(),
            robot,
            sensor,
            sim,
            servo: ServoPlan {
                rate_hz: c.servo.rate_hz,
                period_ns: period_ns(c.servo.rate_hz),
                filter_alpha: c.servo.filter_alpha,
                hold_deceleration: c.servo.hold_deceleration,
                hold_time_s: c.servo.hold_time_s,
                supervisor_timeout_ns: (c.servo.supervisor_timeout_s * 1e9) as u64,
                inner: c.servo.inner.clone(),
                rt: c.servo.rt.loop_config(c.servo.rate_hz),
                admittance_ratio: ratio,
                admittance_trigger: trigger,
            },
            admittance: AdmittancePlan {
                rate_hz: c.admittance.rate_hz,
                period_ns: trigger.period_ns(period_ns(c.admittance.rate_hz), sensor_hz),
                reference_horizon_ns: (c.admittance.reference_horizon_s * 1e9).round() as u64,
                wrench_timeout_s: c.admittance.wrench_timeout_s,
                wrench_config,
                wrench,
                tare_at_start: c.admittance.tare_at_start,
                law: c.admittance.law.clone(),
                rt: c.admittance.rt.loop_config(c.admittance.rate_hz),
                goal_limits: sup.goal_limits(),
                gain_bounds: sup.gain_bounds,
                servo_ratio: ratio,
                trigger,
            },
            supervisor: SupervisorPlan {
                rate_hz: sup.rate_hz,
                period_ns: period_ns(sup.rate_hz),
                limits,
                reactions: sup.reactions,
                required,
                topic_deadline_s: sup.topic_deadline_s,
                servo_period_s: 1.0 / c.servo.rate_hz,
                gain_change_energy_j: sup.gain_change_energy_j,
            },
            gateway,
            chain,
        })
    }

    /// Whether the simulator is this cell's robot and sensor.
    #[must_use]
    pub fn simulated(&self) -> bool {
        self.sim.is_some()
    }
}

/// The command line's overrides, applied to the configuration as written.
fn apply(c: &mut CellConfig, file: &str, o: &Overrides) -> Result<(), PlanError> {
    if o.lockstep {
        c.cell.lockstep = true;
    }
    if o.sim || o.lockstep {
        if c.sim.is_none() {
            return Err(PlanError::Override {
                flag: "--sim",
                reason: format!("--sim: {file} has no [sim] table to simulate the robot with"),
            });
        }
        c.cell.simulated = true;
        c.cell.link = Link::Shm;
        c.cell.sensor = SensorLink::Shm;
    }
    if let Some(name) = &o.cell {
        if bus::validate_cell_name(name).is_err() {
            return Err(PlanError::Override {
                flag: "--cell",
                reason: format!("--cell \"{name}\": 1 to 32 characters of a-z, 0-9, _ and -"),
            });
        }
        c.cell.name = name.clone();
    }
    Ok(())
}

/// The robot of the configuration, a serial arm.
fn load_chain(file: &str, config: &CellConfig) -> Result<SerialChain, PlanError> {
    struct Fs;
    impl model::DescriptionSource for Fs {
        fn read(&mut self, path: &str) -> Result<String, String> {
            std::fs::read_to_string(path).map_err(|e| e.to_string())
        }
    }
    let robot = CellConfig::resolve(file, &config.cell.robot);
    let desc = model::description::load(&mut Fs, &robot).map_err(|e| PlanError::Robot {
        file: robot.clone(),
        reason: format!("robot: {e}"),
    })?;
    match desc.robot {
        Robot::Serial(c) => Ok(c),
        Robot::BimanualMobile(_) => Err(PlanError::Robot {
            reason: format!("{robot}: a cell drives one serial arm; this is a two-arm robot"),
            file: robot,
        }),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn the_gateway_plan_carries_the_cells_chain_for_the_ros_view_when_it_is_on() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        let shipped = std::fs::read_to_string(path).unwrap();
        // as shipped, the view is off: no robot is carried
        let p = Plan::from_text(path, &shipped, &Overrides::default()).unwrap();
        assert_eq!(p.gateway.ros, None);
        let text = shipped.replace(
            "[gateway.ros]\n# The ROS 2 view (rmw_zenoh's keys, CDR payloads), off by default; \
             \"jazzy\" or \"humble\", and\n# the ROS_DOMAIN_ID (0 to 232) of the ROS 2 \
             machines.\nenabled = false",
            "[gateway.ros]\nenabled = true",
        );
        assert_ne!(text, shipped, "the [gateway.ros] table was found");
        let p = Plan::from_text(path, &text, &Overrides::default()).unwrap();
        let ros = p.gateway.ros.as_ref().expect("the view is on");
        let robot = ros.robot.as_ref().expect("the chain is carried");
        assert_eq!(robot.chain.params(), p.chain.params());
        assert!(robot.source.ends_with("lwr4plus.toml"), "{}", robot.source);
        assert_eq!(
            robot.control_in_flange,
            p.admittance.wrench_config.control_in_flange
        );
        // and the view builds from it, on the cell's name
        let view = ros.view(&p.name).unwrap();
        assert_eq!(view.namespace(), "/lwr");
        assert_eq!(view.joint_names().len(), p.chain.dof());
    }
}
