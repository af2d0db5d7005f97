//! Robot descriptions in TOML (`config/robots/`), validated into models.
//!
//! Three kinds of file, chosen by the top-level `kind`:
//!
//! - `"serial"`: a whole arm: `[kinematics]` (DH table, `[kinematics.base]`,
//!   `[kinematics.tool]`), `[dynamics]` and `[limits]`;
//! - `"mounted"`: an arm file (`arm = "..."`, relative to this file) placed on a `[mount]`;
//! - `"bimanual_mobile"`: a holonomic `[base]` and two mounted arms, `[right]` and `[left]`.
//!
//! Any angle key may be given in radians (`alpha`) or in degrees (`alpha_deg`), not both.
//! Loading refuses, naming the file, the key and the reason: a list of the wrong length, an
//! unknown DH convention, a non-positive mass, a non-symmetric or indefinite inertia tensor,
//! limits with min > max, an unknown key. A positive definite tensor that breaks the triangle
//! inequality of principal moments loads, with a warning that names the link.
//!
//! Reading files is the caller's business ([`DescriptionSource`]): this crate does no I/O.

use core::fmt;
use std::path::Path;

use dq::{Mat3, UnitDualQuat, UnitQuat, Vec3};
use nalgebra::Unit;
use serde::Deserialize;

use crate::chain::{
    ChainBuildError, ChainParams, DhConvention, DhRow, JointLimits, LinkInertia, SerialChain,
};
use crate::whole_body::BimanualMobile;

/// Where descriptions come from: a directory, an archive, a test's strings.
pub trait DescriptionSource {
    /// The text of the description at `path` (as given, or joined to the including file's
    /// directory), or a message saying why it cannot be read.
    fn read(&mut self, path: &str) -> Result<String, String>;
}

/// Why a description was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DescriptionError {
    /// The file could not be read.
    Unreadable {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// The file is not valid TOML, or has a key this schema does not know, or a value of the
    /// wrong type (the message carries the line and column).
    Syntax {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// A value is out of its domain.
    Invalid {
        /// The file.
        file: String,
        /// The key, with an index for list entries (`dynamics.mass[3]`).
        key: String,
        /// What is wrong and what is expected.
        reason: String,
    },
}

impl fmt::Display for DescriptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DescriptionError::Unreadable { file, reason } => {
                write!(f, "{file}: cannot read: {reason}")
            }
            DescriptionError::Syntax { file, message } => write!(f, "{file}: {message}"),
            DescriptionError::Invalid { file, key, reason } => {
                write!(f, "{file}: {key}: {reason}")
            }
        }
    }
}

impl std::error::Error for DescriptionError {}

/// Something a description does that loads but deserves a look.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DescriptionWarning {
    /// The file.
    pub file: String,
    /// The key.
    pub key: String,
    /// What.
    pub message: String,
}

impl fmt::Display for DescriptionWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.file, self.key, self.message)
    }
}

/// A loaded robot.
#[derive(Clone, Debug)]
// Built once when a description loads, never moved in a loop: the size difference is harmless.
#[allow(clippy::large_enum_variant)]
pub enum Robot {
    /// One serial chain (an arm, fixed or mounted).
    Serial(SerialChain),
    /// A holonomic base with two arms.
    BimanualMobile(BimanualMobile),
}

/// A loaded description: the robot and the warnings met on the way.
#[derive(Clone, Debug)]
pub struct Description {
    /// The model.
    pub robot: Robot,
    /// Loadable oddities, each naming its file and key.
    pub warnings: Vec<DescriptionWarning>,
}

// ------------------------------------------------------------------------------------ raw

#[derive(Deserialize)]
struct Kind {
    kind: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSerial {
    name: String,
    #[allow(dead_code)]
    kind: Option<String>,
    gravity: Option<Vec<f64>>,
    kinematics: RawKinematics,
    dynamics: RawDynamics,
    limits: RawLimits,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawKinematics {
    convention: String,
    theta: Option<Vec<f64>>,
    theta_deg: Option<Vec<f64>>,
    d: Vec<f64>,
    a: Vec<f64>,
    alpha: Option<Vec<f64>>,
    alpha_deg: Option<Vec<f64>>,
    base: Option<RawPose>,
    tool: Option<RawPose>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPose {
    translation: Option<Vec<f64>>,
    rotations: Option<Vec<RawRotation>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRotation {
    axis: RawAxis,
    angle: Option<f64>,
    angle_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawAxis {
    Name(String),
    Vector(Vec<f64>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDynamics {
    mass: Vec<f64>,
    com: Vec<Vec<f64>>,
    inertia: Vec<Vec<Vec<f64>>>,
    motor_inertia: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    position_min: Option<Vec<f64>>,
    position_min_deg: Option<Vec<f64>>,
    position_max: Option<Vec<f64>>,
    position_max_deg: Option<Vec<f64>>,
    velocity: Option<Vec<f64>>,
    velocity_deg: Option<Vec<f64>>,
    torque: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMounted {
    name: String,
    #[allow(dead_code)]
    kind: String,
    arm: String,
    gravity: Option<Vec<f64>>,
    mount: Option<RawPose>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBimanual {
    name: String,
    #[allow(dead_code)]
    kind: String,
    gravity: Option<Vec<f64>>,
    base: RawBase,
    right: RawLimb,
    left: RawLimb,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBase {
    #[serde(rename = "type")]
    kind: String,
    velocity: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimb {
    arm: String,
    mount: Option<RawPose>,
}

// ------------------------------------------------------------------------------ validation

struct Ctx<'a> {
    file: &'a str,
    warnings: Vec<DescriptionWarning>,
}

impl Ctx<'_> {
    fn invalid<T>(
        &self,
        key: impl Into<String>,
        reason: impl Into<String>,
    ) -> Result<T, DescriptionError> {
        Err(DescriptionError::Invalid {
            file: self.file.to_string(),
            key: key.into(),
            reason: reason.into(),
        })
    }

    fn finite(&self, key: &str, v: &[f64]) -> Result<(), DescriptionError> {
        for (i, x) in v.iter().enumerate() {
            if !x.is_finite() {
                return self.invalid(format!("{key}[{i}]"), format!("{x} is not a finite number"));
            }
        }
        Ok(())
    }

    fn length(&self, key: &str, v: &[f64], n: usize) -> Result<(), DescriptionError> {
        if v.len() != n {
            return self.invalid(
                key,
                format!("has {} entries, expected {n} (one per joint)", v.len()),
            );
        }
        self.finite(key, v)
    }

    fn vec3(&self, key: &str, v: &[f64]) -> Result<Vec3, DescriptionError> {
        if v.len() != 3 {
            return self.invalid(key, format!("has {} entries, expected 3", v.len()));
        }
        self.finite(key, v)?;
        Ok(Vec3::new(v[0], v[1], v[2]))
    }

    /// A per-joint angle list given in radians under `key` or in degrees under `key_deg`.
    fn angles(
        &self,
        key: &str,
        rad: &Option<Vec<f64>>,
        deg: &Option<Vec<f64>>,
        n: usize,
        default_zero: bool,
    ) -> Result<Vec<f64>, DescriptionError> {
        match (rad, deg) {
            (Some(_), Some(_)) => self.invalid(
                key,
                format!("both `{key}` and `{key}_deg` are given; give one"),
            ),
            (Some(v), None) => {
                self.length(key, v, n)?;
                Ok(v.clone())
            }
            (None, Some(v)) => {
                let k = format!("{key}_deg");
                self.length(&k, v, n)?;
                Ok(v.iter().map(|x| x.to_radians()).collect())
            }
            (None, None) if default_zero => Ok(vec![0.0; n]),
            (None, None) => self.invalid(key, format!("missing (give `{key}` or `{key}_deg`)")),
        }
    }

    fn pose(&self, key: &str, raw: &Option<RawPose>) -> Result<UnitDualQuat, DescriptionError> {
        let empty = RawPose::default();
        let raw = raw.as_ref().unwrap_or(&empty);
        let p = match &raw.translation {
            Some(t) => self.vec3(&format!("{key}.translation"), t)?,
            None => Vec3::zeros(),
        };
        let mut r = UnitQuat::IDENTITY;
        for (i, rot) in raw.rotations.iter().flatten().enumerate() {
            let k = format!("{key}.rotations[{i}]");
            let axis = match &rot.axis {
                RawAxis::Name(s) => match s.as_str() {
                    "x" => Vec3::x(),
                    "y" => Vec3::y(),
                    "z" => Vec3::z(),
                    other => {
                        return self.invalid(
                            format!("{k}.axis"),
                            format!("unknown axis \"{other}\" (expected \"x\", \"y\", \"z\" or [x, y, z])"),
                        );
                    }
                },
                RawAxis::Vector(v) => {
                    let v = self.vec3(&format!("{k}.axis"), v)?;
                    if v.norm() < 1e-12 {
                        return self.invalid(format!("{k}.axis"), "is the zero vector");
                    }
                    v.normalize()
                }
            };
            let angle = match (rot.angle, rot.angle_deg) {
                (Some(a), None) => a,
                (None, Some(a)) => a.to_radians(),
                (Some(_), Some(_)) => {
                    return self.invalid(&k, "both `angle` and `angle_deg` are given; give one");
                }
                (None, None) => return self.invalid(&k, "missing `angle` or `angle_deg`"),
            };
            if !angle.is_finite() {
                return self.invalid(&k, "the angle is not finite");
            }
            r = r * UnitQuat::from_axis_angle(&Unit::new_unchecked(axis), angle);
        }
        Ok(UnitDualQuat::from_rotation_translation(&r, &p))
    }

    fn gravity(&self, g: &Option<Vec<f64>>) -> Result<Vec3, DescriptionError> {
        match g {
            Some(v) => self.vec3("gravity", v),
            None => Ok(Vec3::new(0.0, 0.0, -9.81)),
        }
    }

    fn inertia(&mut self, i: usize, m: &[Vec<f64>]) -> Result<Mat3, DescriptionError> {
        let key = format!("dynamics.inertia[{i}]");
        if m.len() != 3 || m.iter().any(|r| r.len() != 3) {
            return self.invalid(
                &key,
                "is not a 3 x 3 matrix [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]]",
            );
        }
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        self.finite(&key, &flat)?;
        let t = Mat3::from_row_slice(&flat);
        let asym = (t - t.transpose()).amax();
        if asym > 1e-9 * t.amax().max(1.0) {
            return self.invalid(
                &key,
                format!(
                    "link {}: the inertia tensor is not symmetric (|I - I^T|_max = {asym:e})",
                    i + 1
                ),
            );
        }
        let t = (t + t.transpose()) * 0.5;
        let mut ev: Vec<f64> = t.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        if ev[0] <= 0.0 {
            return self.invalid(
                &key,
                format!(
                    "link {}: the inertia tensor is not positive definite (principal moments {:.6e}, {:.6e}, {:.6e})",
                    i + 1, ev[0], ev[1], ev[2]
                ),
            );
        }
        let tol = 1e-12 * ev[2];
        if ev[2] > ev[0] + ev[1] + tol {
            self.warnings.push(DescriptionWarning {
                file: self.file.to_string(),
                key,
                message: format!(
                    "link {}: principal moments {:.4e}, {:.4e}, {:.4e} break the triangle inequality \
                     ({:.4e} > {:.4e} + {:.4e}): no rigid body has this tensor; loaded as given",
                    i + 1, ev[0], ev[1], ev[2], ev[2], ev[0], ev[1]
                ),
            });
        }
        Ok(t)
    }
}

fn syntax(file: &str, e: impl fmt::Display) -> DescriptionError {
    DescriptionError::Syntax {
        file: file.to_string(),
        message: e.to_string().trim_end().replace('\n', " | "),
    }
}

fn serial(file: &str, text: &str, ctx: &mut Ctx) -> Result<ChainParams, DescriptionError> {
    let raw: RawSerial = toml::from_str(text).map_err(|e| syntax(file, e))?;
    let k = &raw.kinematics;
    let convention = match k.convention.as_str() {
        "standard" => DhConvention::Standard,
        "modified" => DhConvention::Modified,
        other => {
            return ctx.invalid(
                "kinematics.convention",
                format!(
                    "unknown DH convention \"{other}\" (expected \"standard\" or \"modified\")"
                ),
            );
        }
    };
    let n = k.d.len();
    if n == 0 {
        return ctx.invalid("kinematics.d", "is empty: a chain needs at least one joint");
    }
    ctx.finite("kinematics.d", &k.d)?;
    ctx.length("kinematics.a", &k.a, n)?;
    let theta = ctx.angles("kinematics.theta", &k.theta, &k.theta_deg, n, true)?;
    let alpha = ctx.angles("kinematics.alpha", &k.alpha, &k.alpha_deg, n, false)?;
    let dh = (0..n)
        .map(|i| DhRow {
            theta: theta[i],
            d: k.d[i],
            a: k.a[i],
            alpha: alpha[i],
        })
        .collect();
    let base = ctx.pose("kinematics.base", &k.base)?;
    let tool = ctx.pose("kinematics.tool", &k.tool)?;

    let dy = &raw.dynamics;
    ctx.length("dynamics.mass", &dy.mass, n)?;
    if dy.com.len() != n {
        return ctx.invalid(
            "dynamics.com",
            format!("has {} entries, expected {n} (one per joint)", dy.com.len()),
        );
    }
    if dy.inertia.len() != n {
        return ctx.invalid(
            "dynamics.inertia",
            format!(
                "has {} entries, expected {n} (one per joint)",
                dy.inertia.len()
            ),
        );
    }
    ctx.length("dynamics.motor_inertia", &dy.motor_inertia, n)?;
    let mut links = Vec::with_capacity(n);
    for i in 0..n {
        if dy.mass[i] <= 0.0 {
            return ctx.invalid(
                format!("dynamics.mass[{i}]"),
                format!("link {}: mass {} kg is not positive", i + 1, dy.mass[i]),
            );
        }
        if dy.motor_inertia[i] < 0.0 {
            return ctx.invalid(
                format!("dynamics.motor_inertia[{i}]"),
                format!(
                    "joint {}: {} kg m^2 is negative",
                    i + 1,
                    dy.motor_inertia[i]
                ),
            );
        }
        let com = ctx.vec3(&format!("dynamics.com[{i}]"), &dy.com[i])?;
        let inertia = ctx.inertia(i, &dy.inertia[i])?;
        links.push(LinkInertia {
            mass: dy.mass[i],
            com,
            inertia,
        });
    }

    let l = &raw.limits;
    let pmin = ctx.angles(
        "limits.position_min",
        &l.position_min,
        &l.position_min_deg,
        n,
        false,
    )?;
    let pmax = ctx.angles(
        "limits.position_max",
        &l.position_max,
        &l.position_max_deg,
        n,
        false,
    )?;
    let vel = ctx.angles("limits.velocity", &l.velocity, &l.velocity_deg, n, false)?;
    ctx.length("limits.torque", &l.torque, n)?;
    let mut limits = Vec::with_capacity(n);
    for i in 0..n {
        if pmin[i] > pmax[i] {
            return ctx.invalid(
                format!("limits.position_min[{i}]"),
                format!(
                    "joint {}: the lower limit {} rad is above the upper limit {} rad",
                    i + 1,
                    pmin[i],
                    pmax[i]
                ),
            );
        }
        if vel[i] <= 0.0 {
            return ctx.invalid(
                format!("limits.velocity[{i}]"),
                format!("joint {}: speed limit {} is not positive", i + 1, vel[i]),
            );
        }
        if l.torque[i] <= 0.0 {
            return ctx.invalid(
                format!("limits.torque[{i}]"),
                format!(
                    "joint {}: torque limit {} is not positive",
                    i + 1,
                    l.torque[i]
                ),
            );
        }
        limits.push(JointLimits {
            position_min: pmin[i],
            position_max: pmax[i],
            velocity: vel[i],
            torque: l.torque[i],
        });
    }
    Ok(ChainParams {
        name: raw.name,
        convention,
        dh,
        base,
        tool,
        links,
        motor_inertia: dy.motor_inertia.clone(),
        limits,
        gravity: ctx.gravity(&raw.gravity)?,
    })
}

fn build(file: &str, params: ChainParams) -> Result<SerialChain, DescriptionError> {
    SerialChain::new(params).map_err(|e: ChainBuildError| DescriptionError::Invalid {
        file: file.to_string(),
        key: "kinematics".to_string(),
        reason: e.to_string(),
    })
}

fn relative(including: &str, path: &str) -> String {
    let p = Path::new(path);
    if p.is_absolute() {
        return path.to_string();
    }
    match Path::new(including).parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(p).to_string_lossy().into_owned(),
        _ => path.to_string(),
    }
}

fn read(source: &mut dyn DescriptionSource, file: &str) -> Result<String, DescriptionError> {
    source
        .read(file)
        .map_err(|reason| DescriptionError::Unreadable {
            file: file.to_string(),
            reason,
        })
}

/// An arm file loaded as the base of a mounted arm: must be of kind "serial".
fn arm_params(
    source: &mut dyn DescriptionSource,
    including: &str,
    key: &str,
    arm: &str,
    warnings: &mut Vec<DescriptionWarning>,
) -> Result<ChainParams, DescriptionError> {
    let file = relative(including, arm);
    let text = read(source, &file)?;
    let kind: Kind = toml::from_str(&text).map_err(|e| syntax(&file, e))?;
    if kind.kind.as_deref().unwrap_or("serial") != "serial" {
        return Err(DescriptionError::Invalid {
            file: including.to_string(),
            key: key.to_string(),
            reason: format!("\"{arm}\" is not a description of kind \"serial\""),
        });
    }
    let mut ctx = Ctx {
        file: &file,
        warnings: Vec::new(),
    };
    let p = serial(&file, &text, &mut ctx)?;
    warnings.extend(ctx.warnings);
    Ok(p)
}

/// Loads the description at `file` (and the arm files it names) from `source`.
pub fn load(
    source: &mut dyn DescriptionSource,
    file: &str,
) -> Result<Description, DescriptionError> {
    let text = read(source, file)?;
    let kind: Kind = toml::from_str(&text).map_err(|e| syntax(file, e))?;
    let mut ctx = Ctx {
        file,
        warnings: Vec::new(),
    };
    let robot = match kind.kind.as_deref().unwrap_or("serial") {
        "serial" => {
            let p = serial(file, &text, &mut ctx)?;
            Robot::Serial(build(file, p)?)
        }
        "mounted" => {
            let raw: RawMounted = toml::from_str(&text).map_err(|e| syntax(file, e))?;
            let mut p = arm_params(source, file, "arm", &raw.arm, &mut ctx.warnings)?;
            let mount = ctx.pose("mount", &raw.mount)?;
            p.base = mount * p.base;
            p.gravity = ctx.gravity(&raw.gravity)?;
            p.name = raw.name;
            Robot::Serial(build(file, p)?)
        }
        "bimanual_mobile" => {
            let raw: RawBimanual = toml::from_str(&text).map_err(|e| syntax(file, e))?;
            if raw.base.kind != "holonomic" {
                return ctx.invalid(
                    "base.type",
                    format!(
                        "unknown base type \"{}\" (expected \"holonomic\")",
                        raw.base.kind
                    ),
                );
            }
            let velocity = match &raw.base.velocity {
                Some(v) => {
                    let v = ctx.vec3("base.velocity", v)?;
                    if v.iter().any(|x| *x <= 0.0) {
                        return ctx.invalid("base.velocity", "every speed limit must be positive");
                    }
                    v
                }
                None => Vec3::new(0.5, 0.5, 0.5),
            };
            let gravity = ctx.gravity(&raw.gravity)?;
            let mut arms = Vec::with_capacity(2);
            for (key, limb) in [("right", &raw.right), ("left", &raw.left)] {
                let mut p = arm_params(
                    source,
                    file,
                    &format!("{key}.arm"),
                    &limb.arm,
                    &mut ctx.warnings,
                )?;
                let mount = ctx.pose(&format!("{key}.mount"), &limb.mount)?;
                p.base = mount * p.base;
                p.gravity = gravity;
                p.name = format!("{} {key} arm", raw.name);
                arms.push(build(file, p)?);
            }
            let left = arms.pop();
            let right = arms.pop();
            match (right, left) {
                (Some(right), Some(left)) => {
                    Robot::BimanualMobile(BimanualMobile::new(raw.name, right, left, velocity))
                }
                _ => return ctx.invalid("right", "both arms are needed"),
            }
        }
        other => {
            return ctx.invalid(
                "kind",
                format!("unknown kind \"{other}\" (expected \"serial\", \"mounted\" or \"bimanual_mobile\")"),
            );
        }
    };
    Ok(Description {
        robot,
        warnings: ctx.warnings,
    })
}
