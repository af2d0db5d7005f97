//! The set-up the experiments share: the robot descriptions loaded from a folder, the
//! simulated plants (the torque-actuated arm of 5.2 and of E4-E6), the 30 runs of the
//! statistical studies, and the helpers that write CSV files and plots and read summaries.

use core::f64::consts::{FRAC_PI_2, PI};

use std::path::{Path, PathBuf};

use control::Spd6;
use control::admittance::{
    AdmittanceController, AdmittanceInput, AdmittanceKind, AdmittanceLaw, PoseTrajectory,
};
use control::kinematic::{FirstOrderKinematic, FirstOrderParams};
use dq::{PureDualQuat, Quat, UnitDualQuat, UnitQuat};
use model::kinematics::forward_kinematics;
use model::{BimanualMobile, ChainData, DescriptionSource, MotorInertia, Robot, SerialChain};
use nalgebra::DMatrix;
use plot::Series;
use serde_json::Value;
use sim::{Integrator, TorqueArm, TorqueArmParams};

use crate::error::{ExperimentError, RobotKind};

/// Reads description files relative to the current directory (or absolute).
struct FsSource;

impl DescriptionSource for FsSource {
    fn read(&mut self, path: &str) -> Result<String, String> {
        std::fs::read_to_string(path).map_err(|e| e.to_string())
    }
}

/// The number at `path` in a summary, `NaN` where there is none (a diverged run's `null`).
pub(crate) fn num(v: &Value, path: &[&str]) -> f64 {
    let mut v = v;
    for k in path {
        v = &v[*k];
    }
    v.as_f64().unwrap_or(f64::NAN)
}

/// Writes `text` to the file `path`.
pub(crate) fn write(path: &Path, text: &str) -> Result<(), ExperimentError> {
    std::fs::write(path, text).map_err(|source| ExperimentError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Loads the robot description `name` from the folder `robots`.
fn load(robots: &Path, name: &str) -> Result<(Robot, PathBuf), ExperimentError> {
    let file = robots.join(name);
    let desc = model::description::load(&mut FsSource, &file.to_string_lossy())?;
    Ok((desc.robot, file))
}

/// The serial arm described in `name` in the folder `robots`.
pub(crate) fn load_chain(robots: &Path, name: &str) -> Result<SerialChain, ExperimentError> {
    match load(robots, name)? {
        (Robot::Serial(c), _) => Ok(c),
        (Robot::BimanualMobile(_), file) => Err(ExperimentError::WrongRobotKind {
            file,
            expected: RobotKind::SerialArm,
        }),
    }
}

/// The two-arm mobile manipulator described in `name` in the folder `robots`.
pub(crate) fn load_bimanual_mobile(
    robots: &Path,
    name: &str,
) -> Result<BimanualMobile, ExperimentError> {
    match load(robots, name)? {
        (Robot::BimanualMobile(r), _) => Ok(r),
        (Robot::Serial(_), file) => Err(ExperimentError::WrongRobotKind {
            file,
            expected: RobotKind::BimanualMobile,
        }),
    }
}

/// Plot curves: a legend label and its points each.
pub(crate) type Curves = Vec<(String, Vec<(f64, f64)>)>;

/// The curves as the plot crate takes them.
pub(crate) fn as_series(curves: &Curves) -> Vec<Series<'_>> {
    curves
        .iter()
        .map(|(label, points)| Series {
            label,
            points: points.clone(),
        })
        .collect()
}

/// The rotation about z whose quaternion is `cos(half) + k sin(half)` (an angle of `2 half`).
pub(crate) fn rot_z_half(half: f64) -> UnitDualQuat {
    UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(Quat::new(
        half.cos(),
        0.0,
        0.0,
        half.sin(),
    )))
}

/// Runs the torque-actuated `plant` (no friction, semi-implicit Euler (5.1)) from rest at `q0`
/// for `steps` of `dt` under `control(q, qd) -> tau` (`None` refuses), calling `each(k, q)` after
/// every step. Returns whether it stayed stable (no refusal, no divergence, |q| < 100 rad).
pub(crate) fn run_plant(
    plant: &SerialChain,
    q0: &[f64],
    dt: f64,
    steps: usize,
    mut control: impl FnMut(&[f64], &[f64]) -> Option<Vec<f64>>,
    mut each: impl FnMut(usize, &[f64]),
) -> Result<bool, ExperimentError> {
    let mut arm = TorqueArm::new(
        plant,
        TorqueArmParams {
            motor_inertia: MotorInertia::Include,
            friction: vec![0.0; plant.dof()],
            integrator: Integrator::SemiImplicitEuler,
        },
        q0,
    )
    .map_err(ExperimentError::unsuitable)?;
    for k in 0..steps {
        let Some(tau) = control(arm.q(), arm.qd()) else {
            return Ok(false);
        };
        if arm.step(plant, &tau, &PureDualQuat::ZERO, dt).is_err()
            || !arm.q().iter().all(|x| x.abs() < 100.0)
        {
            return Ok(false);
        }
        each(k, arm.q());
    }
    Ok(true)
}

/// The joint-space setting of 5.2 (E2, E3): the LBR4+ starts at `q0` ...
pub(crate) const JOINT_START: [f64; 7] = [0.0, PI / 6.0, 0.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];
/// ... and is sent to `q_d`.
pub(crate) const JOINT_GOAL: [f64; 7] = [0.0, PI / 2.0, -PI / 2.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];

/// The plant of 5.2: `chain` with its reflected motor inertias `Mm` (3.53) times `scale`.
pub(crate) fn with_motor_inertia_scaled(
    chain: &SerialChain,
    scale: f64,
) -> Result<SerialChain, ExperimentError> {
    let mut params = chain.params().clone();
    params.motor_inertia.iter_mut().for_each(|m| *m *= scale);
    SerialChain::new(params).map_err(ExperimentError::unsuitable)
}

/// The viscous friction of the simulated arm's joints (N m s/rad), which the controllers' models
/// do not have. The thesis gives none for the LWR4+; these are of the order identified for the
/// LWR's joints in the literature (heavier proximal drives, lighter wrist ones), and their role
/// here is the real arm's: without any friction, the task-space laws of E5 and E6, which do not
/// act on the arm's self-motion, let it drift and grow until the joints spin (seen: joints 1 and
/// 5 turning at 7 rad/s after 40 s of TPID), which does not happen on a real arm.
pub(crate) const PLANT_FRICTION: [f64; 7] = [0.5, 0.5, 0.3, 0.3, 0.2, 0.1, 0.1];

/// The simulated arm of E4-E6 at rest at `q0`: `plant` with its motor inertias and
/// [`PLANT_FRICTION`], semi-implicit Euler (5.1); and its joints' torque limits, at which the
/// commands are clamped.
pub(crate) fn plant_arm(
    plant: &SerialChain,
    q0: &[f64],
) -> Result<(TorqueArm, Vec<f64>), ExperimentError> {
    let arm = TorqueArm::new(
        plant,
        TorqueArmParams {
            motor_inertia: MotorInertia::Include,
            friction: PLANT_FRICTION.to_vec(),
            integrator: Integrator::SemiImplicitEuler,
        },
        q0,
    )
    .map_err(ExperimentError::unsuitable)?;
    Ok((arm, plant.active_limits().map(|l| l.torque).collect()))
}

/// The admittance law `kind` with the isotropic gains of the studies: `M_d = inertia I`,
/// `B_d = damping I` and `K_d = stiffness I` (ACLogOnly) or `K_p = K_phi = stiffness I` (ACLog,
/// with the unwinding switch, and ACIm). E5's ACLogOnly is `(1.5, 300, 100)`, E6's ACLog
/// `(1.5, 300, 100)`, E8's isotropic ACLog and ACIm `(1.5, 300, 80)`.
pub(crate) fn isotropic_law(
    kind: AdmittanceKind,
    inertia: f64,
    damping: f64,
    stiffness: f64,
) -> AdmittanceLaw {
    let (inertia, damping) = ([inertia; 6], [damping; 6]);
    match kind {
        AdmittanceKind::AcLog => AdmittanceLaw::Aclog {
            inertia,
            damping,
            stiffness_rotation: [stiffness; 3],
            stiffness_translation: [stiffness; 3],
        },
        AdmittanceKind::AcLogOnly => AdmittanceLaw::AclogOnly {
            inertia,
            damping,
            stiffness: [stiffness; 6],
        },
        AdmittanceKind::AcIm => AdmittanceLaw::Acim {
            inertia,
            damping,
            stiffness_rotation: [stiffness; 3],
            stiffness_translation: [stiffness; 3],
        },
    }
}

/// The admittance `law` built and started at rest from the displacement `x_cd = x_c^* x_d`.
pub(crate) fn admittance_at(
    law: &AdmittanceLaw,
    x_cd: UnitDualQuat,
) -> Result<AdmittanceController, ExperimentError> {
    let mut a = AdmittanceController::new(law).map_err(ExperimentError::unsuitable)?;
    a.reset_at_rest(x_cd);
    Ok(a)
}

/// The thesis's name of an admittance law (`ACLog`, `ACLogOnly`, `ACIm`), as the summaries,
/// CSV files and plots write it.
pub(crate) fn law_name(kind: AdmittanceKind) -> &'static str {
    match kind {
        AdmittanceKind::AcLog => "ACLog",
        AdmittanceKind::AcLogOnly => "ACLogOnly",
        AdmittanceKind::AcIm => "ACIm",
    }
}

// The 30 runs.
//
// The 30 runs of the thesis's statistical studies (E4, E5, E6, E8): three initial
// configurations, and for each ten goals drawn from N(q0, 0.5) (5.3.1, 5.4.3, 5.5.4).
//
// The thesis shows its three initial configurations only as pictures (Fig. 5.11) and does not
// say whether 0.5 is a variance or a standard deviation. This project fixes both: the first
// configuration is the one 5.4.2 gives in numbers, the other two are ordinary working poses of
// the LWR4+ away from its singularities, and 0.5 is the standard deviation in radians (R's
// `rnorm(n, q0, 0.5)`, which the thesis's statistics were computed with). A drawn goal is
// drawn again if it comes within 0.1 rad of a joint limit or where the arm is nearly singular
// (smallest singular value of the geometric Jacobian under 0.05), so that every run is a motion
// the real arm could make; the draws are seeded, so every run of `cellctl experiment` sees the
// same 30 goals.
//
// A goal is also drawn again when the motion towards it cannot be made: the admittance laws
// of the studies move `x_c` from `x(0)` to `x_d` along the DQ log (a screw-like path whose
// position swings off the straight chord when the rotation is large), and the task-space and
// kinematic inner loops follow it through the undamped pseudo-inverse, with no singularity
// avoidance (4.2, 4.3.2). Where that path leaves the arm's dexterous workspace (the arm
// stretched to the elbow singularity), every law of the study fails alike, which measures the
// singularity, not the laws. So each candidate's compliant path is integrated under ACLogOnly
// (E5's gains), ACLog and ACIm (E8's) in free motion and followed by the first-order kinematic
// controller (4.33); the goal is kept only if the arm stays at least 0.1 rad inside its limits
// and the geometric Jacobian's smallest singular value stays at least 0.05 all along.

/// The three initial configurations (rad).
pub(crate) const INITIAL_CONFIGURATIONS: [[f64; 7]; 3] = [
    [0.0, 0.5, FRAC_PI_2, -FRAC_PI_2, 0.0, 0.0, 0.0],
    [0.4, 0.7, 0.0, -1.3, 0.0, 0.7, 0.0],
    [-0.5, 0.3, -0.6, -1.7, 0.4, 0.9, 0.3],
];

/// The seed of the goal draws.
pub(crate) const GOAL_SEED: u64 = 0x5EED_0005;

/// One run: where the arm starts and the joint goal it is sent to.
#[derive(Clone, Debug)]
pub(crate) struct Run {
    /// Which of the three initial configurations (0, 1, 2).
    pub(crate) start_index: usize,
    /// The initial configuration.
    pub(crate) q0: Vec<f64>,
    /// The goal.
    pub(crate) goal: Vec<f64>,
    /// How many draws before this goal were refused (module documentation).
    pub(crate) redrawn: usize,
}

/// Whether `q` is a configuration the arm can reach comfortably: within its limits by `margin`
/// and with the smallest singular value of the geometric Jacobian at least `min_sigma`.
fn admissible(
    chain: &SerialChain,
    data: &mut ChainData,
    q: &[f64],
    margin: f64,
    min_sigma: f64,
) -> bool {
    let inside = chain
        .active_limits()
        .zip(q)
        .all(|(l, &x)| x > l.position_min + margin && x < l.position_max - margin);
    if !inside {
        return false;
    }
    let Ok(j) = model::kinematics::geometric_jacobian(chain, data, q) else {
        return false;
    };
    let j: DMatrix<f64> = j.clone();
    let sigma = j.singular_values();
    sigma.iter().copied().fold(f64::INFINITY, f64::min) >= min_sigma
}

/// Whether the arm can follow the free-motion compliant paths from `q0` towards `goal`
/// (module documentation).
fn path_feasible(chain: &SerialChain, data: &mut ChainData, q0: &[f64], goal: &[f64]) -> bool {
    let (Ok(x0), Ok(x_d)) = (
        forward_kinematics(chain, data, q0).copied(),
        forward_kinematics(chain, data, goal).copied(),
    ) else {
        return false;
    };
    let x_cd = x0.inverse() * x_d;
    let mut laws = Vec::with_capacity(3);
    for (kind, stiffness) in [
        (AdmittanceKind::AcLogOnly, 100.0),
        (AdmittanceKind::AcLog, 80.0),
        (AdmittanceKind::AcIm, 80.0),
    ] {
        let Ok(law) = admittance_at(&isotropic_law(kind, 1.5, 300.0, stiffness), x_cd) else {
            return false;
        };
        laws.push(law);
    }
    let Ok(gain) = Spd6::scaled_identity(50.0) else {
        return false;
    };
    let params = FirstOrderParams {
        gain,
        unwinding_switch: true,
        rank_tolerance: 1e-9,
    };
    let desired = PoseTrajectory::at_rest(x_d);
    // the admittance at 2 ms (its fast pole is at B_d / M_d = 200 1/s), the arm every 10 ms
    let (dt, every) = (2e-3, 5);
    for mut law in laws {
        let Ok(mut ik) = FirstOrderKinematic::new(params, chain) else {
            return false;
        };
        let mut q = q0.to_vec();
        for k in 0..12_500 {
            let Ok(compliant) = law.step(
                &AdmittanceInput {
                    desired,
                    wrench: PureDualQuat::ZERO,
                    r_eff: x0.rotation(),
                },
                dt,
            ) else {
                return false;
            };
            if k % every != 0 {
                continue;
            }
            let Ok(qd) = ik.step(chain, &q, &compliant, dt) else {
                return false;
            };
            for (qi, v) in q.iter_mut().zip(qd) {
                *qi += every as f64 * dt * v;
            }
            if !admissible(chain, data, &q, 0.1, 0.05) {
                return false;
            }
        }
    }
    true
}

/// The draws already made in this process, per chain name (each study asks for them; the path
/// checks take seconds).
static DRAWN: std::sync::Mutex<Vec<(String, Vec<Run>)>> = std::sync::Mutex::new(Vec::new());

/// The 30 runs (10 per initial configuration), the same on every call.
pub(crate) fn thirty_runs(chain: &SerialChain) -> Result<Vec<Run>, ExperimentError> {
    if let Ok(cache) = DRAWN.lock()
        && let Some((_, runs)) = cache.iter().find(|(name, _)| name == chain.name())
    {
        return Ok(runs.clone());
    }
    let runs = draw_thirty_runs(chain)?;
    if let Ok(mut cache) = DRAWN.lock() {
        cache.push((chain.name().to_string(), runs.clone()));
    }
    Ok(runs)
}

fn draw_thirty_runs(chain: &SerialChain) -> Result<Vec<Run>, ExperimentError> {
    let mut rng = sim::Rng::new(GOAL_SEED);
    let mut data = ChainData::new(chain);
    let mut runs = Vec::with_capacity(30);
    for (start_index, q0) in INITIAL_CONFIGURATIONS.iter().enumerate() {
        if !admissible(chain, &mut data, q0, 0.1, 0.05) {
            return Err(ExperimentError::InadmissibleStart {
                robot: chain.name().to_string(),
                start_index,
            });
        }
        let mut drawn = 0;
        let mut tries = 0;
        let mut refused = 0;
        while drawn < 10 {
            tries += 1;
            if tries > 10_000 {
                return Err(ExperimentError::NoAdmissibleGoals { start_index });
            }
            let goal: Vec<f64> = q0.iter().map(|&x| x + 0.5 * rng.normal()).collect();
            if admissible(chain, &mut data, &goal, 0.1, 0.05)
                && path_feasible(chain, &mut data, q0, &goal)
            {
                runs.push(Run {
                    start_index,
                    q0: q0.to_vec(),
                    goal,
                    redrawn: refused,
                });
                drawn += 1;
                refused = 0;
            } else {
                refused += 1;
            }
        }
    }
    Ok(runs)
}

/// How the 30 goals were drawn, for a summary: the seed, the three starts, and how many draws
/// were refused (module documentation).
pub(crate) fn draws_summary(runs: &[Run]) -> serde_json::Value {
    serde_json::json!({
        "seed": GOAL_SEED,
        "initial_configurations": INITIAL_CONFIGURATIONS,
        "refused_draws": runs.iter().map(|r| r.redrawn).sum::<usize>(),
    })
}

/// The median of the finite values of `v` (`NaN` when there are none): the studies' summaries,
/// where a diverged run is `NaN`.
pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn robots() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots")
    }

    #[test]
    fn a_missing_description_is_refused_naming_the_file() {
        let missing = Path::new("no-such-folder");
        match load_chain(missing, "lwr4plus.toml") {
            Err(e @ ExperimentError::RobotDescription(_)) => {
                assert!(
                    e.to_string().contains("no-such-folder/lwr4plus.toml"),
                    "{e}"
                );
            }
            other => panic!("{:?}", other.map(|c| c.name().to_string())),
        }
    }

    #[test]
    fn a_description_of_the_wrong_kind_of_robot_is_refused_naming_the_file() {
        match load_chain(&robots(), "bazar.toml") {
            Err(
                e @ ExperimentError::WrongRobotKind {
                    expected: RobotKind::SerialArm,
                    ..
                },
            ) => assert!(
                e.to_string().ends_with("bazar.toml: not a serial arm"),
                "{e}"
            ),
            other => panic!("{:?}", other.map(|c| c.name().to_string())),
        }
        match load_bimanual_mobile(&robots(), "lwr4plus.toml") {
            Err(
                e @ ExperimentError::WrongRobotKind {
                    expected: RobotKind::BimanualMobile,
                    ..
                },
            ) => assert!(
                e.to_string()
                    .ends_with("lwr4plus.toml: not a bimanual mobile robot"),
                "{e}"
            ),
            other => panic!("{:?}", other.is_ok()),
        }
        assert!(load_chain(&robots(), "lwr4plus.toml").is_ok());
        assert!(load_bimanual_mobile(&robots(), "bazar.toml").is_ok());
    }

    #[test]
    fn a_failed_write_names_the_path() {
        let path = std::env::temp_dir()
            .join(format!("thesis-no-such-folder-{}", std::process::id()))
            .join("e1.csv");
        match write(&path, "t\n") {
            Err(e @ ExperimentError::Write { .. }) => {
                assert!(
                    e.to_string().starts_with(&path.display().to_string()),
                    "{e}"
                );
                assert!(std::error::Error::source(&e).is_some());
            }
            other => panic!("{other:?}"),
        }
    }
}
