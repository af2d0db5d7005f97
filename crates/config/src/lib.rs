//! The cell's configuration, `config/cell.toml`: rates, topics (the cell name), the robot
//! file, the inner loop and the admittance law with their gains, the wrench pipeline's file,
//! the supervisor's deadlines, the simulated robot, and each loop's real-time settings.
//!
//! Loaded and validated once, before anything starts: an error names the file, the line and
//! the reason, and nothing is half-applied (a loader returns a whole [`CellConfig`] or an error).
//!
//! Its own crate, below the daemon, so that a client reads the cell's configuration (`cellctl
//! goal`: the supervisor's workspace box and speeds) without linking FRI, Net F/T or sd-notify.
//! The daemon re-exports it as `cell::config` and resolves it into the plan its processes run
//! on (`cell::plan`). What the configuration names of the supervisor's policy ([`supervisor`])
//! and of the logs ([`logging`]) lives here with it, and so do the checks of a command's message
//! that every sender applies ([`commands`]).

use std::net::{IpAddr, SocketAddr};

use serde::Deserialize;

use control::admittance::AdmittanceLaw;
use control::motion::InnerLoop;

pub mod commands;
pub mod gateway;
pub mod logging;
pub mod supervisor;

/// A loop's real-time settings (`[servo.rt]`, `[admittance.rt]`): see `docs/realtime.md`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtSettings {
    /// SCHED_FIFO priority 1..=99 (none: the normal policy).
    #[serde(default)]
    pub priority: Option<u8>,
    /// The CPU to pin the loop's thread to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// `mlockall` the process.
    #[serde(default)]
    pub lock_memory: bool,
    /// `"required"` refuses to start when a setting cannot be applied; `"best_effort"`
    /// downgrades with a warning (the default: a development machine rarely permits them).
    #[serde(default = "best_effort")]
    pub policy: RtPolicy,
}

/// [`RtSettings::policy`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RtPolicy {
    /// Refuse.
    Required,
    /// Downgrade.
    #[default]
    BestEffort,
}

fn best_effort() -> RtPolicy {
    RtPolicy::BestEffort
}

impl RtSettings {
    /// The `rt` crate's loop configuration at `rate_hz`.
    #[must_use]
    pub fn loop_config(&self, rate_hz: f64) -> rt::LoopConfig {
        rt::LoopConfig {
            period_ns: (1e9 / rate_hz).round() as u64,
            priority: self.priority,
            cpu: self.cpu,
            lock_memory: self.lock_memory,
            policy: match self.policy {
                RtPolicy::Required => rt::Strictness::Required,
                RtPolicy::BestEffort => rt::Strictness::BestEffort,
            },
        }
    }
}

/// How the servo reaches the robot (`cell.link`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Link {
    /// KUKA FRI over UDP ([`FriSection`]): the LWR4+'s controller cabinet, or the simulator's
    /// cabinet on the same wire protocol (`cell.simulated`).
    Fri,
    /// The cell's shared-memory topics (`JointMeasurement` / `JointCommand`): the simulator
    /// only. `"sim"` is its earlier name.
    #[serde(alias = "sim")]
    Shm,
}

/// Where the wrist wrench comes from (`cell.sensor`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorLink {
    /// The ATI Net F/T box's RDT stream over UDP ([`NetFtSection`]): the real box, or the
    /// simulator serving the simulated sensor the same way.
    Netft,
    /// The `FtSample` topic, published by the simulator itself.
    Shm,
}

/// `[cell]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    /// The cell's name: every topic is under `dqcell/<name>/` (two cells can share a host).
    pub name: String,
    /// The robot description (relative to the configuration file's folder, or absolute).
    pub robot: String,
    /// How the servo reaches the robot: `"fri"` or `"shm"` (`"sim"`, the earlier name).
    #[serde(default = "default_link")]
    pub link: Link,
    /// Where the wrist wrench comes from: `"netft"` or `"shm"`.
    #[serde(default = "default_sensor")]
    pub sensor: SensorLink,
    /// True: the simulator process is the robot and the sensor of this cell (it serves the
    /// FRI and RDT endpoints of `[fri]` and `[netft]`, or the shared-memory topics), and needs
    /// a `[sim]` table. A configuration for the real robot says `false`.
    #[serde(default = "default_true")]
    pub simulated: bool,
    /// Lockstep: the simulator steps once per servo command and every loop runs on the
    /// simulator's clock, as fast as it can (deterministic; for tests). Only with
    /// `link = "shm"` and `sensor = "shm"`.
    #[serde(default)]
    pub lockstep: bool,
    /// The log filter, `RUST_LOG`-style directives (`"info"`, `"cell=debug"`): used when
    /// neither `--log` nor `RUST_LOG` gives one; unset, `"info"` (see `cell::logging`).
    #[serde(default)]
    pub log: Option<String>,
}

fn default_link() -> Link {
    Link::Shm
}

fn default_sensor() -> SensorLink {
    SensorLink::Shm
}

fn default_true() -> bool {
    true
}

/// `[fri]`: the servo's side of FRI (the remote) and the cabinet it talks to. The cycle is the
/// servo's period (`servo.rate_hz` 1000, 500 or 200: FRI's 1, 2 or 5 ms).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FriSection {
    /// The address the servo binds: one interface (not 0.0.0.0), and its port.
    pub local: String,
    /// The cabinet's address and source port; datagrams from anywhere else are dropped and
    /// counted. The simulator binds it when `cell.simulated`.
    pub cabinet: String,
    /// A measurement arriving more than this many cycles after the previous one counts late.
    #[serde(default = "default_late_factor")]
    pub late_factor: f64,
    /// After a drop from CMD to MON, the servo asks for CMD again once the connection's quality
    /// has been PERFECT for this long (s).
    #[serde(default = "default_rearm")]
    pub rearm_after_s: f64,
}

fn default_late_factor() -> f64 {
    1.5
}

fn default_rearm() -> f64 {
    1.0
}

/// `[netft]`: the ATI Net F/T box's RDT stream.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetFtSection {
    /// The address the driver binds: one interface (not 0.0.0.0), and its port.
    pub local: String,
    /// The box's address and RDT port (49152 on a real box); records from anywhere else are
    /// dropped and counted. The simulator binds it when `cell.simulated`.
    pub sensor: String,
    /// The box's counts per N (its calibration page; 1000000 on a Mini45 SI-290-10 box).
    pub counts_per_force: f64,
    /// The box's counts per N m.
    pub counts_per_torque: f64,
    /// The records per second the simulator serves (the box's RDT output rate).
    #[serde(default = "default_rdt_rate")]
    pub rate_hz: f64,
    /// Ask the box for its own software bias when the driver starts (beside the pipeline's
    /// tare, which accounts for the tool's weight; off by default).
    #[serde(default)]
    pub bias_at_start: bool,
}

fn default_rdt_rate() -> f64 {
    1000.0
}

/// `[servo]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSection {
    /// The servo's rate (Hz); 1000 by default.
    #[serde(default = "default_servo_rate")]
    pub rate_hz: f64,
    /// The joint filter's `alpha` (5.3), in (0, 1]; 1 (no filtering) by default for the
    /// position-actuated arm, whose measured joints are its commanded ones.
    #[serde(default = "one")]
    pub filter_alpha: f64,
    /// The hold's deceleration (rad/s^2) in position mode.
    #[serde(default = "default_deceleration")]
    pub hold_deceleration: f64,
    /// A hold brings the arm to rest within this time (s), along its path.
    #[serde(default = "default_hold_time")]
    pub hold_time_s: f64,
    /// How old the supervisor's last `run` may be before the servo holds (s).
    #[serde(default = "default_supervisor_timeout")]
    pub supervisor_timeout_s: f64,
    /// The inner loop.
    #[serde(default = "InnerLoop::default_kinematic")]
    pub inner: InnerLoop,
    /// Real-time settings.
    #[serde(default)]
    pub rt: RtSettings,
}

fn default_servo_rate() -> f64 {
    1000.0
}
fn one() -> f64 {
    1.0
}
fn default_deceleration() -> f64 {
    2.0
}
fn default_hold_time() -> f64 {
    0.2
}
fn default_supervisor_timeout() -> f64 {
    0.2
}

/// `[admittance]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdmittanceSection {
    /// The admittance's rate (Hz); 500 by default.
    #[serde(default = "default_admittance_rate")]
    pub rate_hz: f64,
    /// How long a published reference stays valid (s): the servo holds when the newest is
    /// older.
    #[serde(default = "default_horizon")]
    pub reference_horizon_s: f64,
    /// How old the newest valid wrench may be (s) before the reference is marked invalid.
    #[serde(default = "default_wrench_timeout")]
    pub wrench_timeout_s: f64,
    /// The wrench pipeline's configuration file (`config/wrench/`).
    pub wrench: String,
    /// Tare the sensor before the first motion.
    #[serde(default = "yes")]
    pub tare_at_start: bool,
    /// The law and its parameters.
    #[serde(default = "AdmittanceLaw::default_aclog")]
    pub law: AdmittanceLaw,
    /// What starts an admittance cycle: an F/T sample's arrival (`"sensor"`, the default) or
    /// the admittance's own clock (`"timer"`).
    #[serde(default)]
    pub trigger: AdmittanceTrigger,
    /// Real-time settings.
    #[serde(default)]
    pub rt: RtSettings,
}

/// What starts an admittance cycle (`admittance.trigger`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdmittanceTrigger {
    /// The arrival of an F/T sample (the `ft` event of whoever publishes `FtSample`: the Net F/T
    /// driver's thread or the simulator), at most one cycle per admittance period: the first
    /// sample of each run of `d` samples of the sensor's own sequence, `d = ceil(sensor rate /
    /// rate_hz)`, so the period is `d` sensor periods; when no sample comes for a period and a
    /// half, a cycle runs without one (the heartbeat and the wrench's timeout go on as with the
    /// timer). The default: the sample is what the admittance answers, and its answer then
    /// reaches the servo's next cycle.
    #[default]
    Sensor,
    /// The admittance's own periodic loop at `rate_hz`, free of the sensor (as before issue 16).
    Timer,
}

fn default_admittance_rate() -> f64 {
    500.0
}
fn default_horizon() -> f64 {
    0.003
}
fn default_wrench_timeout() -> f64 {
    0.05
}
fn yes() -> bool {
    true
}

/// `[supervisor]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorSection {
    /// The supervisor's rate (Hz).
    #[serde(default = "default_supervisor_rate")]
    pub rate_hz: f64,
    /// A process whose last heartbeat is older than this is missing (s).
    #[serde(default = "default_heartbeat_deadline")]
    pub heartbeat_deadline_s: f64,
    /// The cell holds when a joint comes this close to its position limit (rad).
    #[serde(default = "default_joint_margin")]
    pub joint_margin: f64,
    /// ... when a measured joint speed passes this (rad/s): above the servo's own limit, so it
    /// trips only when the servo does not keep it.
    #[serde(default = "default_joint_speed")]
    pub joint_speed: f64,
    /// ... when the end-effector leaves this box, `[xmin, xmax, ymin, ymax, zmin, zmax]` in the
    /// robot's base frame (m).
    #[serde(default = "default_workspace")]
    pub workspace: [f64; 6],
    /// ... when the compensated force's norm passes this (N).
    #[serde(default = "default_force")]
    pub force: f64,
    /// ... when the compensated moment's norm passes this (N m).
    #[serde(default = "default_moment")]
    pub moment: f64,
    /// ... when a measured joint torque passes this (N m, per joint; the LWR4+'s rated
    /// torques by default; empty: not checked).
    #[serde(default = "default_joint_torque")]
    pub joint_torque: Vec<f64>,
    /// ... when the end-effector moves faster than this (m/s; a collaborative 0.25 by default).
    #[serde(default = "default_linear_speed")]
    pub linear_speed: f64,
    /// ... when it turns faster than this (rad/s).
    #[serde(default = "default_angular_speed")]
    pub angular_speed: f64,
    /// ... when x_c is farther than this from x_d (m): the admittance has given way further
    /// than the task allows.
    #[serde(default = "default_deviation")]
    pub deviation: f64,
    /// ... when x_c is turned further than this from x_d (rad).
    #[serde(default = "default_deviation_angle")]
    pub deviation_angle: f64,
    /// ... when the compensated force changes faster than this (N/s): a spike or a hit.
    #[serde(default = "default_force_rate")]
    pub force_rate: f64,
    /// ... when the compensated moment changes faster than this (N m/s).
    #[serde(default = "default_moment_rate")]
    pub moment_rate: f64,
    /// The passivity monitor's window (s) ...
    #[serde(default = "default_passivity_window")]
    pub passivity_window_s: f64,
    /// ... and the most energy the admittance may generate over it (J).
    #[serde(default = "default_passivity_threshold")]
    pub passivity_threshold_j: f64,
    /// Freshness: the newest robot state, reference, wrench state, raw F/T sample and energy
    /// account may be at most this old (s) once the topic has spoken.
    #[serde(default = "default_topic_deadline")]
    pub topic_deadline_s: f64,
    /// How the cell reacts to each kind of breach.
    #[serde(default)]
    pub reactions: crate::supervisor::Reactions,
    /// The largest change of the admittance's stored energy a gain change may make and still
    /// be taken as ordered by the passivity monitor (J): a larger jump counts as generated.
    #[serde(default = "default_gain_change_energy")]
    pub gain_change_energy_j: f64,
    /// The range of every gain a running cell takes (`cellctl gains`, `[supervisor.gain_bounds]`):
    /// a set with an entry outside is refused, the running gains kept.
    #[serde(default)]
    pub gain_bounds: control::admittance::GainBounds,
}

fn default_joint_torque() -> Vec<f64> {
    // the LWR4+'s maximum joint torques (N m)
    vec![176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0]
}
fn default_linear_speed() -> f64 {
    0.25
}
fn default_angular_speed() -> f64 {
    1.0
}
fn default_deviation() -> f64 {
    0.2
}
fn default_deviation_angle() -> f64 {
    0.5
}
fn default_force_rate() -> f64 {
    5000.0
}
fn default_moment_rate() -> f64 {
    500.0
}
fn default_passivity_window() -> f64 {
    1.0
}
fn default_passivity_threshold() -> f64 {
    0.1
}
fn default_gain_change_energy() -> f64 {
    1.0
}
fn default_topic_deadline() -> f64 {
    0.1
}

fn default_joint_margin() -> f64 {
    0.05
}
fn default_joint_speed() -> f64 {
    0.3
}
fn default_workspace() -> [f64; 6] {
    [-1.2, 1.2, -1.2, 1.2, -0.5, 1.5]
}
fn default_force() -> f64 {
    150.0
}
fn default_moment() -> f64 {
    10.0
}

fn default_supervisor_rate() -> f64 {
    100.0
}
fn default_heartbeat_deadline() -> f64 {
    0.1
}

impl SupervisorSection {
    /// What a goal may ask for under these limits: the workspace box and the end-effector
    /// speeds (the admittance shapes goals by them, `cellctl goal` refuses by them).
    #[must_use]
    pub fn goal_limits(&self) -> control::goal::GoalLimits {
        let w = &self.workspace;
        control::goal::GoalLimits {
            workspace: [(w[0], w[1]), (w[2], w[3]), (w[4], w[5])],
            linear_speed: self.linear_speed,
            angular_speed: self.angular_speed,
        }
    }
}

impl Default for SupervisorSection {
    fn default() -> Self {
        SupervisorSection {
            rate_hz: default_supervisor_rate(),
            heartbeat_deadline_s: default_heartbeat_deadline(),
            joint_margin: default_joint_margin(),
            joint_speed: default_joint_speed(),
            workspace: default_workspace(),
            force: default_force(),
            moment: default_moment(),
            joint_torque: default_joint_torque(),
            linear_speed: default_linear_speed(),
            angular_speed: default_angular_speed(),
            deviation: default_deviation(),
            deviation_angle: default_deviation_angle(),
            force_rate: default_force_rate(),
            moment_rate: default_moment_rate(),
            passivity_window_s: default_passivity_window(),
            passivity_threshold_j: default_passivity_threshold(),
            topic_deadline_s: default_topic_deadline(),
            reactions: crate::supervisor::Reactions::default(),
            gain_change_energy_j: default_gain_change_energy(),
            gain_bounds: control::admittance::GainBounds::default(),
        }
    }
}

/// `[sim]`: the simulated robot and its sensor.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// The initial joints (rad).
    pub q0: Vec<f64>,
    /// The position servo's first-order lag (s).
    #[serde(default)]
    pub lag_s: f64,
    /// The tool's mass on the sensor (kg) and its centre of mass in the sensor frame (m).
    #[serde(default)]
    pub tool_mass: f64,
    /// See `tool_mass`.
    #[serde(default)]
    pub tool_com: [f64; 3],
    /// The sensor's bias `[f; m]`.
    #[serde(default)]
    pub bias: [f64; 6],
    /// Gaussian noise per channel (standard deviation).
    #[serde(default)]
    pub noise_std: [f64; 6],
    /// Quantization step per channel (0: none).
    #[serde(default)]
    pub resolution: [f64; 6],
    /// The noise seed.
    #[serde(default)]
    pub seed: u64,
}

/// The whole configuration.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    /// `[cell]`.
    pub cell: CellSection,
    /// `[servo]`.
    pub servo: ServoSection,
    /// `[admittance]`.
    pub admittance: AdmittanceSection,
    /// `[supervisor]`.
    #[serde(default)]
    pub supervisor: SupervisorSection,
    /// `[sim]` (needed when `cell.simulated`).
    #[serde(default)]
    pub sim: Option<SimSection>,
    /// `[fri]` (needed when `cell.link = "fri"`).
    #[serde(default)]
    pub fri: Option<FriSection>,
    /// `[netft]` (needed when `cell.sensor = "netft"`).
    #[serde(default)]
    pub netft: Option<NetFtSection>,
    /// `[gateway]`: the Zenoh gateway (off by default).
    #[serde(default)]
    pub gateway: gateway::GatewaySection,
}

/// Why a configuration was refused: the file, the line (1-based, 0 when unknown) and the
/// reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The file.
    pub file: String,
    /// The line, 1-based (0: not tied to a line).
    pub line: usize,
    /// What is wrong and what is expected.
    pub reason: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file, self.line, self.reason)
        } else {
            write!(f, "{}: {}", self.file, self.reason)
        }
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    /// The error of `table.key` in the configuration `text` of `file`, at that key's line.
    #[must_use]
    pub fn at(file: &str, text: &str, table: &str, key: &str, reason: String) -> ConfigError {
        ConfigError {
            file: file.to_string(),
            line: line_of(text, table, key),
            reason: if table.is_empty() {
                format!("{key}: {reason}")
            } else {
                format!("{table}.{key}: {reason}")
            },
        }
    }
}

/// `"address:port"`: one interface (not 0.0.0.0 or ::) and, unless `local`, a port.
fn parse_addr(text: &str, local: bool) -> Result<SocketAddr, String> {
    let a: SocketAddr = text
        .parse()
        .map_err(|_| format!("\"{text}\" is not an address:port such as \"127.0.0.1:49938\""))?;
    if a.ip().is_unspecified() {
        return Err(format!(
            "\"{text}\": name one interface's address, not {}",
            a.ip()
        ));
    }
    if !local && a.port() == 0 {
        return Err(format!("\"{text}\": the peer's port must be given"));
    }
    Ok(a)
}

/// The 1-based line of byte `offset` in `text`.
fn line_at(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of `key = ...` inside `[table]` (or of the table header, or 0).
pub(crate) fn line_of(text: &str, table: &str, key: &str) -> usize {
    let mut in_table = table.is_empty();
    let mut table_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            let name = l.trim_start_matches('[').trim_end_matches(']').trim();
            in_table = name == table;
            if in_table {
                table_line = i + 1;
            }
            continue;
        }
        if in_table
            && let Some((k, _)) = l.split_once('=')
            && k.trim() == key
        {
            return i + 1;
        }
    }
    table_line
}

impl CellConfig {
    /// Parses and validates `text`, read from `file` (used in messages).
    pub fn parse(file: &str, text: &str) -> Result<CellConfig, ConfigError> {
        let config = CellConfig::parse_as_written(file, text)?;
        config.validate(file, text)?;
        Ok(config)
    }

    /// Parses `text`, read from `file`, without validating it: the configuration as written,
    /// to which the command line's overrides apply before it is validated
    /// (`cell::plan::Plan::load`).
    pub fn parse_as_written(file: &str, text: &str) -> Result<CellConfig, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError {
            file: file.to_string(),
            line: e.span().map_or(0, |s| line_at(text, s.start)),
            reason: e.message().to_string(),
        })
    }

    /// Reads, parses and validates `path`.
    pub fn load(path: &str) -> Result<CellConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.to_string(),
            line: 0,
            reason: format!("cannot read it: {e}"),
        })?;
        Self::parse(path, &text)
    }

    /// Validates the configuration `text` of `file` parsed into `self`: every key in its range,
    /// the links consistent.
    pub fn validate(&self, file: &str, text: &str) -> Result<(), ConfigError> {
        let fail = |table: &str, key: &str, reason: String| {
            ConfigError::at(file, text, table, key, reason)
        };
        let name = &self.cell.name;
        if name.is_empty()
            || name.len() > 32
            || !name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-')
        {
            return Err(fail(
                "cell",
                "name",
                format!("\"{name}\" must be 1 to 32 characters of a-z, 0-9, _ and -"),
            ));
        }
        if let Some(log) = &self.cell.log {
            crate::logging::parse_filter(log).map_err(|reason| {
                fail(
                    "cell",
                    "log",
                    format!(
                        "\"{log}\": not a log filter ({reason}); give directives such as \"info\" \
                         or \"cell=debug\""
                    ),
                )
            })?;
        }
        if let (true, Some(sim)) = (self.cell.simulated, &self.sim) {
            if sim.q0.iter().any(|v| !v.is_finite()) {
                return Err(fail(
                    "sim",
                    "q0",
                    "every joint must be a finite number".into(),
                ));
            }
            if !(sim.lag_s.is_finite() && sim.lag_s >= 0.0) {
                return Err(fail(
                    "sim",
                    "lag_s",
                    format!("{} must be >= 0 s", sim.lag_s),
                ));
            }
            if !(sim.tool_mass.is_finite() && sim.tool_mass >= 0.0) {
                return Err(fail("sim", "tool_mass", "must be >= 0 kg".into()));
            }
            for (key, v) in [
                ("noise_std", &sim.noise_std),
                ("resolution", &sim.resolution),
            ] {
                if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(fail("sim", key, "every channel must be >= 0".into()));
                }
            }
            if sim.bias.iter().chain(&sim.tool_com).any(|x| !x.is_finite()) {
                return Err(fail("sim", "bias", "must be finite".into()));
            }
        }
        if let Err((table, key, reason)) = self.check_links() {
            return Err(fail(table, key, reason));
        }
        if let (Link::Fri, Some(fri)) = (self.cell.link, &self.fri) {
            for (key, v) in [("local", &fri.local), ("cabinet", &fri.cabinet)] {
                parse_addr(v, key == "local").map_err(|r| fail("fri", key, r))?;
            }
            if !(fri.late_factor.is_finite() && fri.late_factor >= 1.0) {
                return Err(fail(
                    "fri",
                    "late_factor",
                    format!("{} must be >= 1 (cycles)", fri.late_factor),
                ));
            }
            if !(fri.rearm_after_s.is_finite() && fri.rearm_after_s >= 0.0) {
                return Err(fail(
                    "fri",
                    "rearm_after_s",
                    format!("{} must be >= 0 s", fri.rearm_after_s),
                ));
            }
            if ![1000.0, 500.0, 200.0].contains(&self.servo.rate_hz) {
                return Err(fail(
                    "servo",
                    "rate_hz",
                    format!(
                        "{} Hz: over FRI the servo runs at the cabinet's cycle, 1000, 500 or 200 Hz \
                         (1, 2 or 5 ms)",
                        self.servo.rate_hz
                    ),
                ));
            }
        }
        if let (SensorLink::Netft, Some(n)) = (self.cell.sensor, &self.netft) {
            for (key, v) in [("local", &n.local), ("sensor", &n.sensor)] {
                parse_addr(v, key == "local").map_err(|r| fail("netft", key, r))?;
            }
            for (key, v) in [
                ("counts_per_force", n.counts_per_force),
                ("counts_per_torque", n.counts_per_torque),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(fail("netft", key, format!("{v} must be > 0 (counts)")));
                }
            }
            if !(n.rate_hz.is_finite() && n.rate_hz > 0.0 && n.rate_hz <= 7000.0) {
                return Err(fail(
                    "netft",
                    "rate_hz",
                    format!(
                        "{} must be in (0, 7000] Hz (the box's RDT rates)",
                        n.rate_hz
                    ),
                ));
            }
        }
        let rate = |table: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(fail(
                    table,
                    "rate_hz",
                    format!("{v} must be in [{lo}, {hi}] Hz"),
                ))
            }
        };
        rate("servo", self.servo.rate_hz, 10.0, 10_000.0)?;
        rate("admittance", self.admittance.rate_hz, 10.0, 10_000.0)?;
        rate("supervisor", self.supervisor.rate_hz, 1.0, 1000.0)?;
        if self.admittance.rate_hz > self.servo.rate_hz {
            return Err(fail(
                "admittance",
                "rate_hz",
                "must not exceed the servo's rate".into(),
            ));
        }
        let positive = |table: &str, key: &str, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(fail(table, key, format!("{v} must be > 0 {unit}")))
            }
        };
        positive(
            "servo",
            "hold_deceleration",
            self.servo.hold_deceleration,
            "rad/s^2",
        )?;
        positive("servo", "hold_time_s", self.servo.hold_time_s, "s")?;
        positive(
            "servo",
            "supervisor_timeout_s",
            self.servo.supervisor_timeout_s,
            "s",
        )?;
        positive(
            "admittance",
            "reference_horizon_s",
            self.admittance.reference_horizon_s,
            "s",
        )?;
        positive(
            "admittance",
            "wrench_timeout_s",
            self.admittance.wrench_timeout_s,
            "s",
        )?;
        positive(
            "supervisor",
            "heartbeat_deadline_s",
            self.supervisor.heartbeat_deadline_s,
            "s",
        )?;
        let sup = &self.supervisor;
        if !(sup.joint_margin.is_finite() && sup.joint_margin >= 0.0) {
            return Err(fail(
                "supervisor",
                "joint_margin",
                format!("{} must be >= 0 rad", sup.joint_margin),
            ));
        }
        positive("supervisor", "joint_speed", sup.joint_speed, "rad/s")?;
        positive("supervisor", "force", sup.force, "N")?;
        positive("supervisor", "moment", sup.moment, "N m")?;
        positive("supervisor", "linear_speed", sup.linear_speed, "m/s")?;
        positive("supervisor", "angular_speed", sup.angular_speed, "rad/s")?;
        positive("supervisor", "deviation", sup.deviation, "m")?;
        positive("supervisor", "deviation_angle", sup.deviation_angle, "rad")?;
        positive("supervisor", "force_rate", sup.force_rate, "N/s")?;
        positive("supervisor", "moment_rate", sup.moment_rate, "N m/s")?;
        positive(
            "supervisor",
            "passivity_window_s",
            sup.passivity_window_s,
            "s",
        )?;
        positive(
            "supervisor",
            "passivity_threshold_j",
            sup.passivity_threshold_j,
            "J",
        )?;
        positive("supervisor", "topic_deadline_s", sup.topic_deadline_s, "s")?;
        if sup.passivity_window_s * self.supervisor.rate_hz
            > crate::supervisor::PASSIVITY_SAMPLES as f64 - 1.0
        {
            return Err(fail(
                "supervisor",
                "passivity_window_s",
                format!(
                    "{} s holds more than {} supervisor cycles",
                    sup.passivity_window_s,
                    crate::supervisor::PASSIVITY_SAMPLES - 1
                ),
            ));
        }
        positive(
            "supervisor",
            "gain_change_energy_j",
            sup.gain_change_energy_j,
            "J",
        )?;
        if let Some(key) = sup.gain_bounds.invalid_key() {
            return Err(fail(
                "supervisor.gain_bounds",
                key,
                "must be [min, max], finite, with 0 <= min < max".into(),
            ));
        }
        if let Err(e) = sup.gain_bounds.check(&self.admittance.law) {
            return Err(fail(
                "admittance.law",
                e.key,
                format!("{e} ([supervisor.gain_bounds])"),
            ));
        }
        if let Some(t) = sup
            .joint_torque
            .iter()
            .find(|t| !(t.is_finite() && **t > 0.0))
        {
            return Err(fail(
                "supervisor",
                "joint_torque",
                format!("{t}: every joint's limit must be > 0 N m"),
            ));
        }
        let w = &sup.workspace;
        if !(w.iter().all(|v| v.is_finite()) && w[0] < w[1] && w[2] < w[3] && w[4] < w[5]) {
            return Err(fail(
                "supervisor",
                "workspace",
                "must be [xmin, xmax, ymin, ymax, zmin, zmax] with each min below its max".into(),
            ));
        }
        if !(self.servo.filter_alpha > 0.0 && self.servo.filter_alpha <= 1.0) {
            return Err(fail(
                "servo",
                "filter_alpha",
                format!("{} must be in (0, 1]", self.servo.filter_alpha),
            ));
        }
        for (table, rt, hz) in [
            ("servo.rt", &self.servo.rt, self.servo.rate_hz),
            (
                "admittance.rt",
                &self.admittance.rt,
                self.admittance.rate_hz,
            ),
        ] {
            rt.loop_config(hz)
                .validate()
                .map_err(|e| fail(table, "priority", e.to_string()))?;
        }
        self.check_gateway(file, text)
    }

    /// `[gateway]`: its interface and endpoints never the robot's or the sensor's, its rates in
    /// range; its files exist when it runs (`enabled`).
    fn check_gateway(&self, file: &str, text: &str) -> Result<(), ConfigError> {
        use gateway::{Endpoint, Interface, MAX_DOMAIN_ID, MAX_RATE_HZ, Rate};
        let g = &self.gateway;
        let fail = |key: &str, reason: String| ConfigError::at(file, text, "gateway", key, reason);
        let interface = g.interface().map_err(|r| fail("interface", r))?;
        // the robot's and the sensor's own addresses; loopback never leaves the host (a
        // simulated cell's links are on it), so it is no network to keep the gateway off
        let mut links: Vec<(&str, IpAddr)> = Vec::new();
        if let Some(Ok(a)) = self.fri.as_ref().map(|f| parse_addr(&f.local, true)) {
            links.push(("fri.local", a.ip()));
        }
        if let Some(Ok(a)) = self.netft.as_ref().map(|n| parse_addr(&n.local, true)) {
            links.push(("netft.local", a.ip()));
        }
        let taken = |a: IpAddr| {
            links
                .iter()
                .find(|(_, l)| !a.is_loopback() && *l == a)
                .map(|(k, _)| *k)
        };
        let robot_network = |what: String, key: &str| {
            format!(
                "{what} is {key}'s address: the gateway never uses the robot's or the sensor's \
                 network; give it an interface of its own"
            )
        };
        if let Some(Interface::Address(a)) = &interface
            && let Some(k) = taken(*a)
        {
            return Err(fail("interface", robot_network(a.to_string(), k)));
        }
        let listen = g.listen_or_default();
        for e in &listen {
            let ep = Endpoint::parse(e).map_err(|r| fail("listen", r))?;
            let Some(a) = ep.address() else {
                return Err(fail(
                    "listen",
                    format!("\"{e}\": listen on an address, not on a host name"),
                ));
            };
            match &interface {
                Some(Interface::Address(i)) if a != *i => {
                    return Err(fail(
                        "listen",
                        format!(
                            "\"{e}\" is not on gateway.interface {i}: the gateway listens only there"
                        ),
                    ));
                }
                None if a.is_unspecified() => {
                    return Err(fail(
                        "listen",
                        format!(
                            "\"{e}\" listens on every interface: name one address, or the \
                             interface in gateway.interface"
                        ),
                    ));
                }
                _ => {}
            }
            if let Some(k) = taken(a) {
                return Err(fail("listen", robot_network(format!("\"{e}\""), k)));
            }
        }
        for e in &g.connect {
            let ep = Endpoint::parse(e).map_err(|r| fail("connect", r))?;
            if ep.port == 0 || ep.address().is_some_and(|a| a.is_unspecified()) {
                return Err(fail(
                    "connect",
                    format!("\"{e}\": name the peer's address (or host) and port"),
                ));
            }
        }
        // (the rates' topic names are checked by the gateway's plan, which knows the topics)
        for (name, rate) in &g.rates {
            let key = gateway::rate_key(name);
            let fail = |reason: String| gateway::rate_error(file, text, &key, reason);
            match rate {
                Rate::Hz(v) if v.is_finite() && (0.0..=MAX_RATE_HZ).contains(v) => {}
                Rate::Hz(v) => {
                    return Err(fail(format!(
                        "{v} must be in [0, {MAX_RATE_HZ}] Hz (0 or \"full\": every message)"
                    )));
                }
                Rate::Word(w) if w == "full" => {}
                Rate::Word(w) => {
                    return Err(fail(format!(
                        "\"{w}\": give a rate in Hz, or \"full\" (every message)"
                    )));
                }
            }
        }
        if g.ros.domain_id > MAX_DOMAIN_ID {
            return Err(ConfigError::at(
                file,
                text,
                "gateway.ros",
                "domain_id",
                format!("{} must be in [0, {MAX_DOMAIN_ID}]", g.ros.domain_id),
            ));
        }
        // the files, when the gateway runs
        if g.enabled {
            if g.uses_tls() {
                let key = if listen.iter().any(|e| e.starts_with("tls/")) {
                    "listen"
                } else {
                    "connect"
                };
                let Some(tls) = &g.tls else {
                    return Err(fail(
                        key,
                        "a tls/ endpoint needs a [gateway.tls] table (root_ca, certificate, \
                         private_key)"
                            .into(),
                    ));
                };
                for (k, path) in [
                    ("root_ca", &tls.root_ca),
                    ("certificate", &tls.certificate),
                    ("private_key", &tls.private_key),
                ] {
                    let resolved = CellConfig::resolve(file, path);
                    if !std::path::Path::new(&resolved).is_file() {
                        return Err(ConfigError::at(
                            file,
                            text,
                            "gateway.tls",
                            k,
                            format!("{resolved}: no such file"),
                        ));
                    }
                }
            }
            if let Some(z) = &g.zenoh_config {
                let resolved = CellConfig::resolve(file, z);
                if !std::path::Path::new(&resolved).is_file() {
                    return Err(fail("zenoh_config", format!("{resolved}: no such file")));
                }
            }
        }
        Ok(())
    }

    /// The links and the simulator agree (also after command-line overrides such as
    /// `--lockstep` and `--sim`): `Err((table, key, reason))`.
    pub fn check_links(&self) -> Result<(), (&'static str, &'static str, String)> {
        let c = &self.cell;
        if c.simulated && self.sim.is_none() {
            return Err((
                "cell",
                "simulated",
                "true needs a [sim] table (at least q0); a configuration for the real robot says \
                 simulated = false"
                    .into(),
            ));
        }
        if c.link == Link::Shm && !c.simulated {
            return Err((
                "cell",
                "link",
                "\"shm\" is the simulator's link; the real robot is reached over \"fri\"".into(),
            ));
        }
        if c.sensor == SensorLink::Shm && !c.simulated {
            return Err((
                "cell",
                "sensor",
                "\"shm\" is the simulator's sensor; the real one is read over \"netft\"".into(),
            ));
        }
        if c.lockstep && (c.link != Link::Shm || c.sensor != SensorLink::Shm) {
            return Err((
                "cell",
                "lockstep",
                "lockstep steps the simulator through the bus: it needs link = \"shm\" and \
                 sensor = \"shm\""
                    .into(),
            ));
        }
        if c.link == Link::Fri && self.fri.is_none() {
            return Err((
                "cell",
                "link",
                "\"fri\" needs a [fri] table (local, cabinet)".into(),
            ));
        }
        if c.sensor == SensorLink::Netft && self.netft.is_none() {
            return Err((
                "cell",
                "sensor",
                "\"netft\" needs a [netft] table (local, sensor, counts_per_force, \
                 counts_per_torque)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The FRI addresses `(local, cabinet)`, validated.
    pub fn fri_addresses(&self) -> Result<(SocketAddr, SocketAddr), String> {
        let f = self.fri.as_ref().ok_or("no [fri] table")?;
        Ok((
            parse_addr(&f.local, true).map_err(|e| format!("fri.local: {e}"))?,
            parse_addr(&f.cabinet, false).map_err(|e| format!("fri.cabinet: {e}"))?,
        ))
    }

    /// The Net F/T addresses `(local, sensor)`, validated.
    pub fn netft_addresses(&self) -> Result<(SocketAddr, SocketAddr), String> {
        let f = self.netft.as_ref().ok_or("no [netft] table")?;
        Ok((
            parse_addr(&f.local, true).map_err(|e| format!("netft.local: {e}"))?,
            parse_addr(&f.sensor, false).map_err(|e| format!("netft.sensor: {e}"))?,
        ))
    }

    /// A path of the configuration (`robot`, `wrench`) resolved against the folder of the
    /// configuration file `file`.
    #[must_use]
    pub fn resolve(file: &str, path: &str) -> String {
        let p = std::path::Path::new(path);
        if p.is_absolute() {
            return path.to_string();
        }
        std::path::Path::new(file).parent().map_or_else(
            || path.to_string(),
            |d| d.join(p).to_string_lossy().into_owned(),
        )
    }
}
