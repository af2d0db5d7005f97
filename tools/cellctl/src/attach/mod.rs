//! The subcommands that attach to a running cell over iceoryx2 (issue 10): `list`, `echo`,
//! `hz`, `stats`, `status`, `goal`, `push`, `record`, `bridge`; and `plot`, which reads what
//! `record` wrote.
//!
//! A client only subscribes, and publishes only on the client topics (`goal`, `sim/push`): it
//! never waits inside a cell's loop, and a slow client loses samples (the cell's topics
//! overwrite the oldest sample of a full queue) instead of slowing the cell.
//!
//! Exit codes: 0 ok, 1 standard output failed, 2 bad input (arguments, a refused goal or
//! push), 3 no such cell (no process of that cell name is alive).
//!
//! With `cellctl --remote ENDPOINT` (issue 17) the same commands read the cell's native view
//! over Zenoh instead ([`remote`]): they take a [`Source`] ([`source`]), a local iceoryx2 cell or
//! a remote one behind its gateway, and subscribe through it.

pub mod bridge_cmd;
pub mod decode;
pub mod echo_cmd;
pub mod gains_cmd;
pub mod goal_cmd;
pub mod hz_cmd;
pub mod jsonschema;
pub mod list_cmd;
pub mod operator_cmd;
pub mod plot_cmd;
pub mod push_cmd;
pub mod record_cmd;
pub mod remote;
pub mod stats_cmd;
pub mod status_cmd;

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::{Cell, NodeInfo, Process};
use clap::Args;

use crate::CliError;

/// The cell name of `config/cell.toml`, the default of `--cell`.
pub const DEFAULT_CELL: &str = "lwr";

/// How a cell is started, for the "no such cell" message.
pub const START_HINT: &str = "dqcell up --config config/cell.toml";

/// The `--cell` option every attaching subcommand has.
#[derive(Args, Debug, Clone)]
pub struct CellArg {
    /// The cell to attach to: its name (`[cell] name` of its configuration).
    #[arg(long, value_name = "NAME", default_value = DEFAULT_CELL)]
    pub cell: String,
}

/// Bad input (exit status 2).
pub fn input(m: impl Into<String>) -> CliError {
    CliError::Input(m.into())
}

/// The alive nodes of cell `name` other than client tools; [`CliError::NoCell`] when there is
/// none.
///
/// # Errors
/// An invalid name (2), no such cell (3), unreadable iceoryx2 node files (1).
pub fn cell_processes(name: &str) -> Result<Vec<NodeInfo>, CliError> {
    // iceoryx2's warnings (no config file: its defaults) are not the user's business;
    // IOX2_LOG_LEVEL still raises them
    bus::iceoryx2::prelude::set_log_level_from_env_or(bus::iceoryx2::prelude::LogLevel::Error);
    bus::validate_cell_name(name)
        .map_err(|reason| input(format!("--cell \"{name}\": {reason}")))?;
    let nodes = Cell::alive_nodes_of(name)
        .map_err(|e| CliError::Output(format!("cannot list the iceoryx2 nodes: {e}")))?;
    let processes: Vec<NodeInfo> = nodes
        .into_iter()
        .filter(|n| n.process != Some(Process::Client))
        .collect();
    if processes.is_empty() {
        return Err(no_cell(name));
    }
    Ok(processes)
}

/// The "no such cell" error: which name was looked for, and how to start a cell.
#[must_use]
pub fn no_cell(name: &str) -> CliError {
    CliError::NoCell(format!(
        "no cell \"{name}\" is running (no process of it is alive); start one with `{START_HINT}` \
         (or pass --cell NAME)"
    ))
}

/// Checks that cell `name` runs and attaches to it as a client.
///
/// # Errors
/// As [`cell_processes`]; iceoryx2's shared memory unusable (1); `--remote` given (2): a
/// command that attaches here directly has no remote form, and must not act on this host's
/// cell instead.
pub fn attach(name: &str) -> Result<(Cell, Vec<NodeInfo>), CliError> {
    if let Some(remote) = remote_endpoint() {
        return Err(input(format!(
            "--remote \"{remote}\": this command has no remote form (over Zenoh: list, echo, \
             hz, stats, status, record, bridge, hold, resume, reset, tare, tool, goal, push)"
        )));
    }
    let processes = cell_processes(name)?;
    let cell = Cell::open(name, Process::Client)
        .map_err(|e| CliError::Output(format!("cannot attach to cell \"{name}\": {e}")))?;
    Ok((cell, processes))
}

static REMOTE: OnceLock<String> = OnceLock::new();

/// Makes every attaching command of this process use the cell's native view over Zenoh at
/// `remote` (`--remote`: an endpoint or a Zenoh configuration file) instead of the local
/// shared memory. Set once, before a command runs.
pub fn set_remote(remote: String) {
    let _ = REMOTE.set(remote);
}

/// The `--remote` of this process, if given.
#[must_use]
pub fn remote_endpoint() -> Option<&'static str> {
    REMOTE.get().map(String::as_str)
}

/// Where an attaching command reads a cell from: the local iceoryx2 cell, or a remote cell
/// through its gateway over Zenoh. The commands take one and subscribe through it, so that
/// they read both the same way.
pub enum Source {
    /// The cell on this host, attached as a client.
    Local {
        /// The client's node in the cell.
        cell: Cell,
        /// The cell's processes alive when attached (client tools left out).
        processes: Vec<NodeInfo>,
    },
    /// A cell behind its gateway, over Zenoh.
    Remote(remote::RemoteCell),
}

/// The source of cell `name`: the remote one if `--remote` was given, the local one otherwise.
///
/// # Errors
/// As [`attach`] locally; remotely, a bad `--remote` (2) or no such cell on the network (3).
pub fn source(name: &str) -> Result<Source, CliError> {
    match remote_endpoint() {
        None => {
            let (cell, processes) = attach(name)?;
            Ok(Source::Local { cell, processes })
        }
        Some(endpoint) => Ok(Source::Remote(remote::RemoteCell::open(endpoint, name)?)),
    }
}

impl Source {
    /// The cell's name.
    #[must_use]
    pub fn name(&self) -> &str {
        match self {
            Source::Local { cell, .. } => cell.name(),
            Source::Remote(r) => r.name(),
        }
    }

    /// True iff process `p` of the cell is alive: locally from its node, remotely from what
    /// the gateway's description says; `None` when the gateway does not say.
    #[must_use]
    pub fn has_process(&self, p: bus::Process) -> Option<bool> {
        match self {
            Source::Local { processes, .. } => Some(processes.iter().any(|n| n.process == Some(p))),
            Source::Remote(r) => r.has_process(p),
        }
    }

    /// The age (s) of a message with header `header` that was received at `received`: from
    /// its timestamp on this host's `CLOCK_MONOTONIC`; remotely, where the timestamp is on the
    /// cell host's clock, since it was received (a remote subscriber has no history: what it
    /// receives was just published, give or take the network).
    #[must_use]
    pub fn age_s(&self, header: &bus::Header, received: std::time::Instant) -> f64 {
        match self {
            Source::Local { .. } => header.age_ns(bus::monotonic_ns()) as f64 * 1e-9,
            Source::Remote(_) => received.elapsed().as_secs_f64(),
        }
    }

    /// The offset from the cell's `CLOCK_MONOTONIC` stamps to UTC for this run: measured
    /// here for a local cell; for a remote one the cell host's, as its gateway measured it
    /// (`@info`'s `clock`), since the stamps are that host's. A gateway that does not give it
    /// (an older one): this host's, said on standard error (the times are then off by the
    /// difference of the two hosts' boot times).
    #[must_use]
    pub fn utc_offset(&self) -> record_cmd::UtcOffset {
        match self {
            Source::Local { .. } => record_cmd::UtcOffset::measure(),
            Source::Remote(r) => r.utc_offset().unwrap_or_else(|| {
                eprintln!(
                    "cellctl: the gateway of cell \"{}\" does not give its clock offset: \
                     UTC times from this host's, off by the difference of the hosts' boot times",
                    r.name()
                );
                record_cmd::UtcOffset::measure()
            }),
        }
    }

    /// A subscriber of topic `T`.
    ///
    /// # Errors
    /// The port could not be made (1); remotely, a topic that never leaves the host (2).
    pub fn subscriber<T: bus::Topic>(&self) -> Result<Sub<T>, CliError> {
        match self {
            Source::Local { cell, .. } => {
                Ok(Sub::Local(cell.subscriber::<T>().map_err(port_error)?))
            }
            Source::Remote(r) => Ok(Sub::Remote(r.subscriber::<T>()?)),
        }
    }

    /// A subscriber of topic `name` (a name of `bus::TOPICS`), type-erased. Remotely, a topic
    /// that never leaves the host gives nothing (said on standard error).
    ///
    /// # Errors
    /// An unknown topic (2), the port could not be made (1).
    pub fn subscribe_any(&self, name: &str) -> Result<Box<dyn Poll>, CliError> {
        match self {
            Source::Local { cell, .. } => subscribe_any(cell, name),
            Source::Remote(r) => r.subscribe_any(name),
        }
    }
}

/// A subscriber of topic `T` of a [`Source`].
pub enum Sub<T: bus::Topic> {
    /// Over the local shared memory.
    Local(bus::Subscriber<T>),
    /// Over Zenoh.
    Remote(remote::RemoteSubscriber<T>),
}

impl<T: bus::Topic> Sub<T> {
    /// Takes every pending message and returns the newest ([`bus::Subscriber::latest`]).
    ///
    /// # Errors
    /// The port failed.
    pub fn latest(&mut self) -> Result<Option<T>, CliError> {
        match self {
            Sub::Local(s) => s.latest().map_err(port_error),
            Sub::Remote(s) => s.latest(),
        }
    }

    /// Calls `f` on every pending message, oldest first; returns how many
    /// ([`bus::Subscriber::for_each`]).
    ///
    /// # Errors
    /// The port failed.
    pub fn for_each(&mut self, f: impl FnMut(&T)) -> Result<usize, CliError> {
        match self {
            Sub::Local(s) => s.for_each(f).map_err(port_error),
            Sub::Remote(s) => s.for_each(f),
        }
    }
}

/// An error of a port (subscriber or publisher) as a [`CliError`].
pub fn port_error(e: impl std::fmt::Display) -> CliError {
    CliError::Output(e.to_string())
}

static STOP: AtomicBool = AtomicBool::new(false);

/// Installs a Ctrl-C handler (once) so that a loop ends cleanly and its node is removed.
pub fn install_stop_handler() {
    static INSTALLED: AtomicBool = AtomicBool::new(false);
    if !INSTALLED.swap(true, Ordering::SeqCst) {
        // without it Ctrl-C still ends the process; its node is then removed by the next opener
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    }
}

/// True once Ctrl-C was pressed.
#[must_use]
pub fn stopped() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Writes one line to standard output. `Ok(false)` when the reader went away (`| head`): the
/// caller stops.
///
/// # Errors
/// Standard output failed otherwise.
pub fn emit(line: &str) -> Result<bool, CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}").and_then(|()| out.flush()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(CliError::Output(format!(
            "cannot write to standard output: {e}"
        ))),
    }
}

/// Parses a duration: `2s`, `500ms`, `1.5` (seconds), `2min`; positive and finite.
///
/// # Errors
/// A message naming `flag`.
pub fn parse_duration(flag: &str, text: &str) -> Result<Duration, CliError> {
    let t = text.trim();
    let (number, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = t.strip_suffix("min") {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    let bad = || {
        input(format!(
            "{flag}: \"{text}\" is not a duration (examples: 2s, 500ms, 2)"
        ))
    };
    let v: f64 = number.trim().parse().map_err(|_| bad())?;
    let s = v * scale;
    if !s.is_finite() {
        return Err(bad());
    }
    if s <= 0.0 {
        return Err(input(format!("{flag}: \"{text}\" must be longer than 0 s")));
    }
    Duration::try_from_secs_f64(s).map_err(|_| bad())
}

/// Parses `a,b,c` into exactly `n` finite numbers.
///
/// # Errors
/// A message naming `flag`.
pub fn parse_numbers(flag: &str, text: &str, n: usize) -> Result<Vec<f64>, CliError> {
    let mut out = Vec::with_capacity(n);
    for part in text.split(',') {
        let t = part.trim();
        let v: f64 = t
            .parse()
            .map_err(|_| input(format!("{flag}: \"{t}\" is not a number")))?;
        if !v.is_finite() {
            return Err(input(format!("{flag}: \"{t}\" is not a finite number")));
        }
        out.push(v);
    }
    if out.len() != n {
        return Err(input(format!(
            "{flag}: {} number(s) given, {n} expected",
            out.len()
        )));
    }
    Ok(out)
}

/// The names of every topic, for messages.
#[must_use]
pub fn topic_names() -> String {
    bus::TOPICS
        .iter()
        .map(|t| t.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Checks a topic name against `bus::TOPICS`.
///
/// # Errors
/// An unknown name, listing the valid ones.
pub fn check_topic(name: &str) -> Result<&'static bus::TopicInfo, CliError> {
    bus::TOPICS.iter().find(|t| t.name == name).ok_or_else(|| {
        input(format!(
            "unknown topic \"{name}\"; the topics are: {}",
            topic_names()
        ))
    })
}

/// Runs `$body` with `$t` the message type of topic `$name` (a name of `bus::TOPICS`);
/// `$otherwise` for any other name.
#[macro_export]
macro_rules! with_topic {
    ($name:expr, $t:ident => $body:expr, _ => $otherwise:expr) => {
        match $name {
            "robot/command" => {
                type $t = bus::JointCommand;
                $body
            }
            "robot/measurement" => {
                type $t = bus::JointMeasurement;
                $body
            }
            "ft/raw" => {
                type $t = bus::FtSample;
                $body
            }
            "state" => {
                type $t = bus::RobotState;
                $body
            }
            "wrench" => {
                type $t = bus::WrenchState;
                $body
            }
            "reference" => {
                type $t = bus::CompliantReference;
                $body
            }
            "goal" => {
                type $t = bus::Goal;
                $body
            }
            "supervisor/command" => {
                type $t = bus::SupervisorCommand;
                $body
            }
            "status" => {
                type $t = bus::CellStatus;
                $body
            }
            "heartbeat" => {
                type $t = bus::Heartbeat;
                $body
            }
            "sim/push" => {
                type $t = bus::SimPush;
                $body
            }
            "operator" => {
                type $t = bus::OperatorCommand;
                $body
            }
            "admittance/energy" => {
                type $t = bus::AdmittanceEnergy;
                $body
            }
            "admittance/gains" => {
                type $t = bus::AdmittanceGains;
                $body
            }
            "sim/fault" => {
                type $t = bus::SimFault;
                $body
            }
            "servo/status" => {
                type $t = bus::ServoStatus;
                $body
            }
            "admittance/gains_in_force" => {
                type $t = bus::AdmittanceGainsInForce;
                $body
            }
            "servo/conditioning" => {
                type $t = bus::InnerLoopConditioning;
                $body
            }
            _ => $otherwise,
        }
    };
}

/// A key that tells the publishers of one topic apart, for sequence gaps: the sender of a
/// heartbeat; 0 elsewhere (the other multi-writer topics, `goal` and `sim/push`, carry no
/// sender).
pub trait Stream {
    /// The publisher key.
    fn stream(&self) -> u32 {
        0
    }
}

impl Stream for bus::Heartbeat {
    fn stream(&self) -> u32 {
        self.process
    }
}
impl Stream for bus::JointCommand {}
impl Stream for bus::JointMeasurement {}
impl Stream for bus::FtSample {}
impl Stream for bus::RobotState {}
impl Stream for bus::WrenchState {}
impl Stream for bus::CompliantReference {}
impl Stream for bus::Goal {}
impl Stream for bus::SupervisorCommand {}
impl Stream for bus::CellStatus {}
impl Stream for bus::SimPush {}
impl Stream for bus::OperatorCommand {}
impl Stream for bus::AdmittanceEnergy {}
impl Stream for bus::AdmittanceGains {}
impl Stream for bus::SimFault {}
impl Stream for bus::ServoStatus {}
impl Stream for bus::AdmittanceGainsInForce {}
impl Stream for bus::InnerLoopConditioning {}

/// A received message of any topic, type-erased, for the commands that read many topics at
/// once (`record`, `bridge`).
pub trait AnyMessage: Send {
    /// Its JSON object ([`decode::Decode::json`]).
    fn json(&self) -> serde_json::Value;
    /// Its header.
    fn header(&self) -> bus::Header;
    /// Its publisher key ([`Stream`]).
    fn stream(&self) -> u32;
    /// For a typed look at it (`downcast_ref`).
    fn as_any(&self) -> &dyn std::any::Any;
}

impl<T: bus::Topic + decode::Decode + Stream + Send> AnyMessage for T {
    fn json(&self) -> serde_json::Value {
        decode::Decode::json(self)
    }
    fn header(&self) -> bus::Header {
        *bus::Topic::header(self)
    }
    fn stream(&self) -> u32 {
        Stream::stream(self)
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// A subscriber of one topic whose messages come out type-erased.
pub trait Poll {
    /// Takes every pending message, appending it to `out`; returns how many.
    ///
    /// # Errors
    /// The port failed.
    fn poll(&mut self, out: &mut Vec<Box<dyn AnyMessage>>) -> Result<usize, CliError>;
}

struct Port<T: bus::Topic>(bus::Subscriber<T>);

impl<T: bus::Topic + decode::Decode + Stream + Send> Poll for Port<T> {
    fn poll(&mut self, out: &mut Vec<Box<dyn AnyMessage>>) -> Result<usize, CliError> {
        self.0
            .for_each(|m| out.push(Box::new(*m)))
            .map_err(port_error)
    }
}

/// A subscriber of topic `name` (a name of `bus::TOPICS`), type-erased.
///
/// # Errors
/// An unknown topic (2), the port could not be made (1).
pub fn subscribe_any(cell: &Cell, name: &str) -> Result<Box<dyn Poll>, CliError> {
    crate::with_topic!(name, T => {
        let sub = cell.subscriber::<T>().map_err(port_error)?;
        Ok(Box::new(Port::<T>(sub)) as Box<dyn Poll>)
    }, _ => Err(input(format!("unknown topic \"{name}\"; the topics are: {}", topic_names()))))
}

/// Topics whose header sequence is not a per-publisher counter: the admittance stamps the
/// reference, the wrench state and its energy account with the servo cycle they answer
/// (`crates/cell/src/runtime.rs`, for lockstep's ages in cycles), so it steps by the
/// servo-to-admittance rate ratio and a gap there is not a lost sample. (`bus::Header::sequence`
/// documents a counter; the cell does not keep to it on these three topics.)
pub const CYCLE_STAMPED: [&str; 3] = ["reference", "wrench", "admittance/energy"];

/// True iff topic `name`'s sequence gaps count lost samples (not [`CYCLE_STAMPED`]).
#[must_use]
pub fn gaps_are_losses(name: &str) -> bool {
    !CYCLE_STAMPED.contains(&name)
}

/// Samples lost on one topic, from the gaps in the header's sequence numbers per publisher.
#[derive(Debug, Default, Clone)]
pub struct Gaps {
    last: std::collections::HashMap<u32, u64>,
    /// Sequence numbers skipped: samples the publisher sent that this reader never got.
    pub lost: u64,
    /// Messages whose sequence number was not above the last one of their publisher (a
    /// restarted publisher, or a late history sample).
    pub out_of_order: u64,
}

impl Gaps {
    /// Counts message `sequence` of publisher `stream`.
    pub fn see(&mut self, stream: u32, sequence: u64) {
        if let Some(&last) = self.last.get(&stream) {
            if sequence > last {
                self.lost += sequence - last - 1;
            } else {
                self.out_of_order += 1;
            }
        }
        self.last.insert(stream, sequence);
    }
}

/// The sleep between two polls of the subscribers: a client's queues hold
/// [`bus::CLIENT_BUFFER`] samples (64 ms of a 1 kHz topic), so polling every
/// [`bus::CLIENT_POLL_MS`] ms loses none at low load while waking a few hundred times a second
/// (a recorder that woke every 200 us, 3000 times a second, was measurable on the servo's
/// lateness: docs/performance.md).
pub const POLL: Duration = Duration::from_millis(bus::CLIENT_POLL_MS);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(
            parse_duration("--for", "2s").unwrap(),
            Duration::from_secs(2)
        );
        assert_eq!(
            parse_duration("--for", "500ms").unwrap(),
            Duration::from_millis(500)
        );
        assert_eq!(
            parse_duration("--for", "2").unwrap(),
            Duration::from_secs(2)
        );
        assert_eq!(
            parse_duration("--for", "1.5s").unwrap(),
            Duration::from_millis(1500)
        );
        for bad in ["", "s", "0", "-1s", "abc", "inf", "NaN", "2h"] {
            assert!(parse_duration("--for", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn numbers() {
        assert_eq!(
            parse_numbers("--f", "1, 2,3", 3).unwrap(),
            vec![1.0, 2.0, 3.0]
        );
        assert!(parse_numbers("--f", "1,2", 3).is_err());
        assert!(parse_numbers("--f", "1,nan,3", 3).is_err());
        assert!(parse_numbers("--f", "1,x,3", 3).is_err());
    }

    #[test]
    fn gaps_count_skipped_sequence_numbers_per_publisher() {
        let mut g = Gaps::default();
        for s in [1, 2, 3, 6, 7] {
            g.see(0, s);
        }
        g.see(1, 100);
        g.see(1, 101);
        assert_eq!(g.lost, 2);
        assert_eq!(g.out_of_order, 0);
        g.see(0, 2);
        assert_eq!(g.out_of_order, 1);
    }

    #[test]
    fn every_topic_has_a_type() {
        for t in bus::TOPICS {
            let name = with_topic!(t.name, T => <T as bus::Topic>::NAME, _ => "none");
            assert_eq!(name, t.name);
        }
        assert!(check_topic("nope").is_err());
        assert!(check_topic("robot/command").is_ok());
    }
}
