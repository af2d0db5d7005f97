//! A serial chain of revolute joints: the model (what the robot is, immutable) and its data
//! (all working memory, allocated once from the model), as in Pinocchio.

use core::fmt;

use dq::{Mat3, UnitDualQuat, UnitQuat, Vec3};
use nalgebra::{DMatrix, DVector};

use crate::spatial::{Force, Motion, SpatialInertia};

/// The Denavit-Hartenberg convention of a chain's table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DhConvention {
    /// Standard DH (the LBR4+, Appendix A): `x^{i-1}_i = rot_z(theta_i + q_i) trans_z(d_i)
    /// trans_x(a_i) rot_x(alpha_i)`; joint `i` turns about `z_{i-1}`.
    Standard,
    /// Modified DH (the LWR4+, Appendix B): `x^{i-1}_i = rot_x(alpha_i) trans_x(a_i)
    /// rot_z(theta_i + q_i) trans_z(d_i)`, row `i` holding `alpha_{i-1}, a_{i-1}`; joint `i` turns
    /// about `z_i`.
    Modified,
}

/// One row of a DH table: the joint offset `theta`, `d`, `a` (m) and `alpha` (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    /// Joint angle offset (rad), added to `q_i`.
    pub theta: f64,
    /// Offset along z (m).
    pub d: f64,
    /// Length along x (m).
    pub a: f64,
    /// Twist about x (rad).
    pub alpha: f64,
}

/// A link's inertial parameters, given at its centre of mass in the link's DH frame (as in
/// Tables A.2-A.4 and B.2-B.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkInertia {
    /// Mass (kg), positive.
    pub mass: f64,
    /// Centre of mass in the link's DH frame (m).
    pub com: Vec3,
    /// Inertia tensor about the centre of mass, in the link's DH frame axes (kg m^2), symmetric
    /// positive definite.
    pub inertia: Mat3,
}

/// A joint's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position (rad).
    pub position_min: f64,
    /// Highest position (rad).
    pub position_max: f64,
    /// Speed limit (rad/s), positive.
    pub velocity: f64,
    /// Torque limit (N m), positive.
    pub torque: f64,
}

/// Everything that defines a chain, before it is compiled into a [`SerialChain`].
#[derive(Clone, Debug, PartialEq)]
pub struct ChainParams {
    /// A name for messages.
    pub name: String,
    /// The DH convention of `dh`.
    pub convention: DhConvention,
    /// One row per joint.
    pub dh: Vec<DhRow>,
    /// The pose of the first DH frame in the chain's reference frame (`x^{ref}_0`).
    pub base: UnitDualQuat,
    /// The end-effector in the last DH frame (`x^n_eff`).
    pub tool: UnitDualQuat,
    /// One per joint: link `i` is the body joint `i` moves.
    pub links: Vec<LinkInertia>,
    /// Reflected motor inertias `eta_i theta_i^2` (kg m^2), the diagonal of `Mm` (3.53).
    pub motor_inertia: Vec<f64>,
    /// One per joint.
    pub limits: Vec<JointLimits>,
    /// Gravity in the reference frame (m/s^2).
    pub gravity: Vec3,
}

/// Why a chain could not be built. The description loader reports the same causes with the
/// file and key.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainBuildError {
    /// A per-joint list does not have one entry per DH row.
    WrongLength {
        /// Which list.
        what: &'static str,
        /// The number of DH rows.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// A chain needs at least one joint.
    NoJoints,
    /// A locked joint's index is not a joint of the chain.
    NoSuchJoint {
        /// The index given (0-based).
        index: usize,
        /// The number of joints.
        joints: usize,
    },
    /// Every joint would be locked: a chain needs one degree of freedom.
    NoFreeJoints,
    /// A value is NaN or infinite.
    NotFinite {
        /// Which value.
        what: String,
    },
}

impl fmt::Display for ChainBuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChainBuildError::WrongLength {
                what,
                expected,
                got,
            } => write!(
                f,
                "{what} has {got} entries, the chain has {expected} joints"
            ),
            ChainBuildError::NoJoints => write!(f, "the chain has no joints"),
            ChainBuildError::NoSuchJoint { index, joints } => {
                write!(
                    f,
                    "joint index {index} is out of range (the chain has {joints} joints)"
                )
            }
            ChainBuildError::NoFreeJoints => write!(f, "every joint would be locked"),
            ChainBuildError::NotFinite { what } => write!(f, "{what} is not finite"),
        }
    }
}

impl std::error::Error for ChainBuildError {}

/// An argument of the wrong length was passed to an algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SizeError {
    /// The argument's name (`q`, `qd`, ...).
    pub argument: &'static str,
    /// The length the model needs.
    pub expected: usize,
    /// The length given.
    pub got: usize,
}

impl fmt::Display for SizeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} has {} entries, the model needs {}",
            self.argument, self.got, self.expected
        )
    }
}

impl std::error::Error for SizeError {}

/// A joint compiled for the algorithms: the joint frame `J_i = K_{i-1} pre_i` turns about its
/// own z by `theta_i + q_i` into `K_i`; the link's DH frame is `K_i post_i`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CompiledJoint {
    pub pre: UnitDualQuat,
    pub post: UnitDualQuat,
    pub theta: f64,
    pub mass: f64,
    /// Centre of mass in `K_i`.
    pub com: Vec3,
    /// Inertia about the centre of mass, in `K_i` axes.
    pub inertia: Mat3,
}

/// A serial chain, compiled and immutable. Build its working memory with [`ChainData::new`].
///
/// Joints may be locked at fixed positions ([`SerialChain::with_locked`]): a locked joint keeps
/// its link, rigidly attached to the previous one, and drops out of `q` and of every Jacobian
/// column, mass-matrix row and torque.
#[derive(Clone, Debug)]
pub struct SerialChain {
    params: ChainParams,
    locked: Vec<Option<f64>>,
    active: Vec<usize>,
    pub(crate) joints: Vec<CompiledJoint>,
    /// `K_n` to the end-effector: `post_n tool`.
    pub(crate) ee_offset: UnitDualQuat,
}

fn rot_x(alpha: f64) -> UnitDualQuat {
    let (s, c) = (0.5 * alpha).sin_cos();
    UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(dq::Quat::new(c, s, 0.0, 0.0)))
}

fn trans(x: f64, y: f64, z: f64) -> UnitDualQuat {
    UnitDualQuat::from_translation(&Vec3::new(x, y, z))
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), ChainBuildError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ChainBuildError::NotFinite {
            what: what.to_string(),
        })
    }
}

impl SerialChain {
    /// Compiles `params`. Physical plausibility (positive masses, positive definite tensors,
    /// ordered limits) is the description loader's job; here only lengths and finiteness.
    pub fn new(params: ChainParams) -> Result<SerialChain, ChainBuildError> {
        let n = params.dh.len();
        if n == 0 {
            return Err(ChainBuildError::NoJoints);
        }
        for (what, len) in [
            ("links", params.links.len()),
            ("motor_inertia", params.motor_inertia.len()),
            ("limits", params.limits.len()),
        ] {
            if len != n {
                return Err(ChainBuildError::WrongLength {
                    what,
                    expected: n,
                    got: len,
                });
            }
        }
        for (i, r) in params.dh.iter().enumerate() {
            check_finite(&format!("DH row {}", i + 1), &[r.theta, r.d, r.a, r.alpha])?;
        }
        for (i, l) in params.links.iter().enumerate() {
            check_finite(&format!("link {} mass", i + 1), &[l.mass])?;
            check_finite(&format!("link {} centre of mass", i + 1), l.com.as_slice())?;
            check_finite(&format!("link {} inertia", i + 1), l.inertia.as_slice())?;
        }
        check_finite("motor_inertia", &params.motor_inertia)?;
        check_finite("gravity", params.gravity.as_slice())?;
        check_finite("base", params.base.vec8().as_slice())?;
        check_finite("tool", params.tool.vec8().as_slice())?;

        let mut joints = Vec::with_capacity(n);
        let mut prev_post = UnitDualQuat::IDENTITY;
        for (r, l) in params.dh.iter().zip(&params.links) {
            let (pre, post) = match params.convention {
                DhConvention::Standard => (
                    prev_post,
                    trans(0.0, 0.0, r.d) * trans(r.a, 0.0, 0.0) * rot_x(r.alpha),
                ),
                DhConvention::Modified => (
                    prev_post * rot_x(r.alpha) * trans(r.a, 0.0, 0.0),
                    trans(0.0, 0.0, r.d),
                ),
            };
            // the link's centre of mass and inertia, from its DH frame B = K post into K
            let rp = post.rotation().rotation_matrix();
            let com = post.transform_point(&l.com);
            let inertia = rp * l.inertia * rp.transpose();
            joints.push(CompiledJoint {
                pre,
                post,
                theta: r.theta,
                mass: l.mass,
                com,
                inertia,
            });
            prev_post = post;
        }
        let ee_offset = prev_post * params.tool;
        Ok(SerialChain {
            locked: vec![None; n],
            active: (0..n).collect(),
            params,
            joints,
            ee_offset,
        })
    }

    /// The same chain with joints locked: `locks` holds `(index, position)` pairs, 0-based.
    /// Locking a joint that is already locked moves it to the new position.
    pub fn with_locked(&self, locks: &[(usize, f64)]) -> Result<SerialChain, ChainBuildError> {
        let mut c = self.clone();
        for &(i, q) in locks {
            if i >= c.locked.len() {
                return Err(ChainBuildError::NoSuchJoint {
                    index: i,
                    joints: c.locked.len(),
                });
            }
            if !q.is_finite() {
                return Err(ChainBuildError::NotFinite {
                    what: format!("locked position of joint {}", i + 1),
                });
            }
            c.locked[i] = Some(q);
        }
        c.active = (0..c.locked.len())
            .filter(|&i| c.locked[i].is_none())
            .collect();
        if c.active.is_empty() {
            return Err(ChainBuildError::NoFreeJoints);
        }
        Ok(c)
    }

    /// The parameters the chain was built from.
    #[must_use]
    pub fn params(&self) -> &ChainParams {
        &self.params
    }

    /// The chain's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.params.name
    }

    /// Degrees of freedom: the joints not locked, the length of `q`.
    #[must_use]
    pub fn dof(&self) -> usize {
        self.active.len()
    }

    /// All joints, locked or not.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The index (0-based, among all joints) of each degree of freedom.
    #[must_use]
    pub fn active_joints(&self) -> &[usize] {
        &self.active
    }

    /// The position of each joint, `None` for the free ones.
    #[must_use]
    pub fn locked(&self) -> &[Option<f64>] {
        &self.locked
    }

    /// The gravity vector in the reference frame.
    #[must_use]
    pub fn gravity(&self) -> Vec3 {
        self.params.gravity
    }

    /// The limits of each degree of freedom.
    pub fn active_limits(&self) -> impl Iterator<Item = &JointLimits> {
        self.active.iter().map(|&i| &self.params.limits[i])
    }

    /// The reflected motor inertia of each degree of freedom.
    pub fn active_motor_inertia(&self) -> impl Iterator<Item = f64> + '_ {
        self.active.iter().map(|&i| self.params.motor_inertia[i])
    }

    /// `data` was made for a chain of this shape (joint count and degrees of freedom), and `q`
    /// has one entry per degree of freedom: the first check of every algorithm, before it
    /// writes anything.
    pub(crate) fn check_q(&self, data: &ChainData, q: &[f64]) -> Result<(), SizeError> {
        for (argument, expected, got) in [
            ("data joints", self.joint_count(), data.q.len()),
            ("data dof", self.dof(), data.tau.len()),
        ] {
            if got != expected {
                return Err(SizeError {
                    argument,
                    expected,
                    got,
                });
            }
        }
        self.check("q", q)
    }

    pub(crate) fn check(&self, argument: &'static str, v: &[f64]) -> Result<(), SizeError> {
        if v.len() == self.dof() {
            Ok(())
        } else {
            Err(SizeError {
                argument,
                expected: self.dof(),
                got: v.len(),
            })
        }
    }
}

/// Whether the reflected motor inertia `Mm` of (3.53) is added to `M(q)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotorInertia {
    /// `M(q)` alone (3.52).
    Exclude,
    /// `M(q) + Mm` (3.53).
    Include,
}

/// The working memory of the algorithms on one [`SerialChain`]. Every output lives here and is
/// overwritten by the next call; nothing is allocated after [`ChainData::new`].
#[derive(Clone, Debug)]
pub struct ChainData {
    /// Full joint positions (locked ones at their lock).
    pub(crate) q: Vec<f64>,
    /// Full joint velocities (zero for locked).
    pub(crate) qd: Vec<f64>,
    /// A second full velocity-like vector (the `v` of `C(q, qd) v`, or `qdd`).
    pub(crate) aux: Vec<f64>,
    /// `K_i` in the reference frame, `i = 0..=n` (`K_0` is the base).
    pub(crate) frames: Vec<UnitDualQuat>,
    /// Joint axes as lines (unit twists) in the reference frame, one per joint.
    pub(crate) axes: Vec<Motion>,
    /// Joint origins (a point on each axis) in the reference frame.
    pub(crate) origins: Vec<Vec3>,
    /// The end-effector pose.
    pub(crate) ee: UnitDualQuat,
    pub(crate) velocities: Vec<Motion>,
    pub(crate) forces: Vec<Force>,
    pub(crate) inertias: Vec<SpatialInertia>,
    /// 8 x dof pose Jacobian (3.39).
    pub(crate) jacobian: DMatrix<f64>,
    /// 8 x dof its time derivative (3.40).
    pub(crate) jacobian_dot: DMatrix<f64>,
    /// 6 x dof geometric Jacobian.
    pub(crate) geometric: DMatrix<f64>,
    /// dof x dof mass matrix.
    pub(crate) mass: DMatrix<f64>,
    /// dof x dof scratch (Cholesky factor, eigen-decomposition).
    pub(crate) scratch: DMatrix<f64>,
    /// dof x dof eigenvectors of the last eigen-decomposition.
    pub(crate) vectors: DMatrix<f64>,
    /// dof torques, or any dof-sized result.
    pub(crate) tau: DVector<f64>,
    /// dof second result (forward dynamics, singular values).
    pub(crate) out: DVector<f64>,
}

impl ChainData {
    /// Allocates the working memory for `chain`.
    #[must_use]
    pub fn new(chain: &SerialChain) -> ChainData {
        let n = chain.joint_count();
        let m = chain.dof();
        ChainData {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            aux: vec![0.0; n],
            frames: vec![UnitDualQuat::IDENTITY; n + 1],
            axes: vec![Motion::ZERO; n],
            origins: vec![Vec3::zeros(); n],
            ee: UnitDualQuat::IDENTITY,
            velocities: vec![Motion::ZERO; n + 1],
            forces: vec![Force::ZERO; n],
            inertias: vec![SpatialInertia::ZERO; n],
            jacobian: DMatrix::zeros(8, m),
            jacobian_dot: DMatrix::zeros(8, m),
            geometric: DMatrix::zeros(6, m),
            mass: DMatrix::zeros(m, m),
            scratch: DMatrix::zeros(m, m),
            vectors: DMatrix::zeros(m, m),
            tau: DVector::zeros(m),
            out: DVector::zeros(m),
        }
    }

    /// The end-effector pose of the last kinematics call.
    #[must_use]
    pub fn end_effector(&self) -> &UnitDualQuat {
        &self.ee
    }

    /// The pose Jacobian of the last `pose_jacobian` call.
    #[must_use]
    pub fn jacobian(&self) -> &DMatrix<f64> {
        &self.jacobian
    }

    /// The pose Jacobian derivative of the last `pose_jacobian_derivative` call.
    #[must_use]
    pub fn jacobian_dot(&self) -> &DMatrix<f64> {
        &self.jacobian_dot
    }

    /// The mass matrix of the last `mass_matrix` call.
    #[must_use]
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }

    /// The frame `K_i` (`i = 0` the base, `i = 1..=n` after joint `i` turned) of the last
    /// kinematics call.
    #[must_use]
    pub fn joint_frame(&self, i: usize) -> Option<&UnitDualQuat> {
        self.frames.get(i)
    }
}

/// Writes the full joint vector: free joints from `q`, locked ones at their lock.
pub(crate) fn expand(chain: &SerialChain, q: &[f64], out: &mut [f64], locked_value: bool) {
    let mut k = 0;
    for (i, lock) in chain.locked().iter().enumerate() {
        out[i] = match lock {
            Some(v) => {
                if locked_value {
                    *v
                } else {
                    0.0
                }
            }
            None => {
                let v = q[k];
                k += 1;
                v
            }
        };
    }
}
