//! The ROS 2 view on Zenoh (issue 17, point 4): what the gateway declares so that a machine
//! running ROS 2 with rmw_zenoh sees the cell's topics, and what it puts per bus message.
//!
//! [`RosPublisher::declare`] takes an open Zenoh session, the cell's [`RosView`] (the encoding,
//! `crates/rosview`) and the run's clock offset, and declares, as rmw_zenoh's
//! `rmw_publisher_data.cpp` does for a node with eight publishers:
//!
//! - the node's liveliness token [`RosView::node_token`] (node id [`NODE_ID`]);
//! - per topic of [`RosView::topics`], in that order, a zenoh-ext advanced publisher on
//!   [`rosview::TopicInfo::key_expr`] (reliable, congestion control *drop*: a slow or gone
//!   subscriber never blocks the gateway; default priority; no encoding set, as rmw_zenoh sets
//!   none) and its liveliness token [`RosView::publisher_token`] with entity id
//!   [`FIRST_ENTITY_ID`] + the topic's index;
//! - for a transient-local topic (`robot_description`), the publisher also has a cache of
//!   `depth` samples, publisher detection (a liveliness token under `<key>/@adv/pub/...`, how
//!   rmw_zenoh's transient-local subscribers find late publishers and query their cache) and,
//!   since it is reliable, sample miss detection with a sporadic heartbeat of
//!   [`HEARTBEAT_PERIOD`] (rmw_zenoh's `SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD`); the URDF is
//!   put once, at declaration, and stays in the cache as long as the publisher lives.
//!
//! Each sample carries rmw_zenoh's 33-byte attachment ([`rosview::rmw::Attachment`]): a
//! sequence number per topic from 1, the message's wall-clock stamp (bus monotonic time plus
//! the run's offset) and the publisher's GID ([`RosView::publisher_gid`]).
//!
//! The gateway's loop calls [`RosPublisher::on_state`], [`RosPublisher::on_reference`],
//! [`RosPublisher::on_wrench`] and [`RosPublisher::on_status`] at its configured rates. A
//! message is published whole or not at all: the topics one bus message feeds (a state feeds
//! `joint_states`, `pose` and `/tf`) are all encoded before any is put, so a state with a
//! non-finite joint or a pose that is not one puts nothing. A refused message is counted by
//! kind ([`SkipKind`], [`RosCounters`]) and logged at warn the first time of each kind; it
//! takes no sequence number. Nothing here panics on a message or blocks on the network.
//!
//! Humble or Jazzy is the view's ([`rosview::RosSettings::distro`]): it only changes the key
//! expressions and tokens, which come from the view.

use core::fmt;
use std::time::Duration;

use bus::{CellStatus, CompliantReference, RobotState, WrenchState};
use rosview::rmw::{self, Attachment, BadSessionId, Durability};
use rosview::{EncodeError, Encoded, RosView, TopicId, wall_stamp};
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::qos::{CongestionControl, Reliability};
use zenoh::{Session, Wait};
use zenoh_ext::{AdvancedPublisher, AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

/// The node id of the gateway's node `/<c>/dqcell_gateway` in its session (the gateway's only
/// ROS node).
pub const NODE_ID: u32 = 0;

/// The entity id of the first topic's publisher; topic `i` of [`RosView::topics`] has
/// `FIRST_ENTITY_ID + i` (distinct from the node id, as rmw_zenoh's are).
pub const FIRST_ENTITY_ID: u32 = 10;

/// The sporadic heartbeat of a reliable transient-local publisher, with which a subscriber
/// detects that it missed the last sample (rmw_zenoh: 500 ms).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(500);

/// The number of ROS topics of a view.
const TOPICS: usize = TopicId::ALL.len();

/// Why [`RosPublisher::declare`] failed (nothing stays declared: what was declared is
/// undeclared when the error is returned).
#[derive(Debug)]
pub enum RosDeclareError {
    /// The session's id is not one a token can carry (never for a `ZenohId`).
    SessionId(BadSessionId),
    /// Zenoh refused a declaration.
    Declare {
        /// What was declared (`"node token"`, `"publisher"`, `"publisher token"`).
        what: &'static str,
        /// Its key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
    /// `robot_description` could not be encoded (its stamp: check the clock offset).
    RobotDescription(EncodeError),
    /// `robot_description` could not be put.
    Put(String),
}

impl fmt::Display for RosDeclareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RosDeclareError::SessionId(e) => write!(f, "ROS 2 view: {e}"),
            RosDeclareError::Declare { what, key, reason } => {
                write!(f, "ROS 2 view: cannot declare the {what} {key}: {reason}")
            }
            RosDeclareError::RobotDescription(e) => {
                write!(f, "ROS 2 view: robot_description not encoded: {e}")
            }
            RosDeclareError::Put(e) => {
                write!(f, "ROS 2 view: robot_description not published: {e}")
            }
        }
    }
}

impl std::error::Error for RosDeclareError {}

/// What kind of refusal a message met ([`RosCounters::skipped`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SkipKind {
    /// The bus message was marked invalid ([`EncodeError::NotValid`]).
    NotValid = 0,
    /// A pose was not a unit dual quaternion ([`EncodeError::NotAPose`]).
    NotAPose = 1,
    /// A number was not finite ([`EncodeError::NotFinite`]).
    NotFinite = 2,
    /// The joint count did not fit the robot ([`EncodeError::JointCount`]).
    JointCount = 3,
    /// The wall-clock stamp was out of range ([`EncodeError::StampOutOfRange`]).
    StampOutOfRange = 4,
    /// The CDR encoder refused it ([`EncodeError::Cdr`]).
    Cdr = 5,
    /// Zenoh refused the put (a closed session).
    Put = 6,
}

impl SkipKind {
    /// Every kind, in index order.
    pub const ALL: [SkipKind; 7] = [
        SkipKind::NotValid,
        SkipKind::NotAPose,
        SkipKind::NotFinite,
        SkipKind::JointCount,
        SkipKind::StampOutOfRange,
        SkipKind::Cdr,
        SkipKind::Put,
    ];

    /// The kind of an encoding error.
    #[must_use]
    pub fn of(e: &EncodeError) -> SkipKind {
        match e {
            EncodeError::NotValid { .. } => SkipKind::NotValid,
            EncodeError::NotAPose { .. } => SkipKind::NotAPose,
            EncodeError::NotFinite { .. } => SkipKind::NotFinite,
            EncodeError::JointCount { .. } => SkipKind::JointCount,
            EncodeError::StampOutOfRange { .. } => SkipKind::StampOutOfRange,
            EncodeError::Cdr(_) => SkipKind::Cdr,
        }
    }

    /// A short name, for logs and statistics.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            SkipKind::NotValid => "not_valid",
            SkipKind::NotAPose => "not_a_pose",
            SkipKind::NotFinite => "not_finite",
            SkipKind::JointCount => "joint_count",
            SkipKind::StampOutOfRange => "stamp_out_of_range",
            SkipKind::Cdr => "cdr",
            SkipKind::Put => "put",
        }
    }
}

/// Why one bus message was not (wholly) published.
#[derive(Debug)]
pub enum RosPublishError {
    /// The view refused to encode it: nothing of the message was put.
    Encode(EncodeError),
    /// Zenoh refused to put a topic's sample (the others of the message were still put).
    Put {
        /// The topic.
        topic: TopicId,
        /// Zenoh's error.
        reason: String,
    },
}

impl RosPublishError {
    /// Its kind.
    #[must_use]
    pub fn kind(&self) -> SkipKind {
        match self {
            RosPublishError::Encode(e) => SkipKind::of(e),
            RosPublishError::Put { .. } => SkipKind::Put,
        }
    }
}

impl fmt::Display for RosPublishError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RosPublishError::Encode(e) => write!(f, "ROS 2 view: message not published: {e}"),
            RosPublishError::Put { topic, reason } => {
                write!(f, "ROS 2 view: {} not published: {reason}", topic.suffix())
            }
        }
    }
}

impl std::error::Error for RosPublishError {}

/// What the publisher did: samples put per topic, messages refused per kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RosCounters {
    published: [u64; TOPICS],
    skipped: [u64; SkipKind::ALL.len()],
}

impl RosCounters {
    /// Samples put on `topic` (robot_description's one included).
    #[must_use]
    pub fn published(&self, topic: TopicId) -> u64 {
        self.published.get(topic.index()).copied().unwrap_or(0)
    }

    /// Bus messages (or, for [`SkipKind::Put`], samples) refused for `kind`.
    #[must_use]
    pub fn skipped(&self, kind: SkipKind) -> u64 {
        self.skipped.get(kind as usize).copied().unwrap_or(0)
    }

    /// Every refusal, all kinds.
    #[must_use]
    pub fn skipped_total(&self) -> u64 {
        self.skipped.iter().sum()
    }
}

/// One topic's Zenoh side.
struct RosTopic {
    id: TopicId,
    publisher: AdvancedPublisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    /// The next sample's attachment sequence (from 1).
    next_sequence: i64,
}

/// One encoded sample waiting for its siblings of the same bus message.
struct Staged {
    topic: TopicId,
    payload: ZBytes,
    source_timestamp_ns: i64,
}

impl Staged {
    fn of(e: Encoded<'_>) -> Staged {
        Staged {
            topic: e.topic,
            payload: ZBytes::from(e.payload.to_vec()),
            source_timestamp_ns: e.source_timestamp_ns,
        }
    }
}

/// The ROS 2 view of one cell on one Zenoh session: its node, publishers and tokens, declared
/// for as long as it lives (dropping it undeclares them).
pub struct RosPublisher {
    view: RosView,
    offset_ns: i64,
    zid: String,
    node_token_key: String,
    // the topics before the node's token: dropped (undeclared) first, as rmw_zenoh destroys a
    // node's publishers before the node
    topics: Vec<RosTopic>,
    _node_token: LivelinessToken,
    staged: Vec<Staged>,
    counters: RosCounters,
    warned: [bool; SkipKind::ALL.len()],
}

impl fmt::Debug for RosPublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RosPublisher")
            .field("namespace", &self.view.namespace())
            .field("zid", &self.zid)
            .field("offset_ns", &self.offset_ns)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

fn declare_error(what: &'static str, key: &str, e: &zenoh::Error) -> RosDeclareError {
    RosDeclareError::Declare {
        what,
        key: key.to_string(),
        reason: e.to_string(),
    }
}

impl RosPublisher {
    /// Declares the view of `view`'s cell on `session` and puts `robot_description` once.
    ///
    /// `offset_ns` is the run's wall-clock offset (`CLOCK_REALTIME - CLOCK_MONOTONIC`, read
    /// once at start): every stamp is the bus message's monotonic time plus it.
    /// `now_monotonic_ns` is `CLOCK_MONOTONIC` now, the stamp of `robot_description`'s
    /// attachment. Blocks while Zenoh declares (at start, not in the loop).
    ///
    /// # Errors
    /// [`RosDeclareError`] naming what Zenoh refused, or the URDF's stamp out of range (a
    /// wrong offset).
    pub fn declare(
        session: &Session,
        view: RosView,
        offset_ns: i64,
        now_monotonic_ns: u64,
    ) -> Result<RosPublisher, RosDeclareError> {
        let zid = session.zid().to_string();
        let (_, start_wall_ns) =
            wall_stamp(now_monotonic_ns, offset_ns).map_err(RosDeclareError::RobotDescription)?;
        let node_token_key = view
            .node_token(&zid, NODE_ID)
            .map_err(RosDeclareError::SessionId)?;
        let node_token = session
            .liveliness()
            .declare_token(node_token_key.clone())
            .wait()
            .map_err(|e| declare_error("node token", &node_token_key, &e))?;
        let mut topics = Vec::with_capacity(TOPICS);
        for info in view.topics() {
            let entity_id = RosPublisher::entity_id(info.id);
            let token_key = view
                .publisher_token(info.id, &zid, NODE_ID, entity_id)
                .map_err(RosDeclareError::SessionId)?;
            let reliable = info.qos.reliability == rmw::Reliability::Reliable;
            let mut builder = session
                .declare_publisher(info.key_expr.clone())
                .congestion_control(CongestionControl::Drop)
                .reliability(if reliable {
                    Reliability::Reliable
                } else {
                    Reliability::BestEffort
                })
                .advanced();
            if info.qos.durability == Durability::TransientLocal {
                let depth = usize::try_from(info.qos.depth.max(1)).unwrap_or(1);
                builder = builder
                    .cache(CacheConfig::default().max_samples(depth))
                    .publisher_detection();
                if reliable {
                    builder = builder.sample_miss_detection(
                        MissDetectionConfig::default().sporadic_heartbeat(HEARTBEAT_PERIOD),
                    );
                }
            }
            let publisher = builder
                .wait()
                .map_err(|e| declare_error("publisher", &info.key_expr, &e))?;
            let token = session
                .liveliness()
                .declare_token(token_key.clone())
                .wait()
                .map_err(|e| declare_error("publisher token", &token_key, &e))?;
            topics.push(RosTopic {
                id: info.id,
                publisher,
                _token: token,
                gid: rmw::gid(&token_key),
                next_sequence: 1,
            });
        }
        let mut p = RosPublisher {
            view,
            offset_ns,
            zid,
            node_token_key,
            topics,
            _node_token: node_token,
            staged: Vec::with_capacity(3),
            counters: RosCounters::default(),
            warned: [false; SkipKind::ALL.len()],
        };
        let urdf = p
            .view
            .encode_robot_description(start_wall_ns)
            .map(Staged::of)
            .map_err(RosDeclareError::RobotDescription)?;
        p.put(urdf)
            .map_err(|e| RosDeclareError::Put(e.to_string()))?;
        Ok(p)
    }

    /// The view it publishes.
    #[must_use]
    pub fn view(&self) -> &RosView {
        &self.view
    }

    /// The session's id as the tokens carry it (`ZenohId`'s `Display`).
    #[must_use]
    pub fn zid(&self) -> &str {
        &self.zid
    }

    /// The node's liveliness token as declared.
    #[must_use]
    pub fn node_token(&self) -> &str {
        &self.node_token_key
    }

    /// The entity id of `topic`'s publisher.
    #[must_use]
    pub fn entity_id(topic: TopicId) -> u32 {
        // at most 7: no overflow
        FIRST_ENTITY_ID + topic as u32
    }

    /// The GID `topic`'s samples carry.
    #[must_use]
    pub fn gid(&self, topic: TopicId) -> Option<[u8; 16]> {
        self.topics.iter().find(|t| t.id == topic).map(|t| t.gid)
    }

    /// What it did so far.
    #[must_use]
    pub fn counters(&self) -> &RosCounters {
        &self.counters
    }

    /// A robot state: `joint_states`, `pose` and `/tf` (the links and the end-effector), all or
    /// nothing.
    ///
    /// # Errors
    /// [`RosPublishError`]; it is counted and, the first time of its kind, logged.
    pub fn on_state(&mut self, s: &RobotState) -> Result<(), RosPublishError> {
        let staged = &mut self.staged;
        staged.clear();
        let r = self
            .view
            .encode_state(s, self.offset_ns, |e| staged.push(Staged::of(e)));
        self.finish(r)
    }

    /// A compliant reference: `compliant_pose` (x_c), `desired_pose` (x_d) and `/tf` (both
    /// frames), all or nothing.
    ///
    /// # Errors
    /// As [`RosPublisher::on_state`].
    pub fn on_reference(&mut self, r: &CompliantReference) -> Result<(), RosPublishError> {
        let staged = &mut self.staged;
        staged.clear();
        let r = self
            .view
            .encode_reference(r, self.offset_ns, |e| staged.push(Staged::of(e)));
        self.finish(r)
    }

    /// A wrench state: `wrench` (the compensated wrench).
    ///
    /// # Errors
    /// As [`RosPublisher::on_state`].
    pub fn on_wrench(&mut self, w: &WrenchState) -> Result<(), RosPublishError> {
        self.staged.clear();
        let r = match self.view.encode_wrench(w, self.offset_ns) {
            Ok(e) => {
                self.staged.push(Staged::of(e));
                Ok(())
            }
            Err(e) => Err(e),
        };
        self.finish(r)
    }

    /// The cell's status: `/diagnostics` (an invalid status too, as level STALE).
    ///
    /// # Errors
    /// As [`RosPublisher::on_state`].
    pub fn on_status(&mut self, c: &CellStatus) -> Result<(), RosPublishError> {
        self.staged.clear();
        let r = match self.view.encode_diagnostics(c, self.offset_ns) {
            Ok(e) => {
                self.staged.push(Staged::of(e));
                Ok(())
            }
            Err(e) => Err(e),
        };
        self.finish(r)
    }

    /// Puts what was staged if the encoding succeeded; counts and logs what failed.
    fn finish(&mut self, encoded: Result<(), EncodeError>) -> Result<(), RosPublishError> {
        if let Err(e) = encoded {
            self.staged.clear();
            let e = RosPublishError::Encode(e);
            self.refused(&e);
            return Err(e);
        }
        let mut first_error = None;
        let mut staged = core::mem::take(&mut self.staged);
        for s in staged.drain(..) {
            if let Err(e) = self.put(s) {
                self.refused(&e);
                first_error.get_or_insert(e);
            }
        }
        // keep the buffer's capacity
        self.staged = staged;
        first_error.map_or(Ok(()), Err)
    }

    fn refused(&mut self, e: &RosPublishError) {
        let kind = e.kind() as usize;
        if let Some(n) = self.counters.skipped.get_mut(kind) {
            *n += 1;
        }
        if let Some(w) = self.warned.get_mut(kind)
            && !*w
        {
            *w = true;
            tracing::warn!(
                namespace = self.view.namespace(),
                kind = e.kind().name(),
                "{e} (further refusals of this kind are counted, not logged)"
            );
        }
    }

    /// Puts one sample with its attachment; its sequence number is taken even if Zenoh refuses
    /// the put (as rmw_zenoh's is), so a subscriber sees the gap.
    fn put(&mut self, s: Staged) -> Result<(), RosPublishError> {
        let Some(t) = self.topics.iter_mut().find(|t| t.id == s.topic) else {
            return Err(RosPublishError::Put {
                topic: s.topic,
                reason: "the topic has no publisher".to_string(),
            });
        };
        let attachment = Attachment {
            sequence: t.next_sequence,
            source_timestamp_ns: s.source_timestamp_ns,
            gid: t.gid,
        }
        .to_bytes();
        t.next_sequence += 1;
        t.publisher
            .put(s.payload)
            .attachment(attachment)
            .wait()
            .map_err(|e| RosPublishError::Put {
                topic: s.topic,
                reason: e.to_string(),
            })?;
        if let Some(n) = self.counters.published.get_mut(s.topic.index()) {
            *n += 1;
        }
        Ok(())
    }
}
