//! The set-up the experiments share: the robot descriptions loaded from a folder, the
//! simulated plants (the torque-actuated arm of 5.2 and of E4-E6, the latter with its filtered
//! measurement and torque limits), the gains and laws more than one experiment runs (5.2's
//! joint-space gains and adaptive law, the studies' admittance laws as `control`'s closed set,
//! 5.5's kinematic gains), the 30 runs of the statistical studies, and the helpers that write
//! CSV files and plots and read summaries.

use core::f64::consts::{FRAC_PI_2, PI};

use std::path::{Path, PathBuf};

use control::admittance::{
    AcLogParams, AdmittanceController, AdmittanceInput, AdmittanceKind, AdmittanceLaw,
    PoseTrajectory,
};
use control::dynamic::{Adaptive, AdaptiveKind, AdaptiveParams, JointGains, JointReference};
use control::filter::JointFilter;
use control::kinematic::{FirstOrderKinematic, FirstOrderParams, SecondOrderParams};
use control::{Spd3, Spd6};
use dq::{PureDualQuat, Quat, UnitDualQuat, UnitQuat};
use model::dynamics::gravity;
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

/// The torque-actuated `chain` at rest at `q0`, integrated by semi-implicit Euler (5.1), with its
/// reflected motor inertias `Mm` in its dynamics or not and the viscous friction `friction`
/// (N m s/rad, per joint).
pub(crate) fn torque_arm(
    chain: &SerialChain,
    motor_inertia: MotorInertia,
    friction: Vec<f64>,
    q0: &[f64],
) -> Result<TorqueArm, ExperimentError> {
    TorqueArm::new(
        chain,
        TorqueArmParams {
            motor_inertia,
            friction,
            integrator: Integrator::SemiImplicitEuler,
        },
        q0,
    )
    .map_err(ExperimentError::unsuitable)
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
    let mut arm = torque_arm(plant, MotorInertia::Include, vec![0.0; plant.dof()], q0)?;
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

/// The initial estimates `a(0)` of the adaptive laws (kg m^2): the thesis's of 5.2.3 (E3's
/// ACM), which E4's ACD and E5-E6's TAC start from too.
pub(crate) const INITIAL_ESTIMATES: [f64; 7] = [0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02];

/// The gains of 5.2 (E2, E3), on the seven joints: `K_P = 9`, `K_D = 6`, `K_I = 0`.
pub(crate) fn joint_gains() -> JointGains {
    JointGains::uniform(7, 9.0, 6.0, 0.0, 1.0)
}

/// The reference of 5.2: [`JOINT_GOAL`] at rest.
pub(crate) fn joint_goal_reference() -> JointReference<'static> {
    JointReference {
        q: &JOINT_GOAL,
        qd: &[0.0; 7],
        qdd: &[0.0; 7],
    }
}

/// The adaptive law `kind` of 5.2 (E2: AC and ACM, E3: ACM) for `model`, with the gains of
/// [`joint_gains`], `alpha = 1.5`, the adaptation rate `L = 0.15` on every joint and the initial
/// estimates `initial`.
pub(crate) fn joint_adaptive(
    model: &SerialChain,
    initial: Vec<f64>,
    kind: AdaptiveKind,
) -> Result<Adaptive, ExperimentError> {
    Adaptive::new(
        AdaptiveParams {
            gains: joint_gains(),
            alpha: 1.5,
            rates: vec![0.15; 7],
            initial,
            kind,
        },
        model,
    )
    .map_err(ExperimentError::unsuitable)
}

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

/// The simulated arm of E4-E6 as their torque controllers drive it (5.3, 5.4): `plant` with its
/// motor inertias and [`PLANT_FRICTION`], which the controllers' models do not have,
/// integrated by semi-implicit Euler (5.1); the controllers see its angles through the joint
/// filter of 5.3 (`alpha_filter = 0.3`, velocities by backward difference), one control period
/// at a time, and their torques are clamped at the joints' limits and held over the period's
/// plant steps (a zero-order hold).
pub(crate) struct FilteredTorquePlant<'a> {
    plant: &'a SerialChain,
    arm: TorqueArm,
    limits: Vec<f64>,
    filter: JointFilter,
    period: f64,
    substeps: usize,
}

impl<'a> FilteredTorquePlant<'a> {
    /// `plant` at rest at `q0`, controlled every `period` (s) and integrated `substeps` times
    /// per period.
    pub(crate) fn new(
        plant: &'a SerialChain,
        q0: &[f64],
        period: f64,
        substeps: usize,
    ) -> Result<Self, ExperimentError> {
        Ok(FilteredTorquePlant {
            plant,
            arm: torque_arm(plant, MotorInertia::Include, PLANT_FRICTION.to_vec(), q0)?,
            limits: plant.active_limits().map(|l| l.torque).collect(),
            filter: JointFilter::new(plant.dof(), 0.3).map_err(ExperimentError::unsuitable)?,
            period,
            substeps,
        })
    }

    /// The measured joint angles (rad).
    pub(crate) fn q(&self) -> &[f64] {
        self.arm.q()
    }

    /// The filtered measurement `(q_hat, qd_hat)` of this period: the filter advanced by one
    /// period on the measured angles.
    pub(crate) fn filtered(&mut self) -> (Vec<f64>, Vec<f64>) {
        let (q_hat, qd_hat) = self.filter.update(self.arm.q(), self.period);
        (q_hat.to_vec(), qd_hat.to_vec())
    }

    /// Clamps the commanded torques `tau` at the joints' torque limits; whether any was.
    pub(crate) fn clamp(&self, tau: &mut [f64]) -> bool {
        let mut clamped = false;
        for (t, &limit) in tau.iter_mut().zip(&self.limits) {
            if t.abs() > limit {
                *t = t.clamp(-limit, limit);
                clamped = true;
            }
        }
        clamped
    }

    /// Holds `tau` over one period: the plant steps, each under the external wrench that
    /// `wrench` gives at the angles the plant has then. Whether the arm stayed stable (no step
    /// refused, every angle below 100 rad).
    pub(crate) fn hold(
        &mut self,
        tau: &[f64],
        mut wrench: impl FnMut(&[f64]) -> Result<PureDualQuat, ExperimentError>,
    ) -> Result<bool, ExperimentError> {
        let dt = self.period / self.substeps as f64;
        for _ in 0..self.substeps {
            let w = wrench(self.arm.q())?;
            if self.arm.step(self.plant, tau, &w, dt).is_err() {
                return Ok(false);
            }
        }
        Ok(self.arm.q().iter().all(|x| x.abs() < 100.0))
    }
}

/// The inner-loop control signal `|u|`, `u = tau - g(q_hat)`: the torque beyond the gravity
/// compensation at the filtered angles (5.3.3, 5.4.3.3).
pub(crate) fn torque_beyond_gravity(
    model: &SerialChain,
    data: &mut ChainData,
    q_hat: &[f64],
    tau: &[f64],
) -> Result<f64, ExperimentError> {
    let g = gravity(model, data, q_hat).map_err(ExperimentError::unsuitable)?;
    Ok(tau
        .iter()
        .zip(g.iter())
        .map(|(t, g)| (t - g).powi(2))
        .sum::<f64>()
        .sqrt())
}

/// ACD's conditioning after its last step, `(cond M, cond(M + D))` (Theorem 4.3: `cond(M + D) <
/// cond(M)`); `D` shares the eigenvectors of `M`, so the eigenvalues of `M + D` are `sigma_k +
/// a_k`.
pub(crate) fn acd_conditioning(c: &Adaptive) -> (f64, f64) {
    let s = c.mass_matrix_singular_values();
    let a = c.estimates();
    let n = a.len();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for j in 0..n {
        lo = lo.min(s[j] + a[j]);
        hi = hi.max(s[j] + a[j]);
    }
    (s[0] / s[n - 1], hi / lo)
}

/// The second-order kinematic controller's gains of 5.5 (E8, E10, E11): `K_P = 25 I`,
/// `K_D = 10 I`, `k_dis = 1`, with the unwinding switch (Remark 4.7).
pub(crate) fn kinematic_params() -> Result<SecondOrderParams, ExperimentError> {
    Ok(SecondOrderParams {
        gain_p: Spd6::scaled_identity(25.0).map_err(ExperimentError::unsuitable)?,
        gain_d: Spd6::scaled_identity(10.0).map_err(ExperimentError::unsuitable)?,
        dissipation: 1.0,
        unwinding_switch: true,
        rank_tolerance: 1e-9,
    })
}

/// ACLog's parameters with isotropic gains, `M_d = inertia I`, `B_d = damping I`, `K_p = K_phi
/// = stiffness I`, the unwinding switch on or off: for what the closed set
/// ([`AdmittanceController`]) does not hold, ACLog with the switch off (E7) and the blocks of
/// the whole-body law (E10).
pub(crate) fn isotropic_aclog(
    inertia: f64,
    damping: f64,
    stiffness: f64,
    unwinding_switch: bool,
) -> Result<AcLogParams, ExperimentError> {
    let k = Spd3::scaled_identity(stiffness).map_err(ExperimentError::unsuitable)?;
    Ok(AcLogParams {
        inertia: Spd6::scaled_identity(inertia).map_err(ExperimentError::unsuitable)?,
        damping: Spd6::scaled_identity(damping).map_err(ExperimentError::unsuitable)?,
        stiffness_rotation: k,
        stiffness_translation: k,
        unwinding_switch,
    })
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
pub(crate) mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    /// This repository's robot descriptions, `config/robots`.
    pub(crate) fn robots() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots")
    }

    /// The LWR4+ of `config/robots`.
    pub(crate) fn lwr() -> SerialChain {
        load_chain(&robots(), "lwr4plus.toml").unwrap()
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
