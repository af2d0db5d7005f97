//! `[gateway]`: the Zenoh gateway (`dqcell gateway`), the cell's non-real-time view beyond the
//! host (`docs/operations.md`, The gateway). Off by default; when on, it listens and connects
//! only where this section says, on one interface that is never the robot's or the sensor's,
//! exports each topic at its rate, and takes commands only when `allow_commands` is on.

use std::collections::BTreeMap;
use std::net::IpAddr;

use serde::Deserialize;

/// The port of Zenoh's default endpoints.
pub const DEFAULT_PORT: u16 = 7447;

/// The state's default rate in the remote view (Hz): the servo's 1 kHz is for the host.
pub const DEFAULT_STATE_RATE_HZ: f64 = 100.0;

/// The highest rate limit a topic may be given (Hz); above it, say `"full"`.
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// The highest ROS domain id (`ROS_DOMAIN_ID`): ROS 2's range, 0 to 232.
pub const MAX_DOMAIN_ID: u32 = 232;

/// `[gateway]`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatewaySection {
    /// Whether `dqcell up` (and the systemd unit) run the gateway.
    #[serde(default)]
    pub enabled: bool,
    /// The network interface the gateway may use: an address of this host (its endpoints
    /// listen on it, its connections leave from it) or an interface's name (`eth1`; every
    /// endpoint is bound to it, Zenoh's `#iface=`). Never the FRI's or the Net F/T's.
    #[serde(default)]
    pub interface: Option<String>,
    /// The Zenoh endpoints it listens on (`tcp/ADDRESS:PORT`, `tls/ADDRESS:PORT`); unset:
    /// port 7447 on the interface (on `127.0.0.1` without one: nothing leaves the host).
    #[serde(default)]
    pub listen: Option<Vec<String>>,
    /// The Zenoh endpoints it connects to (a router's, `tcp/HOST:PORT`); none by default.
    #[serde(default)]
    pub connect: Vec<String>,
    /// The rate limit of each topic in the remote view (Hz; `0` or `"full"`: every message).
    /// Unset topics: the state at 100 Hz, the others in full.
    #[serde(default)]
    pub rates: BTreeMap<String, Rate>,
    /// Whether commands are taken from the network beyond a hold (a hold always is).
    #[serde(default)]
    pub allow_commands: bool,
    /// A Zenoh configuration file (JSON5) for everything this section does not set; the
    /// endpoints, the scouting and the access control are this section's.
    #[serde(default)]
    pub zenoh_config: Option<String>,
    /// `[gateway.ros]`.
    #[serde(default)]
    pub ros: RosSection,
    /// `[gateway.tls]`: needed by `tls/` endpoints.
    #[serde(default)]
    pub tls: Option<TlsSection>,
}

/// A topic's rate limit in `[gateway.rates]`: a number of Hz, or `"full"`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Rate {
    /// Hz (`0`: full).
    Hz(f64),
    /// A word: only `"full"` is one.
    Word(String),
}

/// `[gateway.ros]`: the ROS 2 view (`rmw_zenoh`'s keys, CDR payloads).
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosSection {
    /// Whether the gateway also publishes the ROS 2 view.
    #[serde(default)]
    pub enabled: bool,
    /// The ROS 2 distribution of the machines that read it.
    #[serde(default)]
    pub distro: RosDistro,
    /// `ROS_DOMAIN_ID` of that ROS 2 system, 0 to 232.
    #[serde(default)]
    pub domain_id: u32,
}

impl Default for RosSection {
    fn default() -> Self {
        RosSection {
            enabled: false,
            distro: RosDistro::Jazzy,
            domain_id: 0,
        }
    }
}

/// [`RosSection::distro`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RosDistro {
    /// Jazzy Jalisco: type hashes (RIHS01) in the keys.
    #[default]
    Jazzy,
    /// Humble Hawksbill: no type hashes.
    Humble,
}

/// `[gateway.tls]`: the files of the TLS endpoints (PEM), relative to the configuration's
/// folder or absolute.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsSection {
    /// The certificate authority that signed the peers' certificates.
    pub root_ca: String,
    /// The gateway's certificate.
    pub certificate: String,
    /// The gateway's private key.
    pub private_key: String,
}

/// [`GatewaySection::interface`], parsed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Interface {
    /// An address of this host.
    Address(IpAddr),
    /// An interface's name.
    Name(String),
}

impl Interface {
    /// Parses an address, else an interface's name (1 to 15 characters, no `/`, `#`, `;`,
    /// `=`, `:` or white space).
    ///
    /// # Errors
    /// Why it is neither.
    pub fn parse(text: &str) -> Result<Interface, String> {
        if let Ok(a) = text.parse::<IpAddr>() {
            if a.is_unspecified() {
                return Err(format!(
                    "\"{text}\" is every interface; name one interface or one of its addresses"
                ));
            }
            return Ok(Interface::Address(a));
        }
        let ok = !text.is_empty()
            && text.len() <= 15
            && text
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '@'));
        if ok {
            Ok(Interface::Name(text.to_string()))
        } else {
            Err(format!(
                "\"{text}\" is neither an address nor an interface's name (such as \"eth1\")"
            ))
        }
    }
}

/// One Zenoh endpoint `<protocol>/<host>:<port>`, parsed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    /// `tcp` or `tls`.
    pub protocol: String,
    /// The host: an address or (to connect) a name; without the brackets of IPv6.
    pub host: String,
    /// The port.
    pub port: u16,
}

impl Endpoint {
    /// Parses `tcp/HOST:PORT` or `tls/HOST:PORT` (IPv6 in brackets).
    ///
    /// # Errors
    /// Why it is not one.
    pub fn parse(text: &str) -> Result<Endpoint, String> {
        let bad = |why: &str| {
            format!("\"{text}\": {why} (an endpoint is tcp/ADDRESS:PORT or tls/ADDRESS:PORT)")
        };
        if text.contains('#') || text.contains('?') {
            return Err(bad(
                "endpoint options are not taken here (the interface is gateway.interface, TLS \
                 is [gateway.tls], the rest gateway.zenoh_config)",
            ));
        }
        let (protocol, rest) = text.split_once('/').ok_or_else(|| bad("no protocol"))?;
        if protocol != "tcp" && protocol != "tls" {
            return Err(bad(&format!(
                "the protocol \"{protocol}\" is not tcp or tls"
            )));
        }
        let (host, port) = rest.rsplit_once(':').ok_or_else(|| bad("no port"))?;
        let port: u16 = port.parse().map_err(|_| bad("the port is not a number"))?;
        let host = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host);
        if host.is_empty() || host.contains(['/', ' ', '[', ']']) {
            return Err(bad("no host"));
        }
        Ok(Endpoint {
            protocol: protocol.to_string(),
            host: host.to_string(),
            port,
        })
    }

    /// The host as an address, if it is one.
    #[must_use]
    pub fn address(&self) -> Option<IpAddr> {
        self.host.parse().ok()
    }

    /// As Zenoh writes it, without options.
    #[must_use]
    pub fn to_zenoh(&self) -> String {
        if self.host.contains(':') {
            format!("{}/[{}]:{}", self.protocol, self.host, self.port)
        } else {
            format!("{}/{}:{}", self.protocol, self.host, self.port)
        }
    }
}

impl GatewaySection {
    /// The parsed interface, if one is named.
    ///
    /// # Errors
    /// As [`Interface::parse`].
    pub fn interface(&self) -> Result<Option<Interface>, String> {
        self.interface.as_deref().map(Interface::parse).transpose()
    }

    /// The listen endpoints, the default applied: port 7447 on the interface's address, on
    /// every address of a named interface (bound to it), or on loopback without an interface.
    #[must_use]
    pub fn listen_or_default(&self) -> Vec<String> {
        if let Some(l) = &self.listen {
            return l.clone();
        }
        let host = match self.interface() {
            Ok(Some(Interface::Address(a))) => a.to_string(),
            Ok(Some(Interface::Name(_))) => "0.0.0.0".to_string(),
            _ => "127.0.0.1".to_string(),
        };
        vec![
            Endpoint {
                protocol: "tcp".into(),
                host,
                port: DEFAULT_PORT,
            }
            .to_zenoh(),
        ]
    }

    /// The rate limit of topic `name` (Hz), `None` for the full rate: the configured one, else
    /// the default (the state at [`DEFAULT_STATE_RATE_HZ`], the others in full). The
    /// configuration was validated.
    #[must_use]
    pub fn rate_of(&self, name: &str) -> Option<f64> {
        match self.rates.get(name) {
            Some(Rate::Hz(hz)) if *hz > 0.0 => Some(*hz),
            Some(_) => None,
            None => (name == "state").then_some(DEFAULT_STATE_RATE_HZ),
        }
    }

    /// Whether an endpoint uses TLS.
    #[must_use]
    pub fn uses_tls(&self) -> bool {
        self.listen_or_default()
            .iter()
            .chain(&self.connect)
            .any(|e| e.starts_with("tls/"))
    }
}

/// The key of a topic in `[gateway.rates]` as written in the file (`state`, `"servo/status"`).
#[must_use]
pub fn rate_key(name: &str) -> String {
    if name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        name.to_string()
    } else {
        format!("\"{name}\"")
    }
}

/// The error of `[gateway.rates]` key `key` (as [`rate_key`] writes it) in the configuration
/// `text` of `file`: at its line in `[gateway.rates]`, or at `rates` of `[gateway]` when the
/// rates are an inline table.
#[must_use]
pub fn rate_error(file: &str, text: &str, key: &str, reason: String) -> crate::ConfigError {
    let mut e = crate::ConfigError::at(file, text, "gateway.rates", key, reason);
    if e.line == 0 {
        e.line = crate::line_of(text, "gateway", "rates");
    }
    e
}
