//! The cell beyond one host (issue 17): what the gateway (`dqcell gateway`, the only process
//! that talks to Zenoh) and a remote client (`cellctl --remote`) agree on. The real-time loops
//! never leave the host; this is the non-real-time view of the cell, carried by Zenoh.
//!
//! # The native view
//!
//! - Every exported topic is put on [`topic_key`] `dqcell/<cell>/<topic>` (`dqcell/lwr/state`,
//!   `dqcell/lwr/servo/status`), the payload the message's exact bytes ([`bus::Wire`]), the
//!   attachment an [`Attachment`] (layout hash, sequence, timestamp: 24 bytes).
//! - [`NEVER_EXPORTED`] never leaves the host, whatever the configuration says.
//! - A gateway declares the liveliness token [`liveliness_key`] `dqcell/<cell>` while it runs;
//!   `liveliness().get(`[`ALL_CELLS`]`)` lists the cells on the network.
//! - [`info_key`] `dqcell/<cell>/@info` is a queryable answering a JSON description of the cell
//!   (its processes and exported topics), for `cellctl --remote list`.
//!
//! # Commands
//!
//! A remote command is a query on [`command_key`] `dqcell/<cell>/@command/<topic>` for a topic of
//! [`COMMAND_TOPICS`], its payload the message's bytes and its attachment an [`Attachment`]
//! (the gateway refuses a layout hash that is not its own). The gateway answers with one reply:
//! `Ok` with a UTF-8 text saying what was done, or an error reply whose UTF-8 text is the
//! refusal (`cellctl` prints it and exits 2). `hold` ([`bus::OperatorCommand::HOLD`]) is always
//! accepted; everything else only when the gateway's `allow_commands` is on, and then through
//! the same validation as a local `cellctl`.
//!
//! `@` chunks are verbatim in Zenoh: a subscriber of `dqcell/**` does not match them, so the
//! queryables are never mistaken for topics.

use std::fmt;
use std::path::Path;

/// The first chunk of every key of the native view.
pub const PREFIX: &str = "dqcell";

/// The topics that never leave the host: the robot link's raw traffic, the sensor's raw
/// samples and the supervisor's word to the servo. A gateway neither exports them nor accepts
/// them, and its Zenoh access control denies their keys as well.
/// (One list, [`bus::NEVER_EXPORTED`], so that the configuration refuses a rate for them too.)
pub const NEVER_EXPORTED: [&str; 4] = bus::NEVER_EXPORTED;

/// The topics a remote client may send on, through the gateway's [`command_key`] queryables.
pub const COMMAND_TOPICS: [&str; 3] = ["goal", "operator", "sim/push"];

/// The liveliness key expression that matches every cell's token.
pub const ALL_CELLS: &str = "dqcell/*";

/// True iff topic `name` may leave the host.
#[must_use]
pub fn exportable(name: &str) -> bool {
    !NEVER_EXPORTED.contains(&name)
}

/// The key of topic `topic` of cell `cell`: `dqcell/<cell>/<topic>`.
#[must_use]
pub fn topic_key(cell: &str, topic: &str) -> String {
    format!("{PREFIX}/{cell}/{topic}")
}

/// The key expression matching every topic of cell `cell`: `dqcell/<cell>/**`.
#[must_use]
pub fn cell_topics(cell: &str) -> String {
    format!("{PREFIX}/{cell}/**")
}

/// The topic of a native-view key of cell `cell` (`dqcell/lwr/servo/status` -> `servo/status`);
/// `None` for another cell's key or a key outside the view.
#[must_use]
pub fn topic_of_key<'k>(cell: &str, key: &'k str) -> Option<&'k str> {
    let rest = key.strip_prefix(PREFIX)?.strip_prefix('/')?;
    let rest = rest.strip_prefix(cell)?.strip_prefix('/')?;
    (!rest.is_empty() && !rest.starts_with('@')).then_some(rest)
}

/// A gateway's liveliness token: `dqcell/<cell>`.
#[must_use]
pub fn liveliness_key(cell: &str) -> String {
    format!("{PREFIX}/{cell}")
}

/// The cell of a liveliness token's key (`dqcell/lwr` -> `lwr`).
#[must_use]
pub fn cell_of_token(key: &str) -> Option<&str> {
    let cell = key.strip_prefix(PREFIX)?.strip_prefix('/')?;
    (!cell.is_empty() && !cell.contains('/')).then_some(cell)
}

/// The queryable that describes cell `cell`: `dqcell/<cell>/@info`.
#[must_use]
pub fn info_key(cell: &str) -> String {
    format!("{PREFIX}/{cell}/@info")
}

/// The queryable that takes a command on topic `topic` of cell `cell`:
/// `dqcell/<cell>/@command/<topic>`.
#[must_use]
pub fn command_key(cell: &str, topic: &str) -> String {
    format!("{PREFIX}/{cell}/@command/{topic}")
}

/// The topic of a command key of cell `cell`.
#[must_use]
pub fn topic_of_command_key<'k>(cell: &str, key: &'k str) -> Option<&'k str> {
    let rest = key.strip_prefix(PREFIX)?.strip_prefix('/')?;
    let rest = rest.strip_prefix(cell)?.strip_prefix("/@command/")?;
    (!rest.is_empty()).then_some(rest)
}

/// What travels beside a message's bytes: the topic's layout hash (a reader refuses a message
/// of another layout), and the header's sequence and timestamp (so that a reader can count
/// losses without decoding). 24 bytes, each field little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// [`bus::Topic::LAYOUT_HASH`] of the message's type.
    pub layout_hash: u64,
    /// The message header's sequence.
    pub sequence: u64,
    /// The message header's timestamp, `CLOCK_MONOTONIC` ns of the cell's host.
    pub timestamp_ns: u64,
}

impl Attachment {
    /// Its length in bytes.
    pub const LEN: usize = 24;

    /// The attachment of message `m`.
    #[must_use]
    pub fn of<T: bus::Topic>(m: &T) -> Self {
        let h = m.header();
        Self {
            layout_hash: T::LAYOUT_HASH,
            sequence: h.sequence,
            timestamp_ns: h.timestamp_ns,
        }
    }

    /// Its bytes.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; Self::LEN] {
        let mut out = [0; Self::LEN];
        out[..8].copy_from_slice(&self.layout_hash.to_le_bytes());
        out[8..16].copy_from_slice(&self.sequence.to_le_bytes());
        out[16..].copy_from_slice(&self.timestamp_ns.to_le_bytes());
        out
    }

    /// From its bytes; `None` unless exactly [`Self::LEN`] long.
    #[must_use]
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let b: &[u8; Self::LEN] = bytes.try_into().ok()?;
        let word = |i: usize| {
            let mut w = [0; 8];
            w.copy_from_slice(&b[i..i + 8]);
            u64::from_le_bytes(w)
        };
        Some(Self {
            layout_hash: word(0),
            sequence: word(8),
            timestamp_ns: word(16),
        })
    }
}

/// Why a received native-view message was not taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// No attachment, or not [`Attachment::LEN`] bytes.
    MissingAttachment,
    /// The sender's layout of the topic is not this program's (a different dqcell version).
    LayoutMismatch {
        /// The sender's hash.
        theirs: u64,
        /// This program's.
        ours: u64,
    },
    /// The payload is not one message long.
    WrongLength {
        /// Bytes received.
        got: usize,
        /// Bytes of one message.
        expected: usize,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MissingAttachment => f.write_str("no dqcell attachment (24 bytes) on the sample"),
            Self::LayoutMismatch { theirs, ours } => write!(
                f,
                "layout hash {} on the network, {} here: the gateway runs another dqcell version",
                bus::format_hash(*theirs),
                bus::format_hash(*ours)
            ),
            Self::WrongLength { got, expected } => {
                write!(f, "{got} payload bytes, one message is {expected}")
            }
        }
    }
}

impl std::error::Error for DecodeError {}

/// Decodes a native-view message of type `T` from its payload and attachment bytes.
///
/// # Errors
/// As [`DecodeError`].
pub fn decode<T: bus::Topic>(payload: &[u8], attachment: Option<&[u8]>) -> Result<T, DecodeError> {
    let a = attachment
        .and_then(Attachment::from_bytes)
        .ok_or(DecodeError::MissingAttachment)?;
    if a.layout_hash != T::LAYOUT_HASH {
        return Err(DecodeError::LayoutMismatch {
            theirs: a.layout_hash,
            ours: T::LAYOUT_HASH,
        });
    }
    T::from_bytes(payload).ok_or(DecodeError::WrongLength {
        got: payload.len(),
        expected: core::mem::size_of::<T>(),
    })
}

/// Why a Zenoh session could not be configured or opened.
#[derive(Debug)]
pub enum SessionError {
    /// `--remote` is neither an endpoint (`tcp/HOST:PORT`, `tls/HOST:PORT`) nor a readable
    /// Zenoh configuration file.
    BadRemote {
        /// What was given.
        given: String,
        /// Why it is not usable.
        reason: String,
    },
    /// Zenoh refused the configuration or could not open the session.
    Open(String),
}

impl fmt::Display for SessionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadRemote { given, reason } => write!(
                f,
                "--remote \"{given}\": {reason} (give an endpoint such as tcp/192.168.10.2:7447, \
                 or a Zenoh configuration file)"
            ),
            Self::Open(m) => write!(f, "cannot open the Zenoh session: {m}"),
        }
    }
}

impl std::error::Error for SessionError {}

/// True iff `text` looks like a Zenoh endpoint (`<protocol>/<address>`, protocol `tcp` or
/// `tls`).
#[must_use]
pub fn is_endpoint(text: &str) -> bool {
    ["tcp/", "tls/"]
        .iter()
        .any(|p| text.strip_prefix(p).is_some_and(|rest| rest.contains(':')))
}

/// The Zenoh configuration of a remote client: `remote` is an endpoint (a client session
/// connected to it, multicast scouting off, so that exactly that gateway or router is used) or
/// the path of a Zenoh configuration file (taken as it is).
///
/// # Errors
/// [`SessionError::BadRemote`].
pub fn client_config(remote: &str) -> Result<zenoh::Config, SessionError> {
    let bad = |reason: String| SessionError::BadRemote {
        given: remote.to_owned(),
        reason,
    };
    if is_endpoint(remote) {
        let mut c = zenoh::Config::default();
        let endpoint = format!("[\"{}\"]", remote.replace('"', ""));
        c.insert_json5("mode", "\"client\"")
            .and_then(|()| c.insert_json5("connect/endpoints", &endpoint))
            .and_then(|()| c.insert_json5("scouting/multicast/enabled", "false"))
            .map_err(|e| bad(e.to_string()))?;
        return Ok(c);
    }
    let path = Path::new(remote);
    if !path.is_file() {
        return Err(bad(
            "not an endpoint and no such configuration file".to_owned()
        ));
    }
    zenoh::Config::from_file(path).map_err(|e| bad(e.to_string()))
}

/// Opens a Zenoh session with configuration `config` (blocking).
///
/// # Errors
/// [`SessionError::Open`].
pub fn open(config: zenoh::Config) -> Result<zenoh::Session, SessionError> {
    use zenoh::Wait;
    zenoh::open(config)
        .wait()
        .map_err(|e| SessionError::Open(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip() {
        assert_eq!(topic_key("lwr", "servo/status"), "dqcell/lwr/servo/status");
        assert_eq!(
            topic_of_key("lwr", "dqcell/lwr/servo/status"),
            Some("servo/status")
        );
        assert_eq!(topic_of_key("lwr", "dqcell/lwr2/state"), None);
        assert_eq!(topic_of_key("lwr", "dqcell/lwr/@info"), None);
        assert_eq!(cell_of_token(&liveliness_key("bazar")), Some("bazar"));
        assert_eq!(cell_of_token("dqcell/a/b"), None);
        assert_eq!(
            topic_of_command_key("lwr", &command_key("lwr", "sim/push")),
            Some("sim/push")
        );
    }

    #[test]
    fn never_exported_are_topics_and_commands_are_not_among_them() {
        for name in NEVER_EXPORTED {
            assert!(bus::TOPICS.iter().any(|t| t.name == name), "{name}");
            assert!(!exportable(name));
        }
        for name in COMMAND_TOPICS {
            assert!(bus::TOPICS.iter().any(|t| t.name == name), "{name}");
            assert!(exportable(name));
        }
        assert!(exportable("state"));
    }

    #[test]
    fn attachment_round_trips_and_checks_the_layout() {
        let mut s = bus::RobotState::default();
        *bus::Topic::header_mut(&mut s) = bus::Header::new(7, 11, true);
        let a = Attachment::of(&s);
        assert_eq!(Attachment::from_bytes(&a.to_bytes()), Some(a));
        assert_eq!(Attachment::from_bytes(&a.to_bytes()[1..]), None);
        let payload = bus::Wire::to_bytes(&s);
        assert_eq!(
            decode::<bus::RobotState>(&payload, Some(&a.to_bytes())),
            Ok(s)
        );
        assert_eq!(
            decode::<bus::RobotState>(&payload, None),
            Err(DecodeError::MissingAttachment)
        );
        let mut other = a;
        other.layout_hash ^= 1;
        assert!(matches!(
            decode::<bus::RobotState>(&payload, Some(&other.to_bytes())),
            Err(DecodeError::LayoutMismatch { .. })
        ));
        assert!(matches!(
            decode::<bus::RobotState>(&payload[2..], Some(&a.to_bytes())),
            Err(DecodeError::WrongLength { .. })
        ));
    }

    #[test]
    fn remote_is_an_endpoint_or_a_file() {
        assert!(is_endpoint("tcp/10.0.0.2:7447"));
        assert!(is_endpoint("tls/host:7447"));
        assert!(!is_endpoint("udp/10.0.0.2:7447"));
        assert!(!is_endpoint("tcp/"));
        assert!(client_config("tcp/127.0.0.1:7447").is_ok());
        let e = client_config("/no/such/file.json5")
            .err()
            .map(|e| e.to_string());
        assert!(e.is_some_and(|m| m.contains("/no/such/file.json5")));
    }
}
