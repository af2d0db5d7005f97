//! The cell as ROS 2 topics (issue 17, point 4): what a machine running ROS 2 with rmw_zenoh
//! sees with `ros2 topic list` / `echo`, without ROS 2 on the cell's host.
//!
//! A pure library, no I/O and no Zenoh: the gateway process opens the Zenoh session, declares
//! the publishers and liveliness tokens this crate names, and puts the payloads and attachments
//! it encodes (`docs/ros2.md`).
//!
//! - [`msg`]: the ROS message types as serde structs over borrowed data; [`cdr`]: their CDR
//!   form with the encapsulation header, into a reused buffer;
//! - [`rmw`]: rmw_zenoh's key expressions, liveliness tokens, QoS strings, attachment and GID;
//!   Jazzy or Humble ([`rmw::Distro`]);
//! - [`urdf`]: a URDF of the robot from its description, for `robot_description`;
//! - [`RosView`]: the topics of one cell and the encoding of its bus messages.
//!
//! Type hashes and CDR bytes are checked against the fixtures of
//! `tools/reference/ros2_types.py` (rosbags, an independent implementation of ROS 2's type
//! system), the URDF's kinematics against Pinocchio's reading of it.

pub mod cdr;
pub mod msg;
pub mod rmw;
pub mod urdf;
mod view;

pub use view::{
    EncodeError, Encoded, NODE_NAME, RosSettings, RosView, RosViewError, TopicId, TopicInfo,
    diagnostic_level, ros_name, state_name, wall_stamp,
};
