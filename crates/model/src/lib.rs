//! Robot models (thesis section 3.6, Appendices A-B): serial chains in standard or modified DH,
//! their forward and differential kinematics, rigid-body dynamics with motor inertia, the
//! cooperative dual task-space, the holonomic base and the whole body of a bimanual mobile
//! manipulator; robot descriptions in TOML.
//!
//! As in Pinocchio, a model (what the robot is: [`SerialChain`]) is immutable and separate from
//! its data (all working memory: [`ChainData`]), allocated once from the model. Each algorithm
//! is a free function over both that writes its result into the data and returns a reference to
//! it; none allocates. Data made for a chain of another shape (joint count, degrees of
//! freedom) is refused with a [`SizeError`] naming `data joints` or `data dof`, before anything
//! is written.

mod chain;
mod spatial;

pub mod linalg;

pub mod dynamics;
pub mod kinematics;

pub use chain::{
    ChainBuildError, ChainData, ChainParams, DhConvention, DhRow, JointLimits, LinkInertia,
    MotorInertia, SerialChain, SizeError,
};
pub use linalg::NotPositiveDefinite;

pub mod cooperative;
pub mod description;
pub mod mobile;
pub mod whole_body;

pub use description::{
    Description, DescriptionError, DescriptionSource, DescriptionWarning, Robot,
};
pub use whole_body::{BimanualMobile, BimanualMobileData};
