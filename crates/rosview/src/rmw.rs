//! What rmw_zenoh expects on the wire (its `docs/design.md` and sources, Jazzy): topic key
//! expressions, liveliness tokens, the QoS string of a token, the attachment of every sample and
//! the publisher GID.
//!
//! - Topic key expression: `<domain_id>/<topic name without its leading and trailing '/'>/
//!   <DDS type name>/<type hash>`, e.g.
//!   `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...1a18` ([`topic_key_expr`]).
//! - Node token: `@ros2_lv/<domain_id>/<session zid>/<node id>/<node id>/NN/<enclave>/
//!   <namespace>/<node name>` ([`node_token`]).
//! - Publisher token: `@ros2_lv/<domain_id>/<session zid>/<node id>/<entity id>/MP/<enclave>/
//!   <namespace>/<node name>/<topic>/<DDS type name>/<type hash>/<qos>`
//!   ([`publisher_token`]). Every name in a token is *mangled*: each `/` becomes `%` ([`mangle`]),
//!   so the default enclave `/` and the root namespace `/` are `%`, the namespace `/cell1` is
//!   `%cell1` and the topic `/cell1/joint_states` is `%cell1%joint_states`.
//! - QoS: [`Qos::to_keyexpr`], each field left empty where it equals rmw_zenoh's default.
//! - Attachment: [`Attachment::to_bytes`], 33 bytes.
//! - GID: [`gid`], XXH3-128 of the entity's token.
//!
//! Humble: rmw_zenoh's humble branch has no type hashes and writes `TypeHashNotSupported` in
//! their place, in the key expression and in the token ([`Distro::type_hash`]).

use core::fmt;
use core::str::FromStr;

/// The placeholder rmw_zenoh's humble branch writes where Jazzy writes a type hash.
pub const TYPE_HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// The admin space of rmw_zenoh's liveliness tokens (a Zenoh hermetic namespace: `*` and `**`
/// never match it).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// The highest `ROS_DOMAIN_ID` ROS 2 accepts on Linux (its port arithmetic; rmw_zenoh puts the
/// number in key expressions, so any would do on Zenoh, but no ROS 2 node could join above it).
pub const MAX_DOMAIN_ID: u32 = 232;

/// The ROS 2 distribution the view speaks to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Distro {
    /// Jazzy Jalisco: RIHS01 type hashes in key expressions and tokens.
    #[default]
    Jazzy,
    /// Humble Hawksbill: [`TYPE_HASH_NOT_SUPPORTED`] in their place.
    Humble,
}

impl Distro {
    /// The type hash this distribution puts in key expressions for a type whose Jazzy hash is
    /// `jazzy_hash`.
    #[must_use]
    pub fn type_hash(self, jazzy_hash: &'static str) -> &'static str {
        match self {
            Distro::Jazzy => jazzy_hash,
            Distro::Humble => TYPE_HASH_NOT_SUPPORTED,
        }
    }

    /// `"jazzy"` or `"humble"`, as in the configuration.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Distro::Jazzy => "jazzy",
            Distro::Humble => "humble",
        }
    }
}

impl fmt::Display for Distro {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A distribution name that is neither `jazzy` nor `humble`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownDistro(pub String);

impl fmt::Display for UnknownDistro {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown ROS 2 distribution \"{}\": expected \"jazzy\" or \"humble\"",
            self.0
        )
    }
}

impl std::error::Error for UnknownDistro {}

impl FromStr for Distro {
    type Err = UnknownDistro;
    fn from_str(s: &str) -> Result<Distro, UnknownDistro> {
        match s {
            "jazzy" => Ok(Distro::Jazzy),
            "humble" => Ok(Distro::Humble),
            other => Err(UnknownDistro(other.to_string())),
        }
    }
}

/// ROS 2 reliability (`rmw_qos_reliability_policy_e`; the number is what a token carries).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reliability {
    /// `RMW_QOS_POLICY_RELIABILITY_RELIABLE` = 1 (rmw_zenoh's default).
    Reliable = 1,
    /// `RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT` = 2.
    BestEffort = 2,
}

/// ROS 2 durability (`rmw_qos_durability_policy_e`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// `RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL` = 1: late joiners get the last `depth`
    /// samples (a latched topic).
    TransientLocal = 1,
    /// `RMW_QOS_POLICY_DURABILITY_VOLATILE` = 2 (rmw_zenoh's default).
    Volatile = 2,
}

/// ROS 2 history (`rmw_qos_history_policy_e`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum History {
    /// `RMW_QOS_POLICY_HISTORY_KEEP_LAST` = 1 (rmw_zenoh's default), with a depth.
    KeepLast = 1,
    /// `RMW_QOS_POLICY_HISTORY_KEEP_ALL` = 2.
    KeepAll = 2,
}

/// The QoS of a publisher, as far as the view sets it. Deadline, lifespan and liveliness stay
/// at rmw_zenoh's defaults (infinite, infinite, automatic with an infinite lease): rmw_zenoh
/// implements none of the first two, and only automatic liveliness.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// History.
    pub history: History,
    /// History depth (also the size of a transient-local publisher's cache).
    pub depth: u32,
}

impl Qos {
    /// rmw_zenoh's default QoS (`rmw_zenoh_cpp/src/detail/qos.cpp`): reliable, volatile, keep
    /// last 42.
    pub const RMW_ZENOH_DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::KeepLast,
        depth: 42,
    };

    /// Reliable, volatile, keep last `depth`: what `rclcpp` gives a publisher created with a
    /// depth alone.
    #[must_use]
    pub const fn reliable(depth: u32) -> Qos {
        Qos {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            history: History::KeepLast,
            depth,
        }
    }

    /// Reliable, transient local, keep last `depth`: a latched topic, as `robot_state_publisher`
    /// publishes `robot_description` (depth 1).
    #[must_use]
    pub const fn latched(depth: u32) -> Qos {
        Qos {
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            history: History::KeepLast,
            depth,
        }
    }

    /// The QoS part of a liveliness token, as rmw_zenoh's `qos_to_keyexpr` writes it:
    /// `<reliability>:<durability>:<history>,<depth>:<deadline s>,<deadline ns>:<lifespan s>,
    /// <lifespan ns>:<liveliness>,<lease s>,<lease ns>`, every field empty where it equals
    /// [`Qos::RMW_ZENOH_DEFAULT`]. A reliable volatile depth-7 publisher is `::,7:,:,:,,`
    /// (the `talker` of rmw_zenoh's design document); the latched `robot_description` (depth 1)
    /// is `:1:,1:,:,:,,`.
    #[must_use]
    pub fn to_keyexpr(&self) -> String {
        let d = Qos::RMW_ZENOH_DEFAULT;
        let field = |differs: bool, v: u32| {
            if differs {
                v.to_string()
            } else {
                String::new()
            }
        };
        format!(
            "{}:{}:{},{}:,:,:,,",
            field(self.reliability != d.reliability, self.reliability as u32),
            field(self.durability != d.durability, self.durability as u32),
            field(self.history != d.history, self.history as u32),
            field(self.depth != d.depth, self.depth),
        )
    }
}

/// `name` with every `/` replaced by `%` (rmw_zenoh's `mangle_name`).
#[must_use]
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The key expression of a topic: `<domain_id>/<topic>/<dds_type>/<type_hash>`, the topic
/// without its leading and trailing `/` (rmw_zenoh's `TopicInfo`).
#[must_use]
pub fn topic_key_expr(domain_id: u32, topic: &str, dds_type: &str, type_hash: &str) -> String {
    let topic = topic.strip_prefix('/').unwrap_or(topic);
    let topic = topic.strip_suffix('/').unwrap_or(topic);
    format!("{domain_id}/{topic}/{dds_type}/{type_hash}")
}

/// A Zenoh session id that cannot go into a token.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BadSessionId(pub String);

impl fmt::Display for BadSessionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Zenoh session id \"{}\" is not 1 to 32 lowercase hexadecimal digits (as ZenohId's Display writes it)",
            self.0
        )
    }
}

impl std::error::Error for BadSessionId {}

/// Checks a session id as it goes into a token: `ZenohId`'s `Display`, 1 to 32 lowercase hex
/// digits.
///
/// # Errors
/// [`BadSessionId`] naming the id.
pub fn check_session_id(zid: &str) -> Result<(), BadSessionId> {
    if !zid.is_empty()
        && zid.len() <= 32
        && zid
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
    {
        Ok(())
    } else {
        Err(BadSessionId(zid.to_string()))
    }
}

/// The node's part of a token, shared by the node's and its entities' tokens.
#[derive(Clone, Copy, Debug)]
pub struct NodeTokenParts<'a> {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The Zenoh session id ([`check_session_id`]).
    pub zid: &'a str,
    /// The node's id within the session (the caller numbers its nodes).
    pub node_id: u32,
    /// The SROS enclave, `/` when none.
    pub enclave: &'a str,
    /// The node's namespace, `/` for the root.
    pub namespace: &'a str,
    /// The node's name.
    pub name: &'a str,
}

/// A node's liveliness token (kind `NN`; the node id is written twice, as entity id too).
///
/// # Errors
/// [`BadSessionId`] if `zid` is not a session id.
pub fn node_token(n: &NodeTokenParts<'_>) -> Result<String, BadSessionId> {
    check_session_id(n.zid)?;
    Ok(format!(
        "{ADMIN_SPACE}/{}/{}/{}/{}/NN/{}/{}/{}",
        n.domain_id,
        n.zid,
        n.node_id,
        n.node_id,
        mangle(n.enclave),
        mangle(n.namespace),
        mangle(n.name)
    ))
}

/// A publisher's liveliness token (kind `MP`).
///
/// # Errors
/// [`BadSessionId`] if `zid` is not a session id.
pub fn publisher_token(
    n: &NodeTokenParts<'_>,
    entity_id: u32,
    topic: &str,
    dds_type: &str,
    type_hash: &str,
    qos: &Qos,
) -> Result<String, BadSessionId> {
    check_session_id(n.zid)?;
    Ok(format!(
        "{ADMIN_SPACE}/{}/{}/{}/{}/MP/{}/{}/{}/{}/{}/{}/{}",
        n.domain_id,
        n.zid,
        n.node_id,
        entity_id,
        mangle(n.enclave),
        mangle(n.namespace),
        mangle(n.name),
        mangle(topic),
        mangle(dds_type),
        mangle(type_hash),
        qos.to_keyexpr()
    ))
}

/// The GID rmw_zenoh gives an entity: XXH3-128 of its liveliness token, the low 64 bits then
/// the high 64 bits, each little-endian (`liveliness_utils.cpp`, on a little-endian host).
/// rmw_zenoh reads it from the attachment into `rmw_message_info_t::publisher_gid`; nothing
/// checks it against the token, but using the same value keeps `ros2 topic info -v` and the
/// message info consistent.
#[must_use]
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// The attachment of every sample an rmw_zenoh publisher puts: zenoh-ext serialization of
/// `(i64 sequence, i64 source timestamp, [u8; 16] GID)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// Per publisher, from 1, plus one per sample.
    pub sequence: i64,
    /// When the sample was published, ns since the UNIX epoch (wall clock).
    pub source_timestamp_ns: i64,
    /// The publisher's GID ([`gid`]).
    pub gid: [u8; 16],
}

/// Length of [`Attachment::to_bytes`].
pub const ATTACHMENT_LEN: usize = 33;

impl Attachment {
    /// The bytes: the sequence number (8 bytes, little-endian), the timestamp (8 bytes,
    /// little-endian), the GID's length as a zenoh-ext sequence length (LEB128: one byte,
    /// `0x10`) and the GID's 16 bytes. zenoh-cpp serializes a `std::array` as a sequence, with
    /// its length, and its deserializer refuses any length but 16.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_LEN] {
        let mut b = [0u8; ATTACHMENT_LEN];
        b[..8].copy_from_slice(&self.sequence.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// An attachment read back, if `bytes` is one (33 bytes, GID length 16).
    #[must_use]
    pub fn from_bytes(bytes: &[u8]) -> Option<Attachment> {
        if bytes.len() != ATTACHMENT_LEN || bytes[16] != 16 {
            return None;
        }
        let mut s = [0u8; 8];
        s.copy_from_slice(&bytes[..8]);
        let mut t = [0u8; 8];
        t.copy_from_slice(&bytes[8..16]);
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Some(Attachment {
            sequence: i64::from_le_bytes(s),
            source_timestamp_ns: i64::from_le_bytes(t),
            gid,
        })
    }
}
