//! The ROS 2 message types of the view, as serde structs that serialize to their CDR form.
//!
//! Fields are in the order of the `.msg` definitions (CDR has no field names: the order is the
//! format). Strings and sequences are borrowed (`&str`, `&[T]`), so a message is built on the
//! stack over data the caller already holds and encodes without allocating
//! ([`crate::cdr::encode_into`]). A fixed-size array would serialize without a length; every
//! array here is an unbounded sequence, as in the `.msg` files, and is written with its `u32`
//! length.
//!
//! Each top-level type implements [`RosType`]: its ROS 2 name, its DDS name (the form rmw_zenoh
//! puts in key expressions) and its Jazzy type hash (RIHS01, REP-2016), checked against the
//! fixtures of `tools/reference/ros2_types.py`.

use serde::Serialize;

/// A ROS 2 message type: its names and its Jazzy type hash.
pub trait RosType {
    /// `package/msg/Name`, as `ros2 topic list -t` prints it.
    const NAME: &'static str;
    /// `package::msg::dds_::Name_`, the type name rmw_zenoh puts in key expressions.
    const DDS_NAME: &'static str;
    /// The RIHS01 type hash of the type in ROS 2 Jazzy (`RIHS01_` and 64 hex digits).
    const HASH: &'static str;
}

macro_rules! ros_type {
    ($t:ident $(<$l:lifetime $(, $g:ident)?>)?, $pkg:literal, $name:literal, $hash:literal) => {
        impl$(<$l $(, $g: Serialize)?>)? RosType for $t$(<$l $(, $g)?>)? {
            const NAME: &'static str = concat!($pkg, "/msg/", $name);
            const DDS_NAME: &'static str = concat!($pkg, "::msg::dds_::", $name, "_");
            const HASH: &'static str = $hash;
        }
    };
}

/// `builtin_interfaces/msg/Time`: wall-clock time since the UNIX epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Header<'a> {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: &'a str,
}

/// `std_msgs/msg/String`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RosString<'a> {
    /// The text.
    pub data: &'a str,
}

/// `sensor_msgs/msg/JointState`. An empty sequence means "not given".
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointState<'a, S = String> {
    /// Stamp and frame (the frame is unused by ROS tools).
    pub header: Header<'a>,
    /// Joint names, as in the URDF.
    pub name: &'a [S],
    /// Positions, rad.
    pub position: &'a [f64],
    /// Velocities, rad/s.
    pub velocity: &'a [f64],
    /// Efforts, N m.
    pub effort: &'a [f64],
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`: `w + i x + j y + k z`, written x, y, z, w.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    /// Coefficient of `i`.
    pub x: f64,
    /// Coefficient of `j`.
    pub y: f64,
    /// Coefficient of `k`.
    pub z: f64,
    /// Real part.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity rotation (ROS's default is also `w = 1`).
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PoseStamped<'a> {
    /// Stamp and the frame the pose is in.
    pub header: Header<'a>,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Moment, N m.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WrenchStamped<'a> {
    /// Stamp and the frame the wrench is in.
    pub header: Header<'a>,
    /// The wrench.
    pub wrench: Wrench,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Transform {
    /// Translation of the child's origin in the parent, m.
    pub translation: Vector3,
    /// Rotation of the child in the parent.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TransformStamped<'a> {
    /// Stamp and the parent frame.
    pub header: Header<'a>,
    /// The child frame.
    pub child_frame_id: &'a str,
    /// The child in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TfMessage<'a> {
    /// The transforms.
    pub transforms: &'a [TransformStamped<'a>],
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct KeyValue<'a> {
    /// What the value is.
    pub key: &'a str,
    /// The value, as text.
    pub value: &'a str,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DiagnosticStatus<'a> {
    /// [`DiagnosticStatus::OK`], [`DiagnosticStatus::WARN`], [`DiagnosticStatus::ERROR`] or
    /// [`DiagnosticStatus::STALE`] (a `byte` in the `.msg`: one octet in CDR).
    pub level: u8,
    /// What is being reported on.
    pub name: &'a str,
    /// A sentence on its state.
    pub message: &'a str,
    /// The hardware it is about.
    pub hardware_id: &'a str,
    /// Named values.
    pub values: &'a [KeyValue<'a>],
}

impl DiagnosticStatus<'_> {
    /// `level`: fine.
    pub const OK: u8 = 0;
    /// `level`: a warning.
    pub const WARN: u8 = 1;
    /// `level`: an error.
    pub const ERROR: u8 = 2;
    /// `level`: no recent data.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DiagnosticArray<'a> {
    /// Stamp (no frame).
    pub header: Header<'a>,
    /// One status per reported item.
    pub status: &'a [DiagnosticStatus<'a>],
}

ros_type!(
    Time,
    "builtin_interfaces",
    "Time",
    "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"
);
ros_type!(
    Header<'a>,
    "std_msgs",
    "Header",
    "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
);
ros_type!(
    RosString<'a>,
    "std_msgs",
    "String",
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
);
ros_type!(
    JointState<'a, S>,
    "sensor_msgs",
    "JointState",
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
);
ros_type!(
    Point,
    "geometry_msgs",
    "Point",
    "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"
);
ros_type!(
    Quaternion,
    "geometry_msgs",
    "Quaternion",
    "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684"
);
ros_type!(
    Pose,
    "geometry_msgs",
    "Pose",
    "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa"
);
ros_type!(
    PoseStamped<'a>,
    "geometry_msgs",
    "PoseStamped",
    "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
);
ros_type!(
    Vector3,
    "geometry_msgs",
    "Vector3",
    "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"
);
ros_type!(
    Wrench,
    "geometry_msgs",
    "Wrench",
    "RIHS01_018e8519d57c16adbe97c9fe1460ef21fec7e31bc541de3d653a35895677ce52"
);
ros_type!(
    WrenchStamped<'a>,
    "geometry_msgs",
    "WrenchStamped",
    "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77"
);
ros_type!(
    Transform,
    "geometry_msgs",
    "Transform",
    "RIHS01_beb83fbe698636351461f6f35d1abb20010c43d55374d81bd041f1ba2581fddc"
);
ros_type!(
    TransformStamped<'a>,
    "geometry_msgs",
    "TransformStamped",
    "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206"
);
ros_type!(
    TfMessage<'a>,
    "tf2_msgs",
    "TFMessage",
    "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
);
ros_type!(
    KeyValue<'a>,
    "diagnostic_msgs",
    "KeyValue",
    "RIHS01_d68081eaa540288c5440753baecef0c4e16e81a5f78ad68902ded5100413bb42"
);
ros_type!(
    DiagnosticStatus<'a>,
    "diagnostic_msgs",
    "DiagnosticStatus",
    "RIHS01_b0e3e692ea2d54a8af2f4ef1930e81556a2db55216b771f8a7d2724ed47bf0e4"
);
ros_type!(
    DiagnosticArray<'a>,
    "diagnostic_msgs",
    "DiagnosticArray",
    "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
);
