//! `cellctl --remote ENDPOINT|ZENOH_CONFIG_FILE` (issue 17): a cell read through its gateway
//! (`dqcell gateway`) over Zenoh, by the contract of the `remote` crate.
//!
//! - The cells on the network are the gateways' liveliness tokens `dqcell/<cell>`
//!   ([`cells`]); a cell's description is its `dqcell/<cell>/@info` queryable's JSON
//!   ([`Info`], read leniently: what is there is shown).
//! - A topic is a Zenoh subscriber of `dqcell/<cell>/<topic>` with a ring of
//!   [`bus::CLIENT_BUFFER`] samples ([`RemoteSubscriber`]): a slow reader loses the oldest
//!   samples, as on the bus, and never blocks the session. Each sample is decoded with
//!   [`remote::decode`]: one of another layout (another dqcell version) or length is skipped,
//!   counted, and said once on standard error.
//! - A command is one query on `dqcell/<cell>/@command/<topic>` ([`RemoteCell::command`]): the
//!   gateway's `Ok` reply is printed; its error reply is a refusal (exit 2); no reply within
//!   [`COMMAND_TIMEOUT`] means no gateway of that cell answered (exit 3).

use std::cell::OnceCell;
use std::collections::{BTreeMap, BTreeSet};
use std::marker::PhantomData;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::{Process, Topic};
use serde_json::Value;
use zenoh::Wait as _;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::sample::Sample;

use super::decode::Decode;
use super::{AnyMessage, POLL, Poll, Stream, emit, input, topic_names};
use crate::CliError;

/// How long a look-up of the network waits: the cells' liveliness tokens, a cell's `@info`.
pub const LOOKUP: Duration = Duration::from_secs(3);

/// How long opening the Zenoh session may take (connecting to `--remote`).
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// How long a remote command waits for its gateway's reply.
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(5);

/// A session error as a [`CliError`]: a bad `--remote` is bad input (2); a session that
/// cannot be opened (nothing answers at the endpoint) is no cell (3).
fn session_error(remote: &str, e: remote::SessionError) -> CliError {
    match e {
        remote::SessionError::BadRemote { .. } => CliError::Input(e.to_string()),
        remote::SessionError::Open(_) => {
            // Zenoh's text ends with where in its source it failed: not the user's business
            let text = e.to_string();
            let text = text.split("  at /").next().unwrap_or(&text).trim_end();
            CliError::NoCell(format!(
                "{text}: no gateway or Zenoh router answers at --remote \"{remote}\""
            ))
        }
    }
}

/// Opens a Zenoh client session for `--remote` `remote` (an endpoint or a configuration
/// file).
///
/// # Errors
/// A bad `--remote` (2), nothing answering there (3).
pub fn open_session(remote: &str) -> Result<zenoh::Session, CliError> {
    let config = remote::client_config(remote).map_err(|e| session_error(remote, e))?;
    // a host that drops the connection attempts would keep the TCP connect waiting for the
    // kernel's SYN retries (minutes): give up after OPEN_TIMEOUT (the thread ends with the
    // process)
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("zenoh-open".into())
        .spawn(move || {
            let _ = tx.send(remote::open(config));
        })
        .map_err(|e| CliError::Output(format!("cannot start the Zenoh session's thread: {e}")))?;
    match rx.recv_timeout(OPEN_TIMEOUT) {
        Ok(opened) => opened.map_err(|e| session_error(remote, e)),
        Err(_) => Err(CliError::NoCell(format!(
            "cannot open the Zenoh session: no answer at --remote \"{remote}\" within {} s (a \
             gateway or Zenoh router listening there, reachable from here?)",
            OPEN_TIMEOUT.as_secs()
        ))),
    }
}

/// The cells on the network: the names of the gateways' liveliness tokens, sorted.
///
/// # Errors
/// The query could not be sent (1).
pub fn cells(session: &zenoh::Session) -> Result<BTreeSet<String>, CliError> {
    let replies = session
        .liveliness()
        .get(remote::ALL_CELLS)
        .timeout(LOOKUP)
        .wait()
        .map_err(|e| CliError::Output(format!("cannot look up the cells on Zenoh: {e}")))?;
    let mut out = BTreeSet::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result()
            && let Some(cell) = remote::cell_of_token(sample.key_expr().as_str())
        {
            out.insert(cell.to_string());
        }
    }
    Ok(out)
}

/// The "no such cell" error of a remote: which name, which remote, which cells it has.
#[must_use]
pub fn no_remote_cell(name: &str, remote: &str, found: &BTreeSet<String>) -> CliError {
    let seen = if found.is_empty() {
        "no cell at all".to_string()
    } else {
        format!(
            "the cells there: {}",
            found.iter().cloned().collect::<Vec<_>>().join(", ")
        )
    };
    CliError::NoCell(format!(
        "no cell \"{name}\" on the Zenoh network of --remote \"{remote}\" (no gateway's \
         liveliness token {}; {seen}); run `dqcell gateway` on the cell's host (or pass --cell \
         NAME)",
        remote::liveliness_key(name)
    ))
}

/// Validates a cell name as locally.
fn check_cell_name(name: &str) -> Result<(), CliError> {
    bus::validate_cell_name(name).map_err(|reason| input(format!("--cell \"{name}\": {reason}")))
}

/// A cell's `@info` description: the gateway's JSON, read leniently (keys it may lack or
/// spell otherwise are looked up under their usual names; what is absent is not shown).
#[derive(Debug, Clone, PartialEq)]
pub struct Info {
    /// The JSON as received.
    pub json: Value,
}

/// One exported topic of an [`Info`].
#[derive(Debug, Clone, PartialEq)]
pub struct InfoTopic {
    /// The topic name.
    pub name: String,
    /// Its layout hash on the gateway's side.
    pub layout_hash: Option<u64>,
    /// The rate limit of the remote view (Hz), or its words (`"full"`).
    pub rate: Option<String>,
    /// Its type name on the gateway's side.
    pub type_name: Option<String>,
}

/// The keys a topic's rate limit may be under.
const RATE_KEYS: [&str; 5] = [
    "rate_hz",
    "rate",
    "max_rate_hz",
    "rate_limit_hz",
    "limit_hz",
];

fn first<'v>(v: &'v Value, keys: &[&str]) -> Option<&'v Value> {
    keys.iter().find_map(|k| v.get(*k).filter(|x| !x.is_null()))
}

fn as_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

fn as_hash(v: &Value) -> Option<u64> {
    match v {
        Value::String(s) => {
            let s = s.trim();
            let s = s.strip_prefix("0x").unwrap_or(s);
            bus::parse_hash(s).or_else(|| u64::from_str_radix(s, 16).ok())
        }
        Value::Number(n) => n.as_u64(),
        _ => None,
    }
}

fn as_rate(v: &Value) -> Option<String> {
    match v {
        Value::Number(n) => n.as_f64().map(|hz| {
            if hz > 0.0 {
                format!("{hz} Hz")
            } else {
                "full".to_string()
            }
        }),
        Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

impl Info {
    /// Parses the JSON text of an `@info` reply.
    ///
    /// # Errors
    /// Not JSON, or not an object.
    pub fn parse(text: &str) -> Result<Info, String> {
        let json: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        if !json.is_object() {
            return Err("not a JSON object".to_string());
        }
        Ok(Info { json })
    }

    /// The host the gateway runs on.
    #[must_use]
    pub fn host(&self) -> Option<String> {
        first(&self.json, &["host", "hostname"]).and_then(as_text)
    }

    /// The gateway's dqcell version.
    #[must_use]
    pub fn version(&self) -> Option<String> {
        first(&self.json, &["dqcell", "version", "dqcell_version"]).and_then(as_text)
    }

    /// Whether the gateway takes commands other than `hold`.
    #[must_use]
    pub fn allow_commands(&self) -> Option<bool> {
        first(&self.json, &["allow_commands", "commands_allowed"]).and_then(Value::as_bool)
    }

    /// The processes alive, with their pids where given.
    #[must_use]
    pub fn processes(&self) -> Option<Vec<(String, Option<i64>)>> {
        let v = first(&self.json, &["processes", "alive", "alive_processes"])?;
        let entry = |name: Option<String>, v: &Value| -> Option<(String, Option<i64>)> {
            if v.get("alive").and_then(Value::as_bool) == Some(false) {
                return None;
            }
            let name = name.or_else(|| first(v, &["name", "process"]).and_then(as_text))?;
            let pid = v.as_i64().or_else(|| v.get("pid").and_then(Value::as_i64));
            Some((name, pid))
        };
        match v {
            Value::Array(a) => Some(
                a.iter()
                    .filter_map(|p| match p {
                        Value::String(s) => Some((s.clone(), None)),
                        _ => entry(None, p),
                    })
                    .collect(),
            ),
            Value::Object(m) => Some(
                m.iter()
                    .filter(|(_, v)| v.as_bool() != Some(false))
                    .filter_map(|(k, v)| entry(Some(k.clone()), v))
                    .collect(),
            ),
            _ => None,
        }
    }

    /// The exported topics it lists.
    #[must_use]
    pub fn topics(&self) -> Vec<InfoTopic> {
        let Some(v) = first(&self.json, &["topics", "exported", "exported_topics"]) else {
            return Vec::new();
        };
        let entry = |name: Option<String>, v: &Value| -> Option<InfoTopic> {
            let name = name.or_else(|| first(v, &["name", "topic"]).and_then(as_text))?;
            Some(InfoTopic {
                name,
                layout_hash: first(v, &["layout_hash", "hash", "layout"]).and_then(as_hash),
                // a rate key that is null: the full rate
                rate: first(v, &RATE_KEYS).and_then(as_rate).or_else(|| {
                    RATE_KEYS
                        .iter()
                        .any(|k| v.get(*k).is_some_and(Value::is_null))
                        .then(|| "full".to_string())
                }),
                type_name: first(v, &["type", "type_name"]).and_then(as_text),
            })
        };
        match v {
            Value::Array(a) => a
                .iter()
                .filter_map(|t| match t {
                    Value::String(s) => Some(InfoTopic {
                        name: s.clone(),
                        layout_hash: None,
                        rate: None,
                        type_name: None,
                    }),
                    _ => entry(None, t),
                })
                .collect(),
            Value::Object(m) => m
                .iter()
                .filter_map(|(k, v)| entry(Some(k.clone()), v))
                .collect(),
            _ => Vec::new(),
        }
    }
}

/// Asks cell `cell`'s gateway for its `@info` description.
///
/// # Errors
/// No reply, an error reply, or not a JSON object: why.
pub fn query_info(session: &zenoh::Session, cell: &str) -> Result<Info, String> {
    let key = remote::info_key(cell);
    let replies = session
        .get(&key)
        .timeout(LOOKUP)
        .wait()
        .map_err(|e| format!("{key}: {e}"))?;
    let reply = replies
        .recv()
        .map_err(|_| format!("{key}: no reply within {} s", LOOKUP.as_secs()))?;
    match reply.result() {
        Ok(sample) => Info::parse(&text_of(sample.payload())).map_err(|e| format!("{key}: {e}")),
        Err(e) => Err(format!("{key}: {}", text_of(e.payload()))),
    }
}

fn text_of(bytes: &zenoh::bytes::ZBytes) -> String {
    String::from_utf8_lossy(&bytes.to_bytes()).into_owned()
}

/// A cell behind its gateway, over one Zenoh session.
pub struct RemoteCell {
    /// Says on standard error when the gateway's liveliness token goes and comes back.
    _watch: zenoh::pubsub::Subscriber<()>,
    session: zenoh::Session,
    remote: String,
    name: String,
    info: OnceCell<Option<Info>>,
}

impl RemoteCell {
    /// Opens a session for `remote` and checks that cell `name` has a gateway on the network.
    ///
    /// # Errors
    /// An invalid name or a bad `--remote` (2), no such cell there or nothing answering (3).
    pub fn open(remote: &str, name: &str) -> Result<RemoteCell, CliError> {
        check_cell_name(name)?;
        let session = open_session(remote)?;
        let found = cells(&session)?;
        if !found.contains(name) {
            return Err(no_remote_cell(name, remote, &found));
        }
        let cell = name.to_string();
        let watch = session
            .liveliness()
            .declare_subscriber(remote::liveliness_key(name))
            .callback(move |s: Sample| match s.kind() {
                zenoh::sample::SampleKind::Delete => eprintln!(
                    "cellctl: the gateway of cell \"{cell}\" left the network (its liveliness \
                     token is gone): nothing comes until it is back"
                ),
                zenoh::sample::SampleKind::Put => {
                    eprintln!("cellctl: the gateway of cell \"{cell}\" is back")
                }
            })
            .wait()
            .map_err(|e| CliError::Output(format!("cannot watch the gateway on Zenoh: {e}")))?;
        Ok(RemoteCell {
            _watch: watch,
            session,
            remote: remote.to_string(),
            name: name.to_string(),
            info: OnceCell::new(),
        })
    }

    /// The cell's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The gateway's description, asked for once; `None` if it gave none.
    #[must_use]
    pub fn info(&self) -> Option<&Info> {
        self.info
            .get_or_init(|| query_info(&self.session, &self.name).ok())
            .as_ref()
    }

    /// The cell host's offset from its `CLOCK_MONOTONIC` to UTC, from the gateway's
    /// description (`clock.monotonic_to_utc_offset_ns`, `clock.uncertainty_ns`); `None` when it
    /// gives none (or a negative one: a wall clock never set).
    #[must_use]
    pub fn utc_offset(&self) -> Option<super::record_cmd::UtcOffset> {
        let clock = self.info()?.json.get("clock")?;
        let ns = clock.get("monotonic_to_utc_offset_ns")?.as_u64()?;
        let uncertainty_ns = clock
            .get("uncertainty_ns")
            .and_then(Value::as_u64)
            .unwrap_or(0);
        Some(super::record_cmd::UtcOffset {
            ns,
            uncertainty_ns,
            from_gateway: true,
        })
    }

    /// True iff the gateway's description lists process `p` as alive; `None` when it lists
    /// none.
    #[must_use]
    pub fn has_process(&self, p: Process) -> Option<bool> {
        let processes = self.info()?.processes()?;
        Some(processes.iter().any(|(name, _)| name == p.name()))
    }

    /// A subscriber of topic `T`.
    ///
    /// # Errors
    /// A topic that never leaves the host (2); Zenoh refused the subscriber (1).
    pub fn subscriber<T: Topic>(&self) -> Result<RemoteSubscriber<T>, CliError> {
        if !remote::exportable(T::NAME) {
            return Err(never_exported(T::NAME));
        }
        RemoteSubscriber::declare(&self.session, &self.name)
    }

    /// A subscriber of topic `name`, type-erased; one that gives nothing (said on standard
    /// error) for a topic that never leaves the host.
    ///
    /// # Errors
    /// An unknown topic (2); Zenoh refused the subscriber (1).
    pub fn subscribe_any(&self, name: &str) -> Result<Box<dyn Poll>, CliError> {
        if bus::TOPICS.iter().any(|t| t.name == name) && !remote::exportable(name) {
            eprintln!("cellctl: {}", never_exported(name));
            return Ok(Box::new(Nothing));
        }
        crate::with_topic!(name, T => {
            let sub = RemoteSubscriber::<T>::declare(&self.session, &self.name)?;
            Ok(Box::new(RemotePort(sub)) as Box<dyn Poll>)
        }, _ => Err(input(format!("unknown topic \"{name}\"; the topics are: {}", topic_names()))))
    }

    /// Sends message `msg` (stamped now, sequence 1) as a command on its topic to the cell's
    /// gateway and returns the gateway's reply text. `what` names it in messages.
    ///
    /// # Errors
    /// The gateway refused it (2, "refused remotely: ..."); no gateway of the cell answered
    /// within [`COMMAND_TIMEOUT`] (3); the query could not be sent (1).
    pub fn command<T: Topic>(&self, msg: &mut T, what: &str) -> Result<String, CliError> {
        *msg.header_mut() = bus::Header::now(1, true);
        let key = remote::command_key(&self.name, T::NAME);
        let attachment = remote::Attachment::of(msg).to_bytes().to_vec();
        let replies = self
            .session
            .get(&key)
            .payload(msg.to_bytes())
            .attachment(attachment)
            .timeout(COMMAND_TIMEOUT)
            .wait()
            .map_err(|e| CliError::Output(format!("{what} not sent: {key}: {e}")))?;
        match replies.recv() {
            Ok(reply) => match reply.result() {
                Ok(sample) => Ok(text_of(sample.payload())),
                Err(e) => Err(input(format!(
                    "{what} refused remotely: {} (cell \"{}\", gateway at --remote \"{}\")",
                    text_of(e.payload()),
                    self.name,
                    self.remote
                ))),
            },
            Err(_) => Err(CliError::NoCell(format!(
                "{what} not sent: no gateway of cell \"{}\" answered {key} on --remote \"{}\" \
                 within {} s",
                self.name,
                self.remote,
                COMMAND_TIMEOUT.as_secs()
            ))),
        }
    }
}

/// Sends command `msg` to cell `cell` through `--remote` `remote` and prints what the gateway
/// said, as the local command prints what it sent.
///
/// # Errors
/// As [`RemoteCell::open`] and [`RemoteCell::command`]; standard output failed (1).
pub fn send<T: Topic>(remote: &str, cell: &str, mut msg: T, what: &str) -> Result<(), CliError> {
    let r = RemoteCell::open(remote, cell)?;
    let said = r.command(&mut msg, what)?;
    emit(&format!(
        "{what} sent to cell \"{cell}\" through its gateway (--remote \"{remote}\"): {said}"
    ))?;
    Ok(())
}

fn never_exported(name: &str) -> CliError {
    input(format!(
        "topic \"{name}\" never leaves the cell's host (remote::NEVER_EXPORTED: {}): it cannot \
         be read over --remote",
        remote::NEVER_EXPORTED.join(", ")
    ))
}

/// Samples of one key that were not taken, and why the first was not.
#[derive(Debug, Default)]
struct Skipped {
    count: u64,
    first: Option<String>,
}

impl Skipped {
    fn see(&mut self, key: &str, e: &remote::DecodeError) {
        self.count += 1;
        if self.first.is_none() {
            let why = e.to_string();
            eprintln!("cellctl: {key}: {why}; such samples are skipped (said once, counted)");
            self.first = Some(why);
        }
    }
}

/// A Zenoh subscriber of one topic of a remote cell: a ring of [`bus::CLIENT_BUFFER`] samples
/// (the oldest dropped when full), decoded with [`remote::decode`] when polled.
pub struct RemoteSubscriber<T: Topic> {
    port: zenoh::pubsub::Subscriber<RingChannelHandler<Sample>>,
    key: String,
    skipped: Skipped,
    _topic: PhantomData<T>,
}

impl<T: Topic> RemoteSubscriber<T> {
    fn declare(session: &zenoh::Session, cell: &str) -> Result<Self, CliError> {
        let key = remote::topic_key(cell, T::NAME);
        let port = session
            .declare_subscriber(key.clone())
            .with(RingChannel::new(bus::CLIENT_BUFFER))
            .wait()
            .map_err(|e| CliError::Output(format!("cannot subscribe to {key} on Zenoh: {e}")))?;
        Ok(RemoteSubscriber {
            port,
            key,
            skipped: Skipped::default(),
            _topic: PhantomData,
        })
    }

    /// Calls `f` on every pending message, oldest first; returns how many.
    ///
    /// # Errors
    /// The session is gone (1).
    pub fn for_each(&mut self, mut f: impl FnMut(&T)) -> Result<usize, CliError> {
        let mut n = 0;
        loop {
            match self.port.try_recv() {
                Ok(Some(sample)) => {
                    let payload = sample.payload().to_bytes();
                    let attachment = sample.attachment().map(|a| a.to_bytes());
                    match remote::decode::<T>(&payload, attachment.as_deref()) {
                        Ok(m) => {
                            f(&m);
                            n += 1;
                        }
                        Err(e) => self.skipped.see(&self.key, &e),
                    }
                }
                Ok(None) => return Ok(n),
                Err(e) => {
                    return Err(CliError::Output(format!(
                        "the Zenoh subscriber of {} failed: {e}",
                        self.key
                    )));
                }
            }
        }
    }

    /// Takes every pending message and returns the newest.
    ///
    /// # Errors
    /// As [`RemoteSubscriber::for_each`].
    pub fn latest(&mut self) -> Result<Option<T>, CliError> {
        let mut newest = None;
        self.for_each(|m| newest = Some(*m))?;
        Ok(newest)
    }
}

impl<T: Topic> Drop for RemoteSubscriber<T> {
    fn drop(&mut self) {
        if self.skipped.count > 1
            && let Some(why) = &self.skipped.first
        {
            eprintln!(
                "cellctl: {}: {} samples skipped ({why})",
                self.key, self.skipped.count
            );
        }
    }
}

struct RemotePort<T: Topic>(RemoteSubscriber<T>);

impl<T: Topic + Decode + Stream + Send> Poll for RemotePort<T> {
    fn poll(&mut self, out: &mut Vec<Box<dyn AnyMessage>>) -> Result<usize, CliError> {
        self.0.for_each(|m| out.push(Box::new(*m)))
    }
}

/// The subscriber of a topic that never comes.
struct Nothing;

impl Poll for Nothing {
    fn poll(&mut self, _: &mut Vec<Box<dyn AnyMessage>>) -> Result<usize, CliError> {
        Ok(0)
    }
}

/// What `list` counted of one topic of one cell.
#[derive(Debug, Default, Clone, Copy)]
struct Count {
    received: u64,
    foreign: u64,
    hash: Option<u64>,
}

/// `cellctl --remote ... list`: every cell on the network (or only `cell`), each with its
/// gateway's description and the topics' rates measured over `window`.
///
/// # Errors
/// A bad `--remote` or cell name (2); no cell (3); standard output failed (1).
pub fn list(remote: &str, cell: Option<&str>, window: Duration) -> Result<(), CliError> {
    if let Some(c) = cell {
        check_cell_name(c)?;
    }
    let session = open_session(remote)?;
    let found = cells(&session)?;
    let chosen: Vec<String> = match cell {
        Some(c) if found.contains(c) => vec![c.to_string()],
        Some(c) => return Err(no_remote_cell(c, remote, &found)),
        None if found.is_empty() => {
            return Err(CliError::NoCell(format!(
                "no cell on the Zenoh network of --remote \"{remote}\" (no gateway's liveliness \
                 token {}); run `dqcell gateway` on the cell's host",
                remote::ALL_CELLS
            )));
        }
        None => found.into_iter().collect(),
    };
    let counts: Arc<Mutex<BTreeMap<(String, String), Count>>> = Arc::default();
    let mut subs = Vec::with_capacity(chosen.len());
    for c in &chosen {
        let counts = Arc::clone(&counts);
        let cell = c.clone();
        let sub = session
            .declare_subscriber(remote::cell_topics(c))
            .callback(move |s: Sample| {
                let Some(topic) = remote::topic_of_key(&cell, s.key_expr().as_str()) else {
                    return;
                };
                let hash = s
                    .attachment()
                    .and_then(|a| remote::Attachment::from_bytes(&a.to_bytes()))
                    .map(|a| a.layout_hash);
                let ours = bus::TOPICS
                    .iter()
                    .find(|t| t.name == topic)
                    .map(|t| t.layout_hash);
                if let Ok(mut m) = counts.lock() {
                    let e = m.entry((cell.clone(), topic.to_string())).or_default();
                    e.received += 1;
                    if hash != ours || hash.is_none() {
                        e.foreign += 1;
                    }
                    e.hash = hash.or(e.hash);
                }
            })
            .wait()
            .map_err(|e| CliError::Output(format!("cannot subscribe on Zenoh: {e}")))?;
        subs.push(sub);
    }
    let infos: Vec<Result<Info, String>> = chosen.iter().map(|c| query_info(&session, c)).collect();
    let start = Instant::now();
    while start.elapsed() < window && !super::stopped() {
        std::thread::sleep(POLL.max(Duration::from_millis(20)));
    }
    drop(subs);
    let seconds = start.elapsed().as_secs_f64().max(1e-9);
    let counts = counts.lock().map(|m| m.clone()).unwrap_or_default();
    let mut lines = Vec::new();
    for (k, (c, info)) in chosen.iter().zip(&infos).enumerate() {
        if k > 0 {
            lines.push(String::new());
        }
        lines.extend(cell_lines(c, remote, info, &counts, seconds));
    }
    for l in lines {
        if !emit(&l)? {
            break;
        }
    }
    Ok(())
}

fn cell_lines(
    cell: &str,
    remote: &str,
    info: &Result<Info, String>,
    counts: &BTreeMap<(String, String), Count>,
    seconds: f64,
) -> Vec<String> {
    let row = |topic: &str, type_name: &str, limit: &str, layout: &str, rate: &str| {
        format!("{topic:<20} {type_name:<34} {limit:>9} {layout:>8} {rate:>14}")
    };
    let described = info.as_ref().map(Info::topics).unwrap_or_default();
    let mut lines = vec![
        format!(
            "cell \"{cell}\": keys {}/<topic> over Zenoh (--remote \"{remote}\"), rates over \
             {seconds:.1} s",
            remote::liveliness_key(cell)
        ),
        row("TOPIC", "TYPE", "LIMIT", "LAYOUT", "RATE"),
    ];
    let count_of = |t: &str| counts.get(&(cell.to_string(), t.to_string())).copied();
    let layout = |ours: Option<u64>, described: Option<&InfoTopic>, count: Option<Count>| {
        let theirs = count
            .and_then(|c| c.hash)
            .or_else(|| described.and_then(|d| d.layout_hash));
        match (ours, theirs) {
            (_, None) => "-",
            (Some(o), Some(t)) if o == t && count.is_none_or(|c| c.foreign == 0) => "ok",
            _ => "FOREIGN",
        }
    };
    for t in &bus::TOPICS {
        let d = described.iter().find(|d| d.name == t.name);
        let count = count_of(t.name);
        let line = if !remote::exportable(t.name) {
            row(t.name, t.type_name, "-", "-", "never exported")
        } else if d.is_none() && count.is_none() {
            row(t.name, t.type_name, "-", "-", "absent")
        } else {
            let received = count.map_or(0, |c| c.received);
            row(
                t.name,
                t.type_name,
                d.and_then(|d| d.rate.as_deref()).unwrap_or("-"),
                layout(Some(t.layout_hash), d, count),
                &format!("{:.1} Hz", received as f64 / seconds),
            )
        };
        lines.push(line);
    }
    // what the gateway exports that this cellctl does not know (a newer dqcell)
    let mut unknown: BTreeSet<String> = described
        .iter()
        .map(|d| d.name.clone())
        .filter(|n| !bus::TOPICS.iter().any(|t| t.name == n))
        .collect();
    unknown.extend(
        counts
            .keys()
            .filter(|(c, t)| c == cell && !bus::TOPICS.iter().any(|x| x.name == t))
            .map(|(_, t)| t.clone()),
    );
    for name in &unknown {
        let d = described.iter().find(|d| &d.name == name);
        let count = count_of(name);
        let type_name = d.and_then(|d| d.type_name.as_deref()).unwrap_or("?");
        lines.push(row(
            name,
            &format!("{type_name} (unknown here)"),
            d.and_then(|d| d.rate.as_deref()).unwrap_or("-"),
            layout(None, d, count),
            &format!("{:.1} Hz", count.map_or(0, |c| c.received) as f64 / seconds),
        ));
    }
    match info {
        Ok(info) => {
            let mut about = Vec::new();
            if let Some(h) = info.host() {
                about.push(format!("host {h}"));
            }
            if let Some(v) = info.version() {
                about.push(format!("dqcell {v}"));
            }
            if let Some(a) = info.allow_commands() {
                about.push(if a {
                    "remote commands allowed".to_string()
                } else {
                    "remote commands: hold only".to_string()
                });
            }
            if !about.is_empty() {
                lines.push(format!("gateway: {}", about.join(", ")));
            }
            if let Some(p) = info.processes() {
                let alive: Vec<String> = p
                    .iter()
                    .map(|(name, pid)| match pid {
                        Some(pid) => format!("{name} (pid {pid})"),
                        None => name.clone(),
                    })
                    .collect();
                lines.push(format!(
                    "processes alive: {} ({})",
                    alive.join(", "),
                    alive.len()
                ));
            }
        }
        Err(why) => lines.push(format!("gateway: no description ({why})")),
    }
    lines
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn info_is_read_leniently() {
        let hash = bus::format_hash(bus::TOPICS[3].layout_hash);
        let i = Info::parse(&format!(
            r#"{{"cell": "lwr", "host": "bazar", "version": "0.1.0", "allow_commands": false,
                "processes": [{{"name": "servo", "pid": 12}}, "sim", {{"name": "x", "alive": false}}],
                "topics": [{{"name": "state", "layout_hash": "{hash}", "rate_hz": 100}},
                           {{"topic": "status", "rate": "full"}}, "wrench"]}}"#
        ))
        .unwrap();
        assert_eq!(i.host().as_deref(), Some("bazar"));
        assert_eq!(i.version().as_deref(), Some("0.1.0"));
        assert_eq!(i.allow_commands(), Some(false));
        assert_eq!(
            i.processes().unwrap(),
            vec![("servo".to_string(), Some(12)), ("sim".to_string(), None)]
        );
        let t = i.topics();
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].layout_hash, Some(bus::TOPICS[3].layout_hash));
        assert_eq!(t[0].rate.as_deref(), Some("100 Hz"));
        assert_eq!(t[1].name, "status");
        assert_eq!(t[1].rate.as_deref(), Some("full"));
        // objects keyed by name work as well; what is absent is absent
        let i = Info::parse(
            r#"{"processes": {"servo": {"pid": 3}, "sim": false}, "topics": {"state": {"hash": 5}}}"#,
        )
        .unwrap();
        assert_eq!(i.processes().unwrap(), vec![("servo".to_string(), Some(3))]);
        assert_eq!(i.topics()[0].layout_hash, Some(5));
        assert_eq!(i.host(), None);
        // the gateway's shape: "dqcell" is the version, a null rate is the full rate
        let i = Info::parse(
            r#"{ "cell": "lwr", "host": "servo-pc", "dqcell": "0.1.0",
              "processes": [{ "name": "servo", "pid": 4242, "executable": "dqcell" }],
              "topics": [{ "name": "state", "key": "dqcell/lwr/state", "type": "dqcell::RobotState/v1",
                           "size": 1024, "layout_hash": "0123456789abcdef", "rate_hz": 100.0 },
                         { "name": "status", "rate_hz": null }],
              "allow_commands": false, "commands": ["operator"], "ros": { "enabled": false } }"#,
        )
        .unwrap();
        assert_eq!(i.version().as_deref(), Some("0.1.0"));
        assert_eq!(
            i.processes().unwrap(),
            vec![("servo".to_string(), Some(4242))]
        );
        let t = i.topics();
        assert_eq!(t[0].layout_hash, Some(0x0123_4567_89ab_cdef));
        assert_eq!(t[0].rate.as_deref(), Some("100 Hz"));
        assert_eq!(t[0].type_name.as_deref(), Some("dqcell::RobotState/v1"));
        assert_eq!(t[1].rate.as_deref(), Some("full"));
        assert!(Info::parse("[1]").is_err());
        assert!(Info::parse("nope").is_err());
    }

    #[test]
    fn a_cell_listed_remotely_marks_foreign_layouts_and_the_never_exported() {
        let info = Info::parse(
            r#"{"host": "h", "processes": ["servo"], "topics": [{"name": "state", "rate_hz": 100},
                {"name": "newer/topic", "type": "dqcell::Newer/v1"}]}"#,
        )
        .unwrap();
        let mut counts = BTreeMap::new();
        counts.insert(
            ("c".to_string(), "state".to_string()),
            Count {
                received: 50,
                foreign: 0,
                hash: Some(bus::TOPICS[3].layout_hash),
            },
        );
        counts.insert(
            ("c".to_string(), "status".to_string()),
            Count {
                received: 10,
                foreign: 10,
                hash: Some(1),
            },
        );
        let lines = cell_lines("c", "tcp/h:7447", &Ok(info), &counts, 0.5);
        let find = |t: &str| {
            lines
                .iter()
                .find(|l| l.split_whitespace().next() == Some(t))
                .unwrap()
                .clone()
        };
        assert!(find("state").contains("100 Hz") && find("state").contains("ok"));
        assert!(find("state").ends_with("100.0 Hz"), "{}", find("state"));
        assert!(find("status").contains("FOREIGN") && find("status").ends_with("20.0 Hz"));
        assert!(find("robot/command").ends_with("never exported"));
        assert!(find("goal").ends_with("absent"));
        assert!(find("newer/topic").contains("dqcell::Newer/v1 (unknown here)"));
        assert!(lines.iter().any(|l| l == "processes alive: servo (1)"));
        assert!(lines.iter().any(|l| l == "gateway: host h"));
    }
}
