//! A URDF of a serial chain, so that RViz and Foxglove draw the arm from `robot_description`.
//!
//! The URDF's links are the chain's joint frames `K_i` as `model` computes them
//! ([`model::ChainData::joint_frame`]; section 3.6.1, (3.38)): `K_i` has joint `i`'s axis as its
//! z axis and origin on it, and the link's DH frame is `K_i` times a fixed offset (a modified-DH
//! row's `d_i`, for instance, appears in the origin of the *next* joint):
//!
//! - `<p>/base`, the reference frame the cell's poses are in (the root link);
//! - `<p>/link_0 = K_0`, the chain's base frame `x^{ref}_0`, by a fixed joint;
//! - `<p>/link_i = K_i`, `i = 1..n`, each by joint `<p>/joint_i` about its own z axis: revolute
//!   with the description's limits, or fixed at its lock for a locked joint;
//! - `<p>/tool`, the end-effector `x_eff` (3.38) (flange and tool of the description), by a
//!   fixed joint.
//!
//! A URDF joint puts its child at `origin rot_z(q)` in its parent. With every free joint at
//! zero the chain's frames are `K_i(0)`, and the origin of joint `i` is
//! `K_{i-1}(0)^* K_i(0)`: the DH transform of the row with its `theta_i` offset (and a locked
//! joint's angle) folded in, whatever the convention (standard or modified), since a rotation
//! about z commutes with the joint's own. The numbers come from `model`'s forward kinematics
//! at `q = 0`; the tests check the URDF's forward kinematics, computed by Pinocchio from the
//! XML, against `model`'s at several configurations.
//!
//! Visuals are grey cylinders: one along each joint axis (the joint's housing) and one from
//! each frame's origin to the next (the link's body). No inertias (the drawing needs none).

use core::fmt::Write as _;

use dq::{Quat, UnitDualQuat, UnitQuat, Vec3};
use model::{ChainData, SerialChain, SizeError, kinematics};

/// The fixed transforms of a chain's URDF, from `model`'s kinematics at `q = 0`.
#[derive(Clone, Debug)]
pub struct UrdfChain {
    /// `K_0`: the chain's base in the reference frame.
    pub base: UnitDualQuat,
    /// Joint `i + 1`'s origin `K_i(0)^* K_{i+1}(0)`, one per joint of the chain.
    pub origins: Vec<UnitDualQuat>,
    /// Per joint: `true` if it moves (its position is in `q`), `false` if it is locked.
    pub free: Vec<bool>,
    /// `K_n(0)^* x_eff(0)`: the end-effector in the last link.
    pub tool: UnitDualQuat,
}

impl UrdfChain {
    /// The fixed transforms of `chain`.
    ///
    /// # Errors
    /// [`SizeError`] if `model` refuses its own data (it cannot, for data made from `chain`).
    pub fn new(chain: &SerialChain) -> Result<UrdfChain, SizeError> {
        let mut data = ChainData::new(chain);
        let q = vec![0.0; chain.dof()];
        let ee = *kinematics::forward_kinematics(chain, &mut data, &q)?;
        let n = chain.joint_count();
        let frame = |i: usize| {
            data.joint_frame(i)
                .copied()
                .unwrap_or(UnitDualQuat::IDENTITY)
        };
        let base = frame(0);
        let origins = (1..=n).map(|i| frame(i - 1).inverse() * frame(i)).collect();
        let free = chain.locked().iter().map(Option::is_none).collect();
        let tool = frame(n).inverse() * ee;
        Ok(UrdfChain {
            base,
            origins,
            free,
            tool,
        })
    }

    /// Joint `i`'s child in its parent at joint position `q` (ignored for a locked joint):
    /// `origin_i rot_z(q)`.
    #[must_use]
    pub fn joint_transform(&self, i: usize, q: f64) -> UnitDualQuat {
        let o = self
            .origins
            .get(i)
            .copied()
            .unwrap_or(UnitDualQuat::IDENTITY);
        if self.free.get(i).copied().unwrap_or(false) {
            let (s, c) = (0.5 * q).sin_cos();
            o * UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(Quat::new(c, 0.0, 0.0, s)))
        } else {
            o
        }
    }
}

/// The names of a chain's URDF links and joints, all prefixed with `<p>/`.
#[derive(Clone, Debug)]
pub struct UrdfNames {
    /// `<p>/base`.
    pub base: String,
    /// `<p>/link_0` to `<p>/link_n`.
    pub links: Vec<String>,
    /// `<p>/joint_1` to `<p>/joint_n` (the names in `joint_states`).
    pub joints: Vec<String>,
    /// `<p>/tool`.
    pub tool: String,
}

impl UrdfNames {
    /// The names for a chain of `n` joints under prefix `prefix`.
    #[must_use]
    pub fn new(prefix: &str, n: usize) -> UrdfNames {
        UrdfNames {
            base: format!("{prefix}/base"),
            links: (0..=n).map(|i| format!("{prefix}/link_{i}")).collect(),
            joints: (1..=n).map(|i| format!("{prefix}/joint_{i}")).collect(),
            tool: format!("{prefix}/tool"),
        }
    }
}

/// A number as the URDF writes it: shortest round-trip decimal, with values below 1e-12 in
/// magnitude written as 0 (the residue of `sin(pi)` and the like).
fn num(v: f64) -> String {
    if v.abs() < 1e-12 {
        "0".to_string()
    } else {
        format!("{v}")
    }
}

/// URDF roll, pitch, yaw of a rotation: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes x, y, z).
#[must_use]
pub fn rpy(r: &UnitQuat) -> [f64; 3] {
    let m = r.rotation_matrix();
    let cp = m[(0, 0)].hypot(m[(1, 0)]);
    let pitch = (-m[(2, 0)]).atan2(cp);
    if cp > 1e-9 {
        [
            m[(2, 1)].atan2(m[(2, 2)]),
            pitch,
            m[(1, 0)].atan2(m[(0, 0)]),
        ]
    } else {
        // gimbal lock: yaw folded into roll
        [(-m[(1, 2)]).atan2(m[(1, 1)]), pitch, 0.0]
    }
}

fn origin(out: &mut String, x: &UnitDualQuat) {
    let p = x.translation();
    let [r, pi, y] = rpy(&x.rotation());
    let _ = write!(
        out,
        "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
        num(p.x),
        num(p.y),
        num(p.z),
        num(r),
        num(pi),
        num(y)
    );
}

const MATERIAL: &str = "dqcell_grey";

fn cylinder(out: &mut String, xyz: Vec3, rpy: [f64; 3], radius: f64, length: f64) {
    let _ = write!(
        out,
        "\n    <visual><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><geometry><cylinder radius=\"{}\" length=\"{}\"/></geometry><material name=\"{MATERIAL}\"/></visual>",
        num(xyz.x),
        num(xyz.y),
        num(xyz.z),
        num(rpy[0]),
        num(rpy[1]),
        num(rpy[2]),
        num(radius),
        num(length)
    );
}

/// A cylinder from this frame's origin to `to` (in this frame), if they are apart.
fn segment(out: &mut String, to: Vec3, radius: f64) {
    let len = to.norm();
    if len < 1e-6 {
        return;
    }
    let u = to / len;
    let pitch = u.x.hypot(u.y).atan2(u.z);
    let yaw = u.y.atan2(u.x);
    cylinder(out, to * 0.5, [0.0, pitch, yaw], radius, len);
}

/// The URDF of `chain` named `robot`, with links and joints named by `names`.
#[must_use]
pub fn urdf(robot: &str, chain: &SerialChain, fixed: &UrdfChain, names: &UrdfNames) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<?xml version=\"1.0\"?>\n<!-- generated by dqcell (crates/rosview) from the robot description \"{}\" -->\n<robot name=\"{robot}\">\n  <material name=\"{MATERIAL}\"><color rgba=\"0.7 0.7 0.72 1\"/></material>\n",
        chain.name()
    );
    let link = |s: &mut String, name: &str, visuals: &str| {
        if visuals.is_empty() {
            let _ = writeln!(s, "  <link name=\"{name}\"/>");
        } else {
            let _ = writeln!(s, "  <link name=\"{name}\">{visuals}\n  </link>");
        }
    };
    let fixed_joint = |s: &mut String, name: &str, parent: &str, child: &str, x: &UnitDualQuat| {
        let _ = write!(
            s,
            "  <joint name=\"{name}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{child}\"/>"
        );
        origin(s, x);
        s.push_str("</joint>\n");
    };
    link(&mut s, &names.base, "");
    let base_joint = format!("{}_joint", names.links[0]);
    fixed_joint(
        &mut s,
        &base_joint,
        &names.base,
        &names.links[0],
        &fixed.base,
    );
    let n = fixed.origins.len();
    for i in 0..=n {
        // link i: its housing (for i >= 1) and its body up to the next joint (or the tool)
        let mut v = String::new();
        if i == 0 {
            cylinder(&mut v, Vec3::new(0.0, 0.0, 0.02), [0.0; 3], 0.08, 0.04);
        } else {
            cylinder(&mut v, Vec3::zeros(), [0.0; 3], 0.06, 0.12);
        }
        let next = if i < n { fixed.origins[i] } else { fixed.tool };
        segment(&mut v, next.translation(), 0.045);
        link(&mut s, &names.links[i], &v);
        if i < n {
            let limits = chain.params().limits.get(i);
            let free = fixed.free.get(i).copied().unwrap_or(false);
            let kind = if free { "revolute" } else { "fixed" };
            let _ = write!(
                s,
                "  <joint name=\"{}\" type=\"{kind}\"><parent link=\"{}\"/><child link=\"{}\"/>",
                names.joints[i],
                names.links[i],
                names.links[i + 1]
            );
            origin(&mut s, &fixed.origins[i]);
            if free {
                s.push_str("<axis xyz=\"0 0 1\"/>");
                if let Some(l) = limits {
                    let _ = write!(
                        s,
                        "<limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
                        num(l.position_min),
                        num(l.position_max),
                        num(l.torque),
                        num(l.velocity)
                    );
                }
            }
            s.push_str("</joint>\n");
        }
    }
    let tool_joint = format!("{}_joint", names.tool);
    fixed_joint(
        &mut s,
        &tool_joint,
        &names.links[n],
        &names.tool,
        &fixed.tool,
    );
    link(&mut s, &names.tool, "");
    s.push_str("</robot>\n");
    s
}
