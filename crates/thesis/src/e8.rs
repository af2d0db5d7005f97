//! E8 (5.5.4): ACLog against ACIm with the second-order kinematic inner loop on the LWR4+.
//!
//! The architecture of Figure 4.1 as 5.5 runs it: the admittance (ACLog (4.20) with the
//! unwinding switch (4.24), or ACIm (D.1)) outside, the second-order kinematic controller
//! (4.37) inside, its joint accelerations integrated twice by Newton's first-order
//! approximation, the integrated joint speeds saturated at 0.2 rad/s, and the result commanded
//! to the position-actuated LWR4+ (`sim::PositionArm`, no servo lag).
//!
//! Three parts:
//! 1. the statistical study of 5.5.4.1-5.5.4.4 (isotropic impedance) and of 5.5.4.7
//!    (non-isotropic): 30 free motions each, `x_c(0) = x(0)`, `x_d = FK(goal)` constant, nine
//!    metrics per run, the Wilcoxon rank-sum test per metric;
//! 2. the four special cases of 5.5.4.5 (free motion from a given displacement `x_cd(0)`);
//! 3. the two constant-wrench simulations of 5.5.4.6.

use core::f64::consts::PI;

use std::fmt::Write as _;
use std::path::Path;

use control::admittance::{AdmittanceInput, AdmittanceKind, AdmittanceLaw, PoseTrajectory};
use control::kinematic::SecondOrderKinematic;
use dq::unwinding::switched_log;
use dq::{PureDualQuat, UnitDualQuat, Vec3, Vec6};
use model::{ChainData, SerialChain};
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{
    Curves, INITIAL_CONFIGURATIONS, admittance_at, as_series, kinematic_params, law_name,
    load_chain, median, num, rot_z_half, thirty_runs, write,
};
use plot::line_plot;

/// The sample period of every E8 simulation (s): the thesis's 1 kHz.
const DT: f64 = 1e-3;
/// The length of a free motion of the statistical study (s), `t_end` of 5.5.4.2.
const STUDY_SECONDS: f64 = 35.0;
/// The length of the special cases and of the constant-wrench simulations (s): long enough for
/// ACIm's slow escape from near pi (case 2) to finish.
const SPECIAL_SECONDS: f64 = 60.0;
/// The saturation of the integrated joint speeds (rad/s), 5.5.
const JOINT_SPEED_CLAMP: f64 = 0.2;
/// A final tracking error `|2 vec6 log(x^* x_c)|` above which the arm has lost `x_c`.
const LOST_TRACKING: f64 = 1e-3;
/// Every how many steps a sample goes to the CSV files and the plots (20 ms).
const SAMPLE_EVERY: usize = 20;

/// The two admittance laws compared: ACLog (4.20) with the unwinding switch (4.24), and ACIm
/// (D.1), each run as the [`control::admittance::AdmittanceController`] of its law.
const LAWS: [AdmittanceKind; 2] = [AdmittanceKind::AcLog, AdmittanceKind::AcIm];

/// A desired apparent impedance: the diagonals of `M_d` and `B_d` (acting on the twist `[omega;
/// v]`, rotation first), `K_phi` and `K_p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Impedance {
    pub(crate) inertia: [f64; 6],
    pub(crate) damping: [f64; 6],
    pub(crate) k_phi: [f64; 3],
    pub(crate) k_p: [f64; 3],
}

impl Impedance {
    /// The law `kind` with this impedance (ACLogOnly with `K_d` of [`Impedance::stiffness`]).
    fn law(&self, kind: AdmittanceKind) -> AdmittanceLaw {
        let (inertia, damping) = (self.inertia, self.damping);
        let (stiffness_rotation, stiffness_translation) = (self.k_phi, self.k_p);
        match kind {
            AdmittanceKind::AcIm => AdmittanceLaw::Acim {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            },
            AdmittanceKind::AcLog => AdmittanceLaw::Aclog {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            },
            AdmittanceKind::AcLogOnly => AdmittanceLaw::AclogOnly {
                inertia,
                damping,
                stiffness: self.stiffness(),
            },
        }
    }

    /// The diagonal of `K_d = diag(K_phi, K_p)` (5.5.4.2), in the order of `e = [phi n; p]`.
    fn stiffness(&self) -> [f64; 6] {
        let (r, t) = (self.k_phi, self.k_p);
        [r[0], r[1], r[2], t[0], t[1], t[2]]
    }
}

/// 5.5: `M_d = 1.5 I`, `B_d = 300 I`, `K_p = K_phi = 80 I`.
pub(crate) const ISOTROPIC: Impedance = Impedance {
    inertia: [1.5; 6],
    damping: [300.0; 6],
    k_phi: [80.0; 3],
    k_p: [80.0; 3],
};

/// 5.5.4.7: `M_d = 1.5 I`, `B_d = diag(300, 300, 300, 200, 200, 200)` (read on `[omega; v]`:
/// 300 on the rotation, 200 on the translation), `K_p = diag(95, 95, 100)`, `K_phi =
/// diag(92, 92, 90)`.
pub(crate) const NON_ISOTROPIC: Impedance = Impedance {
    inertia: [1.5; 6],
    damping: [300.0, 300.0, 300.0, 200.0, 200.0, 200.0],
    k_phi: [92.0, 92.0, 90.0],
    k_p: [95.0, 95.0, 100.0],
};

/// `e = 2 vec6(log x_cd) = [phi n; p]` (5.5.4.2), with the log of the representative of `x_cd`
/// nearer to 1 (4.24): the error is the short way to the pose, for both laws (`x_cd` and
/// `-x_cd` are the same pose, and ACIm does not tell them apart).
pub(crate) fn pose_error(x_cd: &UnitDualQuat) -> Vec6 {
    switched_log(x_cd).vec6() * 2.0
}

/// `g(t)` with `m g'' + b g' + k g = 0`, `g(0) = 1`, `g'(0) = 0`, in closed form: one axis of the
/// desired error dynamics `M_d e'' + B_d e' + K_d e = 0` (5.5.4.2), which decouples per axis
/// since `M_d`, `B_d` and `K_d` are diagonal, so `e_d,i(t) = e_i(0) g_i(t)`.
pub(crate) fn unit_response(m: f64, b: f64, k: f64, t: f64) -> f64 {
    let disc = b * b - 4.0 * m * k;
    let a = -b / (2.0 * m);
    if disc > 1e-12 * b * b {
        // overdamped: roots s2 < s1 < 0, s1 from Vieta's s1 s2 = k / m (no cancellation)
        let s2 = (-b - disc.sqrt()) / (2.0 * m);
        let s1 = k / (m * s2);
        (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s2 - s1)
    } else if disc < -1e-12 * b * b {
        let w = (-disc).sqrt() / (2.0 * m);
        (a * t).exp() * ((w * t).cos() - a / w * (w * t).sin())
    } else {
        (a * t).exp() * (1.0 - a * t)
    }
}

/// The nine metrics of one run (5.5.4.2-5.5.4.4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Metrics {
    /// `sqrt(int e~^2 dt)`, `e~ = | |e_d| - |e| |`.
    pub(crate) disc_total: f64,
    /// `mu_t(e~)`.
    pub(crate) disc_mean: f64,
    /// `max_t(e~)`.
    pub(crate) disc_max: f64,
    /// `sqrt(int |vec8 ddx_c|^2 dt)`.
    pub(crate) xcc_effort: f64,
    /// `max_t |vec8 ddx_c|`.
    pub(crate) xcc_max: f64,
    /// `mu_t |vec8 ddx_c|`.
    pub(crate) xcc_mean: f64,
    /// `sqrt(int |u|^2 dt)`, `u` the output of (4.37) (rad/s^2).
    pub(crate) u_effort: f64,
    /// `max_t |u|`.
    pub(crate) u_max: f64,
    /// `mu_t |u|`.
    pub(crate) u_mean: f64,
}

/// The metrics' names (CSV columns, summary keys), in the order of [`Metrics::values`].
const METRIC_NAMES: [&str; 9] = [
    "discrepancy_total",
    "discrepancy_mean",
    "discrepancy_max",
    "xcc_effort",
    "xcc_max",
    "xcc_mean",
    "u_effort",
    "u_max",
    "u_mean",
];

impl Metrics {
    fn values(&self) -> [f64; 9] {
        [
            self.disc_total,
            self.disc_mean,
            self.disc_max,
            self.xcc_effort,
            self.xcc_max,
            self.xcc_mean,
            self.u_effort,
            self.u_max,
            self.u_mean,
        ]
    }
}

/// One closed-loop simulation: the arm at rest at `q0`, `x_c(0) = x(0)`, the admittance starting
/// from the displacement `x_cd(0)` at rest, so `x_d = x_c(0) x_cd(0) = x(0) x_cd(0)` (from
/// `x_cd = x_c^* x_d`), constant; `wrench` (vec6 `[f; m]`) acts at the end-effector, in its
/// frame, throughout.
pub(crate) struct Setup<'a> {
    pub(crate) chain: &'a SerialChain,
    pub(crate) q0: &'a [f64],
    pub(crate) x_cd0: UnitDualQuat,
    pub(crate) wrench: PureDualQuat,
    pub(crate) impedance: Impedance,
    pub(crate) law: AdmittanceKind,
    pub(crate) seconds: f64,
    pub(crate) dt: f64,
}

/// What a simulation gives: the metrics, samples every [`SAMPLE_EVERY`] steps, and the numbers
/// the special cases are judged by.
#[derive(Clone, Debug, Default)]
pub(crate) struct Trace {
    pub(crate) metrics: Metrics,
    /// Sample times (s).
    pub(crate) t: Vec<f64>,
    /// `|e|` (5.5.4.2).
    pub(crate) e: Vec<f64>,
    /// `|e_d|`.
    pub(crate) e_d: Vec<f64>,
    /// The rotation part `phi` of `|e|` (rad).
    pub(crate) angle: Vec<f64>,
    /// The translation part `|p|` of `|e|` (m).
    pub(crate) distance: Vec<f64>,
    /// `|vec8 ddx_c|`.
    pub(crate) xcc: Vec<f64>,
    /// `|u|` (rad/s^2).
    pub(crate) u: Vec<f64>,
    /// The robot's tracking error `|2 vec6 log(x^* x_c)|`.
    pub(crate) tracking: Vec<f64>,
    /// `Re P(x_cd)` at the end: near 1 or -1 when it has converged.
    pub(crate) x_cd_end_real: f64,
    /// The rotation travelled by `x_c` relative to `x_d`, `int |omega| dt`, from the rotation
    /// angle of `x_cd` followed continuously (rad).
    pub(crate) rotation_travelled: f64,
    /// `max_t |q(t) - q(0)|_inf` (rad).
    pub(crate) max_joint_motion: f64,
    /// Whether a joint went past its position limit (the simulator does not enforce them).
    pub(crate) beyond_joint_limits: bool,
    /// The share of steps in which some joint speed was saturated.
    pub(crate) saturated_share: f64,
}

impl Trace {
    /// The first sample time at which the rotation angle is at most `fraction` of its initial
    /// value and stays there (None if it never does, or started at zero).
    pub(crate) fn settling_time(&self, fraction: f64) -> Option<f64> {
        let a0 = *self.angle.first()?;
        if a0 <= 0.0 {
            return None;
        }
        let last_above = self.angle.iter().rposition(|&a| a > fraction * a0);
        match last_above {
            None => self.t.first().copied(),
            Some(i) => self.t.get(i + 1).copied(),
        }
    }
}

/// Runs one closed loop (5.5): per step, the admittance ((4.20) or (D.1)) with the trajectory
/// generation (4.3)-(4.5), the second-order kinematic controller (4.37) on the commanded joint
/// state, its output integrated twice (Newton's first-order approximation) with the joint
/// speeds saturated at [`JOINT_SPEED_CLAMP`], the position-actuated arm moved to the command.
pub(crate) fn simulate(s: &Setup) -> Result<Trace, ExperimentError> {
    let chain = s.chain;
    let n = chain.dof();
    let steps = (s.seconds / s.dt).round() as usize;
    let mut law = admittance_at(&s.impedance.law(s.law), s.x_cd0)?;
    let mut inner = SecondOrderKinematic::new(kinematic_params()?, chain)
        .map_err(ExperimentError::unsuitable)?;
    let mut arm = sim::PositionArm::new(chain, sim::PositionArmParams { lag: 0.0 }, s.q0)
        .map_err(ExperimentError::unsuitable)?;
    let mut data = ChainData::new(chain);
    let fk = |data: &mut ChainData, q: &[f64]| {
        model::kinematics::forward_kinematics(chain, data, q)
            .copied()
            .map_err(ExperimentError::unsuitable)
    };
    let x0 = fk(&mut data, s.q0)?;
    let desired = PoseTrajectory::at_rest(x0 * s.x_cd0);
    let limits: Vec<(f64, f64)> = chain
        .active_limits()
        .map(|l| (l.position_min, l.position_max))
        .collect();

    // the desired error dynamics: e_d,i(t) = e_i(0) g_i(t)
    let e0 = pose_error(&s.x_cd0);
    let k_d = s.impedance.stiffness();
    let e_d_norm = |t: f64| {
        (0..6)
            .map(|i| {
                let g = unit_response(s.impedance.inertia[i], s.impedance.damping[i], k_d[i], t);
                (e0[i] * g).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };

    let mut tr = Trace {
        t: vec![0.0],
        e: vec![e0.norm()],
        e_d: vec![e0.norm()],
        angle: vec![e0.fixed_rows::<3>(0).norm()],
        distance: vec![e0.fixed_rows::<3>(3).norm()],
        xcc: vec![0.0],
        u: vec![0.0],
        tracking: vec![0.0],
        ..Trace::default()
    };
    let (mut q_cmd, mut qd_cmd) = (s.q0.to_vec(), vec![0.0; n]);
    let (mut d2, mut d1, mut dmax) = (0.0, 0.0, 0.0_f64);
    let (mut x2, mut x1, mut xmax) = (0.0, 0.0, 0.0_f64);
    let (mut u2, mut u1, mut umax) = (0.0, 0.0, 0.0_f64);
    let mut saturated_steps = 0usize;
    // the rotation angle of x_cd in [0, 2 pi], followed continuously for the rotation travelled
    let mut prev_angle = s.x_cd0.angle();
    for k in 0..steps {
        let t = (k + 1) as f64 * s.dt;
        let x = fk(&mut data, arm.q())?;
        let compliant = law
            .step(
                &AdmittanceInput {
                    desired,
                    wrench: s.wrench,
                    r_eff: x.rotation(),
                },
                s.dt,
            )
            .map_err(|e| ExperimentError::step_failed("E8", "admittance", t, e))?;
        let qdd = inner
            .step(chain, &q_cmd, &qd_cmd, &compliant, s.dt)
            .map_err(|e| ExperimentError::step_failed("E8", "inner loop", t, e))?;
        let u = qdd.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut saturated = false;
        for i in 0..n {
            let v = qd_cmd[i] + s.dt * qdd[i];
            let c = v.clamp(-JOINT_SPEED_CLAMP, JOINT_SPEED_CLAMP);
            saturated |= c != v;
            qd_cmd[i] = c;
            q_cmd[i] += s.dt * c;
        }
        saturated_steps += usize::from(saturated);
        arm.step(&q_cmd, s.dt)
            .map_err(ExperimentError::unsuitable)?;
        for (i, &qi) in arm.q().iter().enumerate() {
            tr.max_joint_motion = tr.max_joint_motion.max((qi - s.q0[i]).abs());
            tr.beyond_joint_limits |= qi < limits[i].0 || qi > limits[i].1;
        }

        let x_cd = law.displacement();
        let angle = x_cd.angle();
        let mut da = (angle - prev_angle).abs();
        da = da.min(2.0 * PI - da);
        tr.rotation_travelled += da;
        prev_angle = angle;
        let e = pose_error(&x_cd).norm();
        let disc = (e_d_norm(t) - e).abs();
        let xcc = compliant.ddx.vec8().norm();
        d2 += disc * disc * s.dt;
        d1 += disc;
        dmax = dmax.max(disc);
        x2 += xcc * xcc * s.dt;
        x1 += xcc;
        xmax = xmax.max(xcc);
        u2 += u * u * s.dt;
        u1 += u;
        umax = umax.max(u);
        if (k + 1) % SAMPLE_EVERY == 0 {
            let err = pose_error(&x_cd);
            let x_now = fk(&mut data, arm.q())?;
            tr.t.push(t);
            tr.e.push(e);
            tr.e_d.push(e_d_norm(t));
            tr.angle.push(err.fixed_rows::<3>(0).norm());
            tr.distance.push(err.fixed_rows::<3>(3).norm());
            tr.xcc.push(xcc);
            tr.u.push(u);
            tr.tracking
                .push(pose_error(&(x_now.inverse() * compliant.x)).norm());
        }
    }
    let m = steps.max(1) as f64;
    tr.metrics = Metrics {
        disc_total: d2.sqrt(),
        disc_mean: d1 / m,
        disc_max: dmax,
        xcc_effort: x2.sqrt(),
        xcc_max: xmax,
        xcc_mean: x1 / m,
        u_effort: u2.sqrt(),
        u_max: umax,
        u_mean: u1 / m,
    };
    tr.x_cd_end_real = law.displacement().rotation().w;
    tr.saturated_share = saturated_steps as f64 / m;
    Ok(tr)
}

/// Runs `jobs` on up to two threads (the machine is shared), keeping their order.
fn run_all<T: Send, F: Fn(usize) -> Result<T, ExperimentError> + Sync>(
    count: usize,
    job: F,
) -> Result<Vec<T>, ExperimentError> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 2);
    let job = &job;
    let mut results: Vec<(usize, Result<T, ExperimentError>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|w| {
                scope.spawn(move || {
                    (w..count)
                        .step_by(threads)
                        .map(|i| (i, job(i)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join().unwrap_or_else(|_| {
                    vec![(
                        usize::MAX,
                        Err(ExperimentError::WorkerPanicked { experiment: "E8" }),
                    )]
                })
            })
            .collect()
    });
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

/// One study (isotropic or not): 30 runs x 2 laws. Returns the per-law metrics of each run and
/// the traces of run 0 (the representative run).
struct Study {
    metrics: [Vec<Metrics>; 2],
    /// Per run: the initial rotation (rad) and translation (m) of `e`, the robot's final
    /// tracking error, whether a joint went past its limit.
    info: [Vec<(f64, f64, f64, bool)>; 2],
    representative: [Trace; 2],
    max_final_tracking: f64,
    beyond_limits: usize,
    saturated_share: f64,
}

fn study(
    chain: &SerialChain,
    runs: &[crate::setup::Run],
    imp: Impedance,
    label: &str,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Study, ExperimentError> {
    let goals: Vec<UnitDualQuat> = {
        let mut data = ChainData::new(chain);
        runs.iter()
            .map(|r| {
                let x0 = *model::kinematics::forward_kinematics(chain, &mut data, &r.q0)
                    .map_err(ExperimentError::unsuitable)?;
                let xd = *model::kinematics::forward_kinematics(chain, &mut data, &r.goal)
                    .map_err(ExperimentError::unsuitable)?;
                // x_cd(0) = x_c(0)^* x_d with x_c(0) = x(0)
                Ok(x0.inverse() * xd)
            })
            .collect::<Result<_, ExperimentError>>()?
    };
    let traces = run_all(runs.len() * 2, |j| {
        let (i, law) = (j / 2, LAWS[j % 2]);
        let tr = simulate(&Setup {
            chain,
            q0: &runs[i].q0,
            x_cd0: goals[i],
            wrench: PureDualQuat::ZERO,
            impedance: imp,
            law,
            seconds: STUDY_SECONDS,
            dt: DT,
        })?;
        if i % 10 == 9 && law == AdmittanceKind::AcIm {
            progress(&format!("E8 {label}: run {} of 30 done", i + 1));
        }
        // keep the samples of the representative run only
        Ok(if i == 0 {
            tr
        } else {
            Trace {
                tracking: tr.tracking.last().copied().into_iter().collect(),
                angle: tr.angle.first().copied().into_iter().collect(),
                distance: tr.distance.first().copied().into_iter().collect(),
                saturated_share: tr.saturated_share,
                beyond_joint_limits: tr.beyond_joint_limits,
                metrics: tr.metrics,
                ..Trace::default()
            }
        })
    })?;
    let mut st = Study {
        metrics: [Vec::new(), Vec::new()],
        info: [Vec::new(), Vec::new()],
        representative: [Trace::default(), Trace::default()],
        max_final_tracking: 0.0,
        beyond_limits: 0,
        saturated_share: 0.0,
    };
    for (j, tr) in traces.into_iter().enumerate() {
        let l = j % 2;
        st.metrics[l].push(tr.metrics);
        st.info[l].push((
            tr.angle.first().copied().unwrap_or(f64::NAN),
            tr.distance.first().copied().unwrap_or(f64::NAN),
            tr.tracking.last().copied().unwrap_or(f64::NAN),
            tr.beyond_joint_limits,
        ));
        st.max_final_tracking = st
            .max_final_tracking
            .max(tr.tracking.last().copied().unwrap_or(0.0));
        st.beyond_limits += usize::from(tr.beyond_joint_limits);
        st.saturated_share += tr.saturated_share / (2 * runs.len()) as f64;
        if j / 2 == 0 {
            st.representative[l] = tr;
        }
    }
    Ok(st)
}

/// The Wilcoxon rank-sum p-value, medians and the smaller law per metric, as JSON.
fn compare(st: &Study) -> Value {
    let mut p = serde_json::Map::new();
    let mut med = [serde_json::Map::new(), serde_json::Map::new()];
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        let col = |l: usize| -> Vec<f64> { st.metrics[l].iter().map(|m| m.values()[k]).collect() };
        let (a, b) = (col(0), col(1));
        let pv = stats::wilcoxon_rank_sum(&a, &b)
            .map(|r| r.p_value)
            .unwrap_or(f64::NAN);
        p.insert((*name).to_string(), json!(pv));
        med[0].insert((*name).to_string(), json!(median(&a)));
        med[1].insert((*name).to_string(), json!(median(&b)));
    }
    let [m_log, m_im] = med;
    // the runs in which the arm followed x_c under both laws: the inner-loop signal of a run
    // in which the arm got stuck (at the elbow singularity q4 = 0) says nothing of the law
    let tracked: Vec<usize> = (0..st.metrics[0].len())
        .filter(|&i| (0..2).all(|l| st.info[l].get(i).is_some_and(|x| x.2 < LOST_TRACKING)))
        .collect();
    let mut p_tracked = serde_json::Map::new();
    for (k, name) in METRIC_NAMES.iter().enumerate().skip(6) {
        let col = |l: usize| -> Vec<f64> {
            tracked
                .iter()
                .map(|&i| st.metrics[l][i].values()[k])
                .collect()
        };
        let pv = stats::wilcoxon_rank_sum(&col(0), &col(1))
            .map(|r| r.p_value)
            .unwrap_or(f64::NAN);
        p_tracked.insert((*name).to_string(), json!(pv));
    }
    let lost = |l: usize| {
        st.info[l]
            .iter()
            .filter(|x| x.2.is_nan() || x.2 >= LOST_TRACKING)
            .count()
    };
    json!({
        "wilcoxon_p": p,
        "median_ACLog": m_log,
        "median_ACIm": m_im,
        "runs": st.metrics[0].len(),
        "runs_where_the_arm_lost_x_c_ACLog": lost(0),
        "runs_where_the_arm_lost_x_c_ACIm": lost(1),
        "runs_tracked_under_both_laws": tracked.len(),
        "wilcoxon_p_inner_loop_tracked_runs_only": p_tracked,
        "max_final_tracking_error": st.max_final_tracking,
        "runs_past_a_joint_limit": st.beyond_limits,
        "share_of_steps_with_a_saturated_joint_speed": st.saturated_share,
    })
}

fn metrics_csv(csv: &mut String, study: &str, st: &Study, runs: &[crate::setup::Run]) {
    for (l, law) in LAWS.into_iter().enumerate() {
        for (i, m) in st.metrics[l].iter().enumerate() {
            let _ = write!(
                csv,
                "{study},{i},{},{}",
                runs.get(i).map(|r| r.start_index).unwrap_or(0),
                law_name(law)
            );
            for v in m.values() {
                let _ = write!(csv, ",{v}");
            }
            if let Some((a, d, tr, lim)) = st.info[l].get(i) {
                let _ = write!(csv, ",{a},{d},{tr},{lim}");
            }
            csv.push('\n');
        }
    }
}

/// A special case: its name, `x_cd(0)`, the wrench at the end-effector.
struct Special {
    key: &'static str,
    x_cd0: UnitDualQuat,
    wrench: PureDualQuat,
}

fn specials() -> Vec<Special> {
    let w = PureDualQuat::new(Vec3::new(4.0, 0.8, 0.8), Vec3::zeros());
    let p = Vec3::new(0.05, 0.01, 0.01);
    let with_p = |half: f64, p: Vec3| {
        UnitDualQuat::from_rotation_translation(&rot_z_half(half).rotation(), &p)
    };
    vec![
        Special {
            key: "case 1: rotation of pi about z",
            x_cd0: rot_z_half(PI / 2.0),
            wrench: PureDualQuat::ZERO,
        },
        Special {
            key: "case 2: rotation of pi - 0.004 about z",
            x_cd0: rot_z_half(PI / 2.0 - 0.002),
            wrench: PureDualQuat::ZERO,
        },
        Special {
            key: "case 3: x_cd = -1",
            x_cd0: -UnitDualQuat::IDENTITY,
            wrench: PureDualQuat::ZERO,
        },
        Special {
            key: "case 4: cos(pi + 0.5) + k sin(pi + 0.5)",
            x_cd0: rot_z_half(PI + 0.5),
            wrench: PureDualQuat::ZERO,
        },
        Special {
            key: "wrench 1: pi about z, p_cd = (0.05, 0.01, 0.01)",
            x_cd0: with_p(PI / 2.0, p),
            wrench: w,
        },
        Special {
            key: "wrench 2: pi - 0.004 about z, p_cd = -(0.05, 0.01, 0.01)",
            x_cd0: with_p(PI / 2.0 - 0.002, -p),
            wrench: w,
        },
    ]
}

/// The numbers of one special case run.
fn special_numbers(tr: &Trace) -> Value {
    let first = |v: &[f64]| v.first().copied().unwrap_or(f64::NAN);
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    let e_span =
        tr.e.iter()
            .copied()
            .fold(0.0_f64, |m, e| m.max((e - first(&tr.e)).abs()));
    json!({
        "error_norm_start": first(&tr.e),
        "error_norm_end": last(&tr.e),
        "max_change_of_error_norm": e_span,
        "rotation_start_rad": first(&tr.angle),
        "rotation_end_rad": last(&tr.angle),
        "translation_end_m": last(&tr.distance),
        "time_to_5_percent_of_rotation_s": tr.settling_time(0.05),
        "rotation_travelled_rad": tr.rotation_travelled,
        "x_cd_end_real_part": tr.x_cd_end_real,
        "max_joint_motion_rad": tr.max_joint_motion,
        "final_tracking_error": last(&tr.tracking),
        "max_discrepancy": tr.metrics.disc_max,
        "past_a_joint_limit": tr.beyond_joint_limits,
    })
}

/// Runs E8 and returns its summary (`thesis`, `measured`, optional `note`).
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    let lwr = load_chain(ctx.robots, "lwr4plus.toml")?;
    let runs = thirty_runs(&lwr)?;

    // 1. the statistical studies
    let mut metrics_text = String::from("study,run,start_index,law");
    for name in METRIC_NAMES {
        let _ = write!(metrics_text, ",{name}");
    }
    metrics_text.push_str(
        ",initial_rotation_rad,initial_translation_m,final_tracking_error,past_a_joint_limit",
    );
    metrics_text.push('\n');
    let mut measured = serde_json::Map::new();
    let mut studies = Vec::new();
    for (key, imp) in [("isotropic", ISOTROPIC), ("non-isotropic", NON_ISOTROPIC)] {
        let st = study(&lwr, &runs, imp, key, ctx.progress)?;
        metrics_csv(&mut metrics_text, key, &st, &runs);
        measured.insert(key.to_string(), compare(&st));
        studies.push((key, st));
    }
    write(&dir.join("e8_runs.csv"), &metrics_text)?;

    // the representative run (run 0) of each study
    let mut rep = String::from("study,law,t,e,e_d,discrepancy,xcc,u,tracking_error\n");
    for (key, st) in &studies {
        let mut curves: Curves = Vec::new();
        for (l, law) in LAWS.into_iter().enumerate() {
            let tr = &st.representative[l];
            for i in 0..tr.t.len() {
                let _ = writeln!(
                    rep,
                    "{key},{},{},{},{},{},{},{},{}",
                    law_name(law),
                    tr.t[i],
                    tr.e[i],
                    tr.e_d[i],
                    (tr.e_d[i] - tr.e[i]).abs(),
                    tr.xcc[i],
                    tr.u[i],
                    tr.tracking[i]
                );
            }
            curves.push((
                format!("|e|, {}", law_name(law)),
                tr.t.iter().copied().zip(tr.e.iter().copied()).collect(),
            ));
            if l == 0 {
                curves.push((
                    "|e_d|, desired error dynamics".to_string(),
                    tr.t.iter().copied().zip(tr.e_d.iter().copied()).collect(),
                ));
            }
        }
        let disc: Curves = LAWS
            .into_iter()
            .enumerate()
            .map(|(l, law)| {
                let tr = &st.representative[l];
                (
                    format!("discrepancy | |e_d| - |e| |, {}", law_name(law)),
                    tr.t.iter()
                        .zip(tr.e.iter().zip(&tr.e_d))
                        .map(|(&t, (&e, &ed))| (t, (ed - e).abs().max(1e-12)))
                        .collect(),
                )
            })
            .collect();
        let slug = key.replace('-', "_");
        line_plot(
            &dir.join(format!("e8_{slug}_run0_error.png")),
            &format!("E8 ({key}): error norm of run 0, ACLog vs ACIm vs the desired dynamics"),
            "time (s)",
            "|e| = |2 vec6 log x_cd| (rad, m)",
            &as_series(&curves),
            false,
        )?;
        line_plot(
            &dir.join(format!("e8_{slug}_run0_discrepancy.png")),
            &format!("E8 ({key}): discrepancy of run 0"),
            "time (s)",
            "| |e_d| - |e| | (rad, m; floored at 1e-12)",
            &as_series(&disc),
            true,
        )?;
        for (group, range, unit) in [
            ("discrepancy", 0..3, "rad, m"),
            ("outer-loop control signal |vec8 ddx_c|", 3..6, "1/s^2"),
            ("inner-loop control signal |u|", 6..9, "rad/s^2"),
        ] {
            let mut groups: Vec<(String, Vec<f64>)> = Vec::new();
            for k in range {
                for (l, law) in LAWS.into_iter().enumerate() {
                    groups.push((
                        format!(
                            "{}: {}",
                            law_name(law),
                            METRIC_NAMES[k].rsplit('_').next().unwrap_or("")
                        ),
                        st.metrics[l].iter().map(|m| m.values()[k]).collect(),
                    ));
                }
            }
            let file = format!("e8_{slug}_{}.png", group.split(' ').next().unwrap_or(group));
            plot::box_plot(
                &dir.join(file),
                &format!("E8 ({key}): {group}, 30 runs"),
                &format!("total (per sqrt(s)), mean, max ({unit})"),
                &groups,
                true,
            )?;
        }
    }
    write(&dir.join("e8_representative_run.csv"), &rep)?;

    // 2-3. the special cases and the constant-wrench simulations, from E5's q(0)
    let q0 = INITIAL_CONFIGURATIONS[0];
    let cases = specials();
    let traces = run_all(cases.len() * 2, |j| {
        let c = &cases[j / 2];
        simulate(&Setup {
            chain: &lwr,
            q0: &q0,
            x_cd0: c.x_cd0,
            wrench: c.wrench,
            impedance: ISOTROPIC,
            law: LAWS[j % 2],
            seconds: SPECIAL_SECONDS,
            dt: DT,
        })
    })?;
    let mut sp_csv = String::from("case,law,t,e,e_d,rotation,translation,tracking_error\n");
    let mut sp = serde_json::Map::new();
    let mut groups: [Curves; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for (j, tr) in traces.iter().enumerate() {
        let (c, law) = (&cases[j / 2], LAWS[j % 2]);
        for i in 0..tr.t.len() {
            let _ = writeln!(
                sp_csv,
                "{},{},{},{},{},{},{},{}",
                c.key,
                law_name(law),
                tr.t[i],
                tr.e[i],
                tr.e_d[i],
                tr.angle[i],
                tr.distance[i],
                tr.tracking[i]
            );
        }
        let entry = sp.entry(c.key.to_string()).or_insert_with(|| json!({}));
        entry[law_name(law)] = special_numbers(tr);
        let short = c.key.split(':').next().unwrap_or(c.key);
        groups[(j / 4).min(2)].push((
            format!("{short}, {}", law_name(law)),
            tr.t.iter().copied().zip(tr.e.iter().copied()).collect(),
        ));
    }
    write(&dir.join("e8_special_cases.csv"), &sp_csv)?;
    for (g, (file, title)) in [
        (
            "e8_special_cases_1_2.png",
            "E8: free motion from (near) pi, cases 1-2 (5.5.4.5)",
        ),
        (
            "e8_special_cases_3_4.png",
            "E8: free motion from -1 and near -1, cases 3-4 (5.5.4.5)",
        ),
        (
            "e8_constant_wrench.png",
            "E8: constant wrench [4, 0.8, 0.8, 0, 0, 0] from (near) pi (5.5.4.6)",
        ),
    ]
    .iter()
    .enumerate()
    {
        line_plot(
            &dir.join(file),
            title,
            "time (s)",
            "|e| = |2 vec6 log x_cd| (rad, m)",
            &as_series(&groups[g]),
            false,
        )?;
    }
    measured.insert("special cases".to_string(), Value::Object(sp));

    Ok(json!({
        "thesis": "isotropic (Md = 1.5 I, Bd = 300 I, Kp = K_phi = 80 I): ACLog's discrepancy from the desired error dynamics much smaller than ACIm's (Wilcoxon p = 1.67e-12, 5.99e-13, 2.75e-9 for total, mean, max), the outer- and inner-loop control signals equivalent (p = 0.33-0.88); non-isotropic: all nine equivalent (p = 0.11-0.70); ACIm trapped at pi (error norm constant) and slow near it, ACLog converges; from x_cd = -1 nothing moves (no unwinding); from cos(pi + 0.5) + k sin(pi + 0.5) both decay at the same rate towards -1; under the constant wrench ACIm's rotation stays at pi, ACLog's returns",
        "note": format!(
            "the arm lost x_c (it lags behind x_c under the speed saturation; the lost run examined ended stretched at the elbow singularity q4 = 0) in {} isotropic and {} non-isotropic runs of the 60 each; the p-values of |u| over the runs tracked under both laws are given too; closed loop on the LWR4+ at dt = {DT} s, {STUDY_SECONDS} s per run ({SPECIAL_SECONDS} s for the special cases), joint speeds saturated at {JOINT_SPEED_CLAMP} rad/s; e = 2 vec6 log x_cd of the admittance's own state (the switched log, the short way, for both laws), e_d in closed form per axis; B_d = diag(300, 300, 300, 200, 200, 200) read on the twist [omega; v], 300 on the rotation; special cases start from E5's q(0) with x_c(0) = x(0) and x_d = x(0) x_cd(0); the simulator does not enforce joint position limits",
            lost_runs(&measured, "isotropic"),
            lost_runs(&measured, "non-isotropic"),
        ),
        "measured": measured,
    }))
}

fn lost_runs(m: &serde_json::Map<String, Value>, study: &str) -> f64 {
    let v = m.get(study).cloned().unwrap_or(Value::Null);
    num(&v, &["runs_where_the_arm_lost_x_c_ACLog"]) + num(&v, &["runs_where_the_arm_lost_x_c_ACIm"])
}

/// The verdict on E8's summary: ("reproduced" | "partly" | "not reproduced", why).
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"];
    let p = |study: &str, k: &str| num(m, &[study, "wilcoxon_p", k]);
    let med = |study: &str, law: &str, k: &str| num(m, &[study, &format!("median_{law}"), k]);
    let disc = &METRIC_NAMES[..3];
    let ctrl = &METRIC_NAMES[3..];
    let iso_disc = disc.iter().all(|k| {
        p("isotropic", k) < 0.05 && med("isotropic", "ACLog", k) < med("isotropic", "ACIm", k)
    });
    let iso_ctrl = ctrl.iter().all(|k| p("isotropic", k) > 0.05);
    let non_iso = METRIC_NAMES.iter().all(|k| p("non-isotropic", k) > 0.05);
    let sc = |case: &str, law: &str, k: &str| num(m, &["special cases", case, law, k]);
    let keys: Vec<&'static str> = specials().iter().map(|s| s.key).collect();
    let (c1, c2, c3, c4, w1, w2) = (keys[0], keys[1], keys[2], keys[3], keys[4], keys[5]);
    let trapped = sc(c1, "ACIm", "max_change_of_error_norm") < 1e-6
        && sc(c1, "ACLog", "error_norm_end") < 0.05 * sc(c1, "ACLog", "error_norm_start");
    let t = |case: &str, law: &str| {
        let v = num(
            m,
            &[
                "special cases",
                case,
                law,
                "time_to_5_percent_of_rotation_s",
            ],
        );
        if v.is_nan() { f64::INFINITY } else { v }
    };
    let slow = t(c2, "ACIm") > 2.0 * t(c2, "ACLog") && t(c2, "ACLog").is_finite();
    let still = sc(c3, "ACLog", "max_change_of_error_norm") < 1e-9
        && sc(c3, "ACIm", "max_change_of_error_norm") < 1e-9
        && sc(c3, "ACLog", "max_joint_motion_rad") < 1e-9
        && sc(c3, "ACIm", "max_joint_motion_rad") < 1e-9;
    let same_rate = (t(c4, "ACLog") - t(c4, "ACIm")).abs() < 0.1 * t(c4, "ACLog")
        && sc(c4, "ACLog", "x_cd_end_real_part") < 0.0
        && sc(c4, "ACIm", "x_cd_end_real_part") < 0.0;
    let wrench = (sc(w1, "ACIm", "rotation_end_rad") - PI).abs() < 1e-6
        && sc(w1, "ACLog", "rotation_end_rad") < 0.05 * PI
        && t(w2, "ACIm") > 2.0 * t(w2, "ACLog");
    let special = trapped && slow && still && same_rate && wrench;
    let list = |study: &str, ks: &[&str]| {
        ks.iter()
            .map(|k| format!("{k} {:.2e}", p(study, k)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let why = format!(
        "isotropic study, Wilcoxon p: {} (medians ACLog/ACIm of the total discrepancy {:.3e}/{:.3e}); control signals {}; non-isotropic: {}. Case 1 (pi): ACIm's error norm changes by {:.1e} in {SPECIAL_SECONDS} s, ACLog's goes from {:.3} to {:.1e}; case 2 (pi - 0.004): 5 % of the rotation after {:.1} s (ACLog) and {:.1} s (ACIm); case 3 (-1): error norm changes by {:.1e}, joints move by {:.1e} rad; case 4: 5 % after {:.2} s (ACLog) and {:.2} s (ACIm), both to -1 (Re P(x_cd) = {:.3}, {:.3}); constant wrench from pi: ACIm's rotation ends at {:.6} rad, ACLog's at {:.1e} rad; from pi - 0.004: 5 % after {:.1} s (ACLog) and {:.1} s (ACIm)",
        list("isotropic", disc),
        med("isotropic", "ACLog", disc[0]),
        med("isotropic", "ACIm", disc[0]),
        list("isotropic", ctrl),
        list("non-isotropic", &METRIC_NAMES),
        sc(c1, "ACIm", "max_change_of_error_norm"),
        sc(c1, "ACLog", "error_norm_start"),
        sc(c1, "ACLog", "error_norm_end"),
        t(c2, "ACLog"),
        t(c2, "ACIm"),
        sc(c3, "ACLog", "max_change_of_error_norm").max(sc(c3, "ACIm", "max_change_of_error_norm")),
        sc(c3, "ACLog", "max_joint_motion_rad").max(sc(c3, "ACIm", "max_joint_motion_rad")),
        t(c4, "ACLog"),
        t(c4, "ACIm"),
        sc(c4, "ACLog", "x_cd_end_real_part"),
        sc(c4, "ACIm", "x_cd_end_real_part"),
        sc(w1, "ACIm", "rotation_end_rad"),
        sc(w1, "ACLog", "rotation_end_rad"),
        t(w2, "ACLog"),
        t(w2, "ACIm"),
    );
    let v = match (special, iso_disc, iso_ctrl, non_iso) {
        (true, true, true, true) => "reproduced",
        (false, false, _, _) => "not reproduced",
        _ => "partly",
    };
    let mut parts = Vec::new();
    if !iso_disc {
        parts.push("ACLog's discrepancy is not significantly smaller in the isotropic study");
    }
    if !iso_ctrl {
        parts.push("some isotropic control-signal metric differs (p <= 0.05): ACLog's outer-loop signal is the larger, since ACIm's rotational restoring moment is lambda sin(phi) against ACLog's lambda phi (5.6)-(5.7), smaller for the 0.3-2.6 rad initial rotations of these runs; in free motion with no wrench the outer loop does not see the robot, so this is the laws' own difference, which the thesis's measured signals (sensor noise included) did not show");
    }
    if !non_iso {
        parts.push("some non-isotropic metric differs (p <= 0.05): ACLog's discrepancy stays far below ACIm's, as ACIm's sine-shaped stiffness is nonlinear whatever K_phi and K_phi = diag(92, 92, 90) is only 2 % from isotropic; the thesis's equivalence is not a property of the two laws in noise-free simulation");
    }
    if !special {
        parts.push("a special case does not behave as the thesis reports");
    }
    let why = if parts.is_empty() {
        why
    } else {
        format!("{why}. Not as in the thesis: {}", parts.join("; "))
    };
    (v, why)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::setup::tests::lwr;

    #[test]
    fn desired_error_dynamics_solve_the_ode_from_rest() {
        // overdamped (E8's gains), critically damped, underdamped
        for (m, b, k) in [(1.5, 300.0, 80.0), (1.0, 2.0, 1.0), (1.0, 1.0, 10.0)] {
            let g = |t: f64| unit_response(m, b, k, t);
            assert!((g(0.0) - 1.0).abs() < 1e-12);
            let h = 1e-4;
            assert!((g(h) - 1.0).abs() < h * h * k / m, "g'(0) = 0");
            for t in [0.01, 0.3, 2.0, 7.0] {
                let (d1, d2) = (
                    (g(t + h) - g(t - h)) / (2.0 * h),
                    (g(t + h) - 2.0 * g(t) + g(t - h)) / (h * h),
                );
                let r = m * d2 + b * d1 + k * g(t);
                assert!(
                    r.abs() < 1e-4 * (b + k),
                    "residual {r} at t = {t} for {m} {b} {k}"
                );
            }
        }
        // the slow mode of 1.5 e'' + 300 e' + 80 e = 0: 5 % left after ~ 3.75 s ln 20
        assert!((unit_response(1.5, 300.0, 80.0, 11.24) - 0.05).abs() < 1e-3);
    }

    /// Special case 1 of 5.5.4.5 on the closed loop with the arm (coarser step, shorter run):
    /// ACIm stays at an error of pi, ACLog converges, and the arm follows x_c.
    #[test]
    fn on_the_arm_acim_is_trapped_at_pi_and_aclog_converges() {
        let chain = lwr();
        let q0 = INITIAL_CONFIGURATIONS[0];
        let run = |law, x_cd0, wrench| {
            simulate(&Setup {
                chain: &chain,
                q0: &q0,
                x_cd0,
                wrench,
                impedance: ISOTROPIC,
                law,
                seconds: 12.0,
                dt: 5e-3,
            })
            .unwrap()
        };
        let pi = rot_z_half(PI / 2.0);
        let im = run(AdmittanceKind::AcIm, pi, PureDualQuat::ZERO);
        let span = im.e.iter().fold(0.0_f64, |m, e| m.max((e - PI).abs()));
        assert!(span < 1e-9, "ACIm's error norm moved by {span}");
        assert!(
            im.max_joint_motion < 1e-9,
            "the arm moved: {}",
            im.max_joint_motion
        );
        let log = run(AdmittanceKind::AcLog, pi, PureDualQuat::ZERO);
        let end = *log.e.last().unwrap();
        // 1.5 e'' + 300 e' + 80 e = 0 leaves e^(-12 / 3.75) = 4 % after 12 s
        assert!(end < 0.06 * PI, "ACLog's error after 12 s: {end}");
        assert!(
            log.e.windows(2).all(|w| w[1] <= w[0] + 1e-12),
            "monotone decay"
        );
        assert!(
            log.metrics.disc_max < 0.01,
            "ACLog follows e_d: {}",
            log.metrics.disc_max
        );
        // the arm turned the tool and follows x_c
        assert!(log.max_joint_motion > 1.0);
        assert!(
            *log.tracking.last().unwrap() < 0.05,
            "tracking {:?}",
            log.tracking.last()
        );

        // near pi (case 2) ACIm is the slower one; under the constant wrench from pi its
        // rotation stays at pi while ACLog's returns
        let near = rot_z_half(PI / 2.0 - 0.002);
        let (t_log, t_im) = (
            run(AdmittanceKind::AcLog, near, PureDualQuat::ZERO).settling_time(0.05),
            run(AdmittanceKind::AcIm, near, PureDualQuat::ZERO).settling_time(0.05),
        );
        assert!(t_log.is_some() && t_im.is_none(), "{t_log:?} {t_im:?}");
        let w = PureDualQuat::new(Vec3::new(4.0, 0.8, 0.8), Vec3::zeros());
        let x_cd0 =
            UnitDualQuat::from_rotation_translation(&pi.rotation(), &Vec3::new(0.05, 0.01, 0.01));
        let im = run(AdmittanceKind::AcIm, x_cd0, w);
        let rot = *im.angle.last().unwrap();
        assert!(
            (rot - PI).abs() < 1e-6,
            "ACIm's rotation under the wrench: {rot}"
        );
        let log = run(AdmittanceKind::AcLog, x_cd0, w);
        assert!(*log.angle.last().unwrap() < 0.06 * PI);
    }
}
