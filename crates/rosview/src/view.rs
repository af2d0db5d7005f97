//! [`RosView`]: the cell's bus messages as ROS 2 topics over rmw_zenoh.
//!
//! # Topics
//!
//! `<c>` is the cell's ROS name ([`ros_name`]: the cell name with `-` written `_`, and `cell_`
//! before a leading digit, since a ROS name token is `[A-Za-z_][A-Za-z0-9_]*`).
//!
//! | ROS topic | type | from | QoS |
//! |---|---|---|---|
//! | `/<c>/joint_states` | `sensor_msgs/msg/JointState` | `RobotState`: q, qd, tau | reliable, depth 10 |
//! | `/<c>/pose` | `geometry_msgs/msg/PoseStamped` | `RobotState::pose`, the measured x | reliable, depth 10 |
//! | `/<c>/compliant_pose` | `geometry_msgs/msg/PoseStamped` | `CompliantReference::x`, x_c | reliable, depth 10 |
//! | `/<c>/desired_pose` | `geometry_msgs/msg/PoseStamped` | `CompliantReference::goal`, x_d | reliable, depth 10 |
//! | `/<c>/wrench` | `geometry_msgs/msg/WrenchStamped` | `WrenchState::compensated` | reliable, depth 10 |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | `RobotState` (links, x) and `CompliantReference` (x_c, x_d) | reliable, depth 100 |
//! | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray` | `CellStatus` | reliable, depth 10 |
//! | `/<c>/robot_description` | `std_msgs/msg/String` | the URDF ([`crate::urdf`]) | reliable, transient local, depth 1 |
//!
//! # Frames (all prefixed `<c>/`)
//!
//! - `<c>/base`: the reference frame the cell's poses are in; the URDF's root;
//! - `<c>/link_0` ... `<c>/link_n`, `<c>/tool`: the URDF's links, posed on `/tf` from the
//!   measured joints (`RobotState::q`), as `robot_state_publisher` would pose them, so RViz and
//!   Foxglove draw the arm without it;
//! - `<c>/end_effector`: the measured pose x as the servo published it, child of `<c>/base`
//!   (it coincides with `<c>/tool` when the model and the servo agree);
//! - `<c>/compliant`: x_c, child of `<c>/base`;
//! - `<c>/desired`: x_d, child of `<c>/base`;
//! - `<c>/control`: the wrench pipeline's control frame, child of `<c>/end_effector` by
//!   [`RosSettings::control_in_flange`]; the frame of `/<c>/wrench`.
//!
//! The poses are in `<c>/base`. A pose `x = r + eps (1/2) p r` (3.9) becomes position
//! `p = 2 D(x) P(x)^*` and orientation `r = w + i x + j y + k z` written `(x, y, z, w)`.
//!
//! # Time
//!
//! Bus messages carry `CLOCK_MONOTONIC`; ROS stamps are wall-clock (ns since the UNIX epoch).
//! The caller gives one offset per run, `wall = monotonic + offset_ns` (read both clocks once
//! at start), to every `encode_*`; the same wall time is the attachment's source timestamp
//! ([`Encoded::source_timestamp_ns`]).
//!
//! # What the gateway does with it
//!
//! 1. Open a Zenoh session (peer or client, connected to the ROS side's `rmw_zenohd` router),
//!    take its id as `ZenohId`'s `Display` (lowercase hex).
//! 2. Declare the node's liveliness token ([`RosView::node_token`]), and per topic of
//!    [`RosView::topics`] a publisher on [`TopicInfo::key_expr`] and its liveliness token
//!    ([`RosView::publisher_token`]) with entity ids it numbers itself (distinct within the
//!    node, e.g. 10 + topic index).
//! 3. Per sample: `encode_*`, then put the payload with the attachment
//!    `Attachment { sequence, source_timestamp_ns, gid }.to_bytes()` ([`crate::rmw`]): one
//!    sequence counter per topic from 1, the GID [`crate::rmw::gid`] of the topic's token.
//! 4. For `/<c>/robot_description` (transient local): declare it as a zenoh-ext *advanced
//!    publisher* (crate `zenoh-ext` at zenoh's version, feature `unstable`:
//!    `AdvancedPublisherBuilderExt`) with a cache of 1 sample
//!    (`.cache(CacheConfig::default().max_samples(1))`), `.publisher_detection()`, and
//!    `.sample_miss_detection(..)` with a sporadic heartbeat (rmw_zenoh uses 500 ms) since it is
//!    reliable; put the URDF once at start
//!    ([`RosView::encode_robot_description`]) and keep the publisher alive. A late-joining
//!    rmw_zenoh subscriber with transient-local QoS is an advanced subscriber that detects late
//!    publishers and queries their caches for history: it finds the cache through the
//!    publisher's detection token and gets the URDF. A plain Zenoh publisher would not serve a
//!    late joiner: the token's QoS (`:1:,1:,:,:,,`) only tells ROS tools what to expect.
//!    rmw_zenoh's volatile subscribers (the default of `ros2 topic echo`) take only live
//!    samples; `ros2 topic echo --qos-durability transient_local /<c>/robot_description`
//!    gets the cached one.

use core::fmt::Write as _;

use bus::{CellStatus, CompliantReference, MAX_JOINTS, Process, RobotState, WrenchState};
use dq::{NotUnitError, UnitDualQuat};
use model::SerialChain;

use crate::cdr::{CdrError, encode_into};
use crate::msg::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, Point, Pose, PoseStamped,
    Quaternion, RosString, RosType, TfMessage, Time, Transform, TransformStamped, Vector3, Wrench,
    WrenchStamped,
};
use crate::rmw::{
    self, BadSessionId, Distro, MAX_DOMAIN_ID, NodeTokenParts, Qos, node_token, publisher_token,
    topic_key_expr,
};
use crate::urdf::{UrdfChain, UrdfNames, urdf};

/// What the gateway configures (`[gateway.ros]` and the cell).
#[derive(Clone, Debug)]
pub struct RosSettings {
    /// The cell's name (as on the bus).
    pub cell: String,
    /// `ROS_DOMAIN_ID`, at most [`MAX_DOMAIN_ID`].
    pub domain_id: u32,
    /// The ROS 2 distribution on the other side.
    pub distro: Distro,
    /// The wrench pipeline's control frame in the flange (the chain's end-effector), vec8
    /// (`x^f_c`, `[wrench] control_in_flange`); the identity if the wrench is at the flange.
    pub control_in_flange: [f64; 8],
}

impl RosSettings {
    /// Settings for `cell` with domain 0, Jazzy, and the control frame at the flange.
    #[must_use]
    pub fn new(cell: &str) -> RosSettings {
        RosSettings {
            cell: cell.to_string(),
            domain_id: 0,
            distro: Distro::Jazzy,
            control_in_flange: UnitDualQuat::IDENTITY.to_array(),
        }
    }
}

/// Why a [`RosView`] could not be made.
#[derive(Clone, Debug, PartialEq)]
pub enum RosViewError {
    /// The cell name is not a cell name ([`bus::validate_cell_name`]).
    BadCellName {
        /// The name.
        cell: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// `domain_id` is above [`MAX_DOMAIN_ID`].
    DomainId(u32),
    /// `control_in_flange` is not a pose.
    ControlFrame(NotUnitError),
    /// The chain has more joints than a bus message carries.
    TooManyJoints(usize),
    /// The model could not evaluate its own kinematics.
    Model(String),
}

impl core::fmt::Display for RosViewError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RosViewError::BadCellName { cell, reason } => {
                write!(f, "cell name \"{cell}\" cannot be used: {reason}")
            }
            RosViewError::DomainId(d) => write!(
                f,
                "[gateway.ros] domain_id = {d} is above {MAX_DOMAIN_ID}, the highest ROS_DOMAIN_ID ROS 2 accepts"
            ),
            RosViewError::ControlFrame(e) => {
                write!(f, "the control frame in the flange is not a pose: {e}")
            }
            RosViewError::TooManyJoints(n) => write!(
                f,
                "the robot has {n} joints; a bus message carries at most {MAX_JOINTS}"
            ),
            RosViewError::Model(e) => write!(f, "the robot model failed: {e}"),
        }
    }
}

impl std::error::Error for RosViewError {}

/// Why one message was not encoded (the gateway skips it and counts it).
#[derive(Clone, Debug, PartialEq)]
pub enum EncodeError {
    /// The bus message is marked invalid (`header.valid == 0`).
    NotValid {
        /// The ROS topic it was for.
        topic: TopicId,
    },
    /// A pose in the message is not a unit dual quaternion.
    NotAPose {
        /// The ROS topic it was for.
        topic: TopicId,
        /// Why.
        reason: NotUnitError,
    },
    /// A number in the message is not finite.
    NotFinite {
        /// The ROS topic it was for.
        topic: TopicId,
        /// The field.
        field: &'static str,
    },
    /// The joint count `n` of the message is above the chain's joints.
    JointCount {
        /// The message's `n`.
        n: u32,
        /// The chain's free joints.
        dof: usize,
    },
    /// The wall-clock stamp is before 1970 or after 2038 (an `i32` of seconds).
    StampOutOfRange {
        /// Monotonic stamp plus offset, ns.
        wall_ns: i128,
    },
    /// The CDR encoder refused the message.
    Cdr(CdrError),
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::NotValid { topic } => {
                write!(f, "{}: the bus message is marked invalid", topic.suffix())
            }
            EncodeError::NotAPose { topic, reason } => {
                write!(
                    f,
                    "{}: the pose is not a unit dual quaternion: {reason}",
                    topic.suffix()
                )
            }
            EncodeError::NotFinite { topic, field } => {
                write!(f, "{}: {field} is not finite", topic.suffix())
            }
            EncodeError::JointCount { n, dof } => write!(
                f,
                "joint_states: the message has n = {n} joints, the robot {dof}"
            ),
            EncodeError::StampOutOfRange { wall_ns } => write!(
                f,
                "the wall-clock stamp {wall_ns} ns is outside 1970..2038 (check the clock offset)"
            ),
            EncodeError::Cdr(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for EncodeError {}

/// The ROS topics of the view, in the order of [`RosView::topics`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TopicId {
    /// `/<c>/joint_states`.
    JointStates = 0,
    /// `/<c>/pose`.
    Pose = 1,
    /// `/<c>/compliant_pose`.
    CompliantPose = 2,
    /// `/<c>/desired_pose`.
    DesiredPose = 3,
    /// `/<c>/wrench`.
    Wrench = 4,
    /// `/tf`.
    Tf = 5,
    /// `/diagnostics`.
    Diagnostics = 6,
    /// `/<c>/robot_description`.
    RobotDescription = 7,
}

impl TopicId {
    /// Every topic, in index order.
    pub const ALL: [TopicId; 8] = [
        TopicId::JointStates,
        TopicId::Pose,
        TopicId::CompliantPose,
        TopicId::DesiredPose,
        TopicId::Wrench,
        TopicId::Tf,
        TopicId::Diagnostics,
        TopicId::RobotDescription,
    ];

    /// Index into [`RosView::topics`].
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The name after the cell's namespace, or the absolute name of a global topic.
    #[must_use]
    pub const fn suffix(self) -> &'static str {
        match self {
            TopicId::JointStates => "joint_states",
            TopicId::Pose => "pose",
            TopicId::CompliantPose => "compliant_pose",
            TopicId::DesiredPose => "desired_pose",
            TopicId::Wrench => "wrench",
            TopicId::Tf => "/tf",
            TopicId::Diagnostics => "/diagnostics",
            TopicId::RobotDescription => "robot_description",
        }
    }

    const fn qos(self) -> Qos {
        match self {
            TopicId::Tf => Qos::reliable(100),
            TopicId::RobotDescription => Qos::latched(1),
            _ => Qos::reliable(10),
        }
    }

    const fn ros_type(self) -> (&'static str, &'static str, &'static str) {
        const fn t<T: RosType>() -> (&'static str, &'static str, &'static str) {
            (T::NAME, T::DDS_NAME, T::HASH)
        }
        match self {
            TopicId::JointStates => t::<JointState<'static>>(),
            TopicId::Pose | TopicId::CompliantPose | TopicId::DesiredPose => {
                t::<PoseStamped<'static>>()
            }
            TopicId::Wrench => t::<WrenchStamped<'static>>(),
            TopicId::Tf => t::<TfMessage<'static>>(),
            TopicId::Diagnostics => t::<DiagnosticArray<'static>>(),
            TopicId::RobotDescription => t::<RosString<'static>>(),
        }
    }
}

/// One ROS topic of the view.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// Which.
    pub id: TopicId,
    /// The fully qualified ROS name, e.g. `/cell1/joint_states`.
    pub name: String,
    /// `package/msg/Name`.
    pub ros_type: &'static str,
    /// `package::msg::dds_::Name_`.
    pub dds_type: &'static str,
    /// The type hash for the distribution (RIHS01, or `TypeHashNotSupported` for Humble).
    pub type_hash: &'static str,
    /// The Zenoh key expression the samples go to.
    pub key_expr: String,
    /// The QoS its token announces.
    pub qos: Qos,
}

/// A message encoded: the topic, the CDR payload (valid until the next `encode_*`) and the
/// wall-clock time for the attachment.
#[derive(Clone, Copy, Debug)]
pub struct Encoded<'a> {
    /// The ROS topic.
    pub topic: TopicId,
    /// The CDR payload, encapsulation header included.
    pub payload: &'a [u8],
    /// The message's stamp as wall-clock ns since the UNIX epoch.
    pub source_timestamp_ns: i64,
}

/// The name of the gateway's ROS node (in namespace `/<c>`).
pub const NODE_NAME: &str = "dqcell_gateway";

/// The cell's name as a ROS name token: `-` written `_`, `cell_` before a leading digit.
#[must_use]
pub fn ros_name(cell: &str) -> String {
    let s = cell.replace('-', "_");
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        format!("cell_{s}")
    } else {
        s
    }
}

/// Most transforms one `/tf` message of the view carries: `link_0`, the joints, the tool,
/// `end_effector` and `control`.
const MAX_TF: usize = MAX_JOINTS + 4;

/// The ROS 2 view of one cell. Built once; every `encode_*` reuses one buffer.
#[derive(Debug)]
pub struct RosView {
    settings: RosSettings,
    namespace: String,
    topics: Vec<TopicInfo>,
    fixed: UrdfChain,
    names: UrdfNames,
    /// The free joints' names, in `q` order.
    joint_names: Vec<String>,
    /// Index in the chain of each free joint.
    free_index: Vec<usize>,
    end_effector: String,
    compliant: String,
    desired: String,
    control: String,
    control_in_flange: UnitDualQuat,
    robot_description: String,
    diagnostic_name: String,
    buf: Vec<u8>,
    scratch: [String; 8],
}

fn to_pose(x: &UnitDualQuat) -> Pose {
    let p = x.translation();
    let r = x.rotation().quat();
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: p.z,
        },
        orientation: Quaternion {
            x: r.x,
            y: r.y,
            z: r.z,
            w: r.w,
        },
    }
}

fn to_transform(x: &UnitDualQuat) -> Transform {
    let p = to_pose(x);
    Transform {
        translation: Vector3 {
            x: p.position.x,
            y: p.position.y,
            z: p.position.z,
        },
        rotation: p.orientation,
    }
}

/// `wall = monotonic + offset` as a ROS [`Time`] and as ns.
///
/// # Errors
/// [`EncodeError::StampOutOfRange`] before 1970 or past `i32::MAX` seconds.
pub fn wall_stamp(monotonic_ns: u64, offset_ns: i64) -> Result<(Time, i64), EncodeError> {
    let wall = i128::from(monotonic_ns) + i128::from(offset_ns);
    let sec = wall.div_euclid(1_000_000_000);
    let nanosec = wall.rem_euclid(1_000_000_000);
    match (
        i32::try_from(sec),
        u32::try_from(nanosec),
        i64::try_from(wall),
    ) {
        (Ok(sec), Ok(nanosec), Ok(ns)) if sec >= 0 => Ok((Time { sec, nanosec }, ns)),
        _ => Err(EncodeError::StampOutOfRange { wall_ns: wall }),
    }
}

fn stamped<'a>(
    stamp: Time,
    parent: &'a str,
    child: &'a str,
    x: &UnitDualQuat,
) -> TransformStamped<'a> {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent,
        },
        child_frame_id: child,
        transform: to_transform(x),
    }
}

fn pose_of(topic: TopicId, v: &[f64; 8]) -> Result<UnitDualQuat, EncodeError> {
    UnitDualQuat::try_from_array(v).map_err(|reason| EncodeError::NotAPose { topic, reason })
}

impl RosView {
    /// The view of the cell in `settings`, whose robot is `chain`.
    ///
    /// # Errors
    /// [`RosViewError`] naming what is wrong: the cell name, the domain, the control frame, a
    /// chain longer than the bus carries.
    pub fn new(settings: RosSettings, chain: &SerialChain) -> Result<RosView, RosViewError> {
        bus::validate_cell_name(&settings.cell).map_err(|reason| RosViewError::BadCellName {
            cell: settings.cell.clone(),
            reason,
        })?;
        if settings.domain_id > MAX_DOMAIN_ID {
            return Err(RosViewError::DomainId(settings.domain_id));
        }
        let control_in_flange = UnitDualQuat::try_from_array(&settings.control_in_flange)
            .map_err(RosViewError::ControlFrame)?;
        if chain.joint_count() > MAX_JOINTS {
            return Err(RosViewError::TooManyJoints(chain.joint_count()));
        }
        let c = ros_name(&settings.cell);
        let namespace = format!("/{c}");
        let fixed = UrdfChain::new(chain).map_err(|e| RosViewError::Model(e.to_string()))?;
        let names = UrdfNames::new(&c, chain.joint_count());
        let free_index: Vec<usize> = chain.active_joints().to_vec();
        let joint_names = free_index
            .iter()
            .filter_map(|&i| names.joints.get(i).cloned())
            .collect();
        let robot_description = urdf(&c, chain, &fixed, &names);
        let topics = TopicId::ALL
            .iter()
            .map(|&id| {
                let suffix = id.suffix();
                let name = if suffix.starts_with('/') {
                    suffix.to_string()
                } else {
                    format!("{namespace}/{suffix}")
                };
                let (ros_type, dds_type, hash) = id.ros_type();
                let type_hash = settings.distro.type_hash(hash);
                TopicInfo {
                    id,
                    key_expr: topic_key_expr(settings.domain_id, &name, dds_type, type_hash),
                    name,
                    ros_type,
                    dds_type,
                    type_hash,
                    qos: id.qos(),
                }
            })
            .collect();
        Ok(RosView {
            end_effector: format!("{c}/end_effector"),
            compliant: format!("{c}/compliant"),
            desired: format!("{c}/desired"),
            control: format!("{c}/control"),
            diagnostic_name: format!("dqcell: {}", settings.cell),
            settings,
            namespace,
            topics,
            fixed,
            names,
            joint_names,
            free_index,
            control_in_flange,
            robot_description,
            buf: Vec::with_capacity(1024),
            scratch: Default::default(),
        })
    }

    /// The settings it was made with.
    #[must_use]
    pub fn settings(&self) -> &RosSettings {
        &self.settings
    }

    /// The node's namespace, `/<c>`.
    #[must_use]
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The topics, indexed by [`TopicId::index`].
    #[must_use]
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// One topic.
    #[must_use]
    pub fn topic(&self, id: TopicId) -> &TopicInfo {
        &self.topics[id.index()]
    }

    /// The joint names of `joint_states`, in `q` order (the URDF's free joints).
    #[must_use]
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The URDF published on `robot_description`.
    #[must_use]
    pub fn robot_description(&self) -> &str {
        &self.robot_description
    }

    /// The URDF's link and joint names.
    #[must_use]
    pub fn urdf_names(&self) -> &UrdfNames {
        &self.names
    }

    fn node_parts<'a>(&'a self, zid: &'a str, node_id: u32) -> NodeTokenParts<'a> {
        NodeTokenParts {
            domain_id: self.settings.domain_id,
            zid,
            node_id,
            enclave: "/",
            namespace: &self.namespace,
            name: NODE_NAME,
        }
    }

    /// The liveliness token of the gateway's node `/<c>/dqcell_gateway`, for the session `zid`
    /// and the node id the caller gives it.
    ///
    /// # Errors
    /// [`BadSessionId`] if `zid` is not a session id.
    pub fn node_token(&self, zid: &str, node_id: u32) -> Result<String, BadSessionId> {
        node_token(&self.node_parts(zid, node_id))
    }

    /// The liveliness token of the publisher of `topic`, with the entity id the caller gives
    /// it (distinct within the node).
    ///
    /// # Errors
    /// [`BadSessionId`] if `zid` is not a session id.
    pub fn publisher_token(
        &self,
        topic: TopicId,
        zid: &str,
        node_id: u32,
        entity_id: u32,
    ) -> Result<String, BadSessionId> {
        let t = self.topic(topic);
        publisher_token(
            &self.node_parts(zid, node_id),
            entity_id,
            &t.name,
            t.dds_type,
            t.type_hash,
            &t.qos,
        )
    }

    fn done(&self, topic: TopicId, source_timestamp_ns: i64) -> Encoded<'_> {
        Encoded {
            topic,
            payload: &self.buf,
            source_timestamp_ns,
        }
    }

    /// `/<c>/joint_states` from a robot state: names, q, qd, tau of its `n` joints.
    ///
    /// # Errors
    /// [`EncodeError`]: an invalid message, `n` above the chain's free joints, a non-finite
    /// q, qd or tau, a stamp out of range.
    pub fn encode_joint_states(
        &mut self,
        s: &RobotState,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let topic = TopicId::JointStates;
        if !s.header.is_valid() {
            return Err(EncodeError::NotValid { topic });
        }
        let n = s.n as usize;
        if n > self.joint_names.len() {
            return Err(EncodeError::JointCount {
                n: s.n,
                dof: self.joint_names.len(),
            });
        }
        for (field, v) in [("q", &s.q[..n]), ("qd", &s.qd[..n]), ("tau", &s.tau[..n])] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(EncodeError::NotFinite { topic, field });
            }
        }
        let (stamp, ns) = wall_stamp(s.header.timestamp_ns, offset_ns)?;
        let msg = JointState {
            header: Header {
                stamp,
                frame_id: "",
            },
            name: &self.joint_names[..n],
            position: &s.q[..n],
            velocity: &s.qd[..n],
            effort: &s.tau[..n],
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    fn encode_pose(
        &mut self,
        topic: TopicId,
        valid: bool,
        stamp_ns: u64,
        v: &[f64; 8],
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        if !valid {
            return Err(EncodeError::NotValid { topic });
        }
        let x = pose_of(topic, v)?;
        let (stamp, ns) = wall_stamp(stamp_ns, offset_ns)?;
        let msg = PoseStamped {
            header: Header {
                stamp,
                frame_id: &self.names.base,
            },
            pose: to_pose(&x),
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    /// `/<c>/pose`: the measured end-effector pose x in `<c>/base`.
    ///
    /// # Errors
    /// [`EncodeError`]: an invalid message, a pose that is not one, a stamp out of range.
    pub fn encode_measured_pose(
        &mut self,
        s: &RobotState,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let h = s.header;
        self.encode_pose(
            TopicId::Pose,
            h.is_valid(),
            h.timestamp_ns,
            &s.pose,
            offset_ns,
        )
    }

    /// `/<c>/compliant_pose`: x_c in `<c>/base`.
    ///
    /// # Errors
    /// As [`RosView::encode_measured_pose`].
    pub fn encode_compliant_pose(
        &mut self,
        r: &CompliantReference,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let h = r.header;
        self.encode_pose(
            TopicId::CompliantPose,
            h.is_valid(),
            h.timestamp_ns,
            &r.x,
            offset_ns,
        )
    }

    /// `/<c>/desired_pose`: x_d in `<c>/base`.
    ///
    /// # Errors
    /// As [`RosView::encode_measured_pose`].
    pub fn encode_desired_pose(
        &mut self,
        r: &CompliantReference,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let h = r.header;
        self.encode_pose(
            TopicId::DesiredPose,
            h.is_valid(),
            h.timestamp_ns,
            &r.goal,
            offset_ns,
        )
    }

    /// `/<c>/wrench`: the compensated wrench `[f; m]` at the control frame, in `<c>/control`.
    ///
    /// # Errors
    /// [`EncodeError`]: an invalid message, a non-finite component, a stamp out of range.
    pub fn encode_wrench(
        &mut self,
        w: &WrenchState,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let topic = TopicId::Wrench;
        if !w.header.is_valid() {
            return Err(EncodeError::NotValid { topic });
        }
        let f = w.compensated;
        if !f.iter().all(|v| v.is_finite()) {
            return Err(EncodeError::NotFinite {
                topic,
                field: "compensated",
            });
        }
        let (stamp, ns) = wall_stamp(w.header.timestamp_ns, offset_ns)?;
        let msg = WrenchStamped {
            header: Header {
                stamp,
                frame_id: &self.control,
            },
            wrench: Wrench {
                force: Vector3 {
                    x: f[0],
                    y: f[1],
                    z: f[2],
                },
                torque: Vector3 {
                    x: f[3],
                    y: f[4],
                    z: f[5],
                },
            },
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    /// `/tf` from a robot state: every URDF link posed from the measured joints (`link_0` in
    /// `base`, each `link_i` in `link_{i-1}`, `tool` in `link_n`), `end_effector` (x) in `base`
    /// and `control` in `end_effector`.
    ///
    /// # Errors
    /// [`EncodeError`]: an invalid message, a pose that is not one, a non-finite joint, `n`
    /// not the chain's free joints, a stamp out of range.
    pub fn encode_tf_state(
        &mut self,
        s: &RobotState,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let topic = TopicId::Tf;
        if !s.header.is_valid() {
            return Err(EncodeError::NotValid { topic });
        }
        if s.n as usize != self.free_index.len() {
            return Err(EncodeError::JointCount {
                n: s.n,
                dof: self.free_index.len(),
            });
        }
        if !s.q.iter().all(|v| v.is_finite()) {
            return Err(EncodeError::NotFinite { topic, field: "q" });
        }
        let x = pose_of(topic, &s.pose)?;
        let (stamp, ns) = wall_stamp(s.header.timestamp_ns, offset_ns)?;
        let names = &self.names;
        let mut q_full = [0.0; MAX_JOINTS];
        for (k, &i) in self.free_index.iter().enumerate() {
            if let (Some(slot), Some(v)) = (q_full.get_mut(i), s.q.get(k)) {
                *slot = *v;
            }
        }
        let mut out = [TransformStamped::default(); MAX_TF];
        let mut len = 0;
        let mut push = |t| {
            if let Some(slot) = out.get_mut(len) {
                *slot = t;
                len += 1;
            }
        };
        push(stamped(
            stamp,
            &names.base,
            &names.links[0],
            &self.fixed.base,
        ));
        for (i, (q, pair)) in q_full.iter().zip(names.links.windows(2)).enumerate() {
            let xi = self.fixed.joint_transform(i, *q);
            push(stamped(stamp, &pair[0], &pair[1], &xi));
        }
        let last = &names.links[self.fixed.origins.len()];
        push(stamped(stamp, last, &names.tool, &self.fixed.tool));
        push(stamped(stamp, &names.base, &self.end_effector, &x));
        push(stamped(
            stamp,
            &self.end_effector,
            &self.control,
            &self.control_in_flange,
        ));
        let msg = TfMessage {
            transforms: &out[..len],
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    /// `/tf` from a compliant reference: `compliant` (x_c) and `desired` (x_d) in `base`.
    ///
    /// # Errors
    /// [`EncodeError`]: an invalid message, a pose that is not one, a stamp out of range.
    pub fn encode_tf_reference(
        &mut self,
        r: &CompliantReference,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let topic = TopicId::Tf;
        if !r.header.is_valid() {
            return Err(EncodeError::NotValid { topic });
        }
        let xc = pose_of(topic, &r.x)?;
        let xd = pose_of(topic, &r.goal)?;
        let (stamp, ns) = wall_stamp(r.header.timestamp_ns, offset_ns)?;
        let header = Header {
            stamp,
            frame_id: &self.names.base,
        };
        let out = [
            TransformStamped {
                header,
                child_frame_id: &self.compliant,
                transform: to_transform(&xc),
            },
            TransformStamped {
                header,
                child_frame_id: &self.desired,
                transform: to_transform(&xd),
            },
        ];
        encode_into(&TfMessage { transforms: &out }, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    /// `/diagnostics` from the cell's status: one status named `dqcell: <cell>`, hardware id
    /// the cell, level [`diagnostic_level`], message the supervisor's text (or the state's
    /// name), and the values `state`, `cause`, `cause_text`, `limit`, `value`, `alive`.
    ///
    /// # Errors
    /// [`EncodeError::StampOutOfRange`]. An invalid status is still published, as level STALE.
    pub fn encode_diagnostics(
        &mut self,
        c: &CellStatus,
        offset_ns: i64,
    ) -> Result<Encoded<'_>, EncodeError> {
        let topic = TopicId::Diagnostics;
        let (stamp, ns) = wall_stamp(c.header.timestamp_ns, offset_ns)?;
        let level = diagnostic_level(c);
        let state = state_name(c.state);
        let [s_cause, s_cause_text, s_limit, s_value, s_alive, s_seq, ..] = &mut self.scratch;
        for s in [
            &mut *s_cause,
            &mut *s_cause_text,
            &mut *s_limit,
            &mut *s_value,
            &mut *s_alive,
            &mut *s_seq,
        ] {
            s.clear();
        }
        let _ = write!(s_cause, "{}", c.cause);
        s_cause_text.push_str(&bus::cause::cause_text(c.cause));
        let _ = write!(s_limit, "{}", c.limit);
        let _ = write!(s_value, "{}", c.value);
        for p in Process::ALL {
            if c.alive & p.bit() != 0 {
                if !s_alive.is_empty() {
                    s_alive.push(',');
                }
                s_alive.push_str(p.name());
            }
        }
        let _ = write!(s_seq, "{}", c.header.sequence);
        let text = c.text();
        let values = [
            KeyValue {
                key: "state",
                value: state,
            },
            KeyValue {
                key: "cause",
                value: s_cause,
            },
            KeyValue {
                key: "cause_text",
                value: s_cause_text,
            },
            KeyValue {
                key: "limit",
                value: s_limit,
            },
            KeyValue {
                key: "value",
                value: s_value,
            },
            KeyValue {
                key: "alive",
                value: s_alive,
            },
            KeyValue {
                key: "sequence",
                value: s_seq,
            },
        ];
        let status = [DiagnosticStatus {
            level,
            name: &self.diagnostic_name,
            message: if text.is_empty() { state } else { text },
            hardware_id: &self.settings.cell,
            values: &values,
        }];
        let msg = DiagnosticArray {
            header: Header {
                stamp,
                frame_id: "",
            },
            status: &status,
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(topic, ns))
    }

    /// `/<c>/robot_description`: the URDF, once, at `wall_ns` (the gateway's start; the
    /// message has no stamp, the attachment does).
    ///
    /// # Errors
    /// [`EncodeError::Cdr`] (none expected).
    pub fn encode_robot_description(&mut self, wall_ns: i64) -> Result<Encoded<'_>, EncodeError> {
        let msg = RosString {
            data: &self.robot_description,
        };
        encode_into(&msg, &mut self.buf).map_err(EncodeError::Cdr)?;
        Ok(self.done(TopicId::RobotDescription, wall_ns))
    }

    /// Every topic a robot state feeds (`joint_states`, `pose`, `/tf`), each handed to `f` as
    /// it is encoded; the first error stops it.
    ///
    /// # Errors
    /// The first [`EncodeError`].
    pub fn encode_state(
        &mut self,
        s: &RobotState,
        offset_ns: i64,
        mut f: impl FnMut(Encoded<'_>),
    ) -> Result<(), EncodeError> {
        f(self.encode_joint_states(s, offset_ns)?);
        f(self.encode_measured_pose(s, offset_ns)?);
        f(self.encode_tf_state(s, offset_ns)?);
        Ok(())
    }

    /// Every topic a compliant reference feeds (`compliant_pose`, `desired_pose`, `/tf`).
    ///
    /// # Errors
    /// The first [`EncodeError`].
    pub fn encode_reference(
        &mut self,
        r: &CompliantReference,
        offset_ns: i64,
        mut f: impl FnMut(Encoded<'_>),
    ) -> Result<(), EncodeError> {
        f(self.encode_compliant_pose(r, offset_ns)?);
        f(self.encode_desired_pose(r, offset_ns)?);
        f(self.encode_tf_reference(r, offset_ns)?);
        Ok(())
    }

    /// The GID of a topic's publisher, from its token ([`rmw::gid`]).
    ///
    /// # Errors
    /// [`BadSessionId`] if `zid` is not a session id.
    pub fn publisher_gid(
        &self,
        topic: TopicId,
        zid: &str,
        node_id: u32,
        entity_id: u32,
    ) -> Result<[u8; 16], BadSessionId> {
        Ok(rmw::gid(
            &self.publisher_token(topic, zid, node_id, entity_id)?,
        ))
    }
}

/// The state's name: `starting`, `running`, `holding`, `stopped` or `unknown`.
#[must_use]
pub fn state_name(state: u32) -> &'static str {
    match state {
        CellStatus::STARTING => "starting",
        CellStatus::RUNNING => "running",
        CellStatus::HOLDING => "holding",
        CellStatus::STOPPED => "stopped",
        _ => "unknown",
    }
}

/// The diagnostic level of a status: OK while starting or running, WARN while holding, ERROR
/// when stopped, STALE for an unknown state or an invalid message.
#[must_use]
pub fn diagnostic_level(c: &CellStatus) -> u8 {
    if !c.header.is_valid() {
        return DiagnosticStatus::STALE;
    }
    match c.state {
        CellStatus::STARTING | CellStatus::RUNNING => DiagnosticStatus::OK,
        CellStatus::HOLDING => DiagnosticStatus::WARN,
        CellStatus::STOPPED => DiagnosticStatus::ERROR,
        _ => DiagnosticStatus::STALE,
    }
}
