//! E4 (5.3): IDFL (4.57), PID with gravity compensation (4.41) and ACD (4.46), (4.52)-(4.56) in
//! joint space on the torque-controlled LWR4+, over the 30 runs of the thesis, with the
//! statistics of 5.3.1-5.3.5 (Kruskal-Wallis, then pairwise Wilcoxon rank-sum tests).
//!
//! The plant stands in for the real arm of 5.3: the LWR4+ with its reflected motor inertias
//! `Mm` (3.53), which none of the three controllers' models contains (the thesis's model,
//! Appendix B, has none either), driven through joint-impedance mode with zero stiffness, so
//! that what reaches the joints is `g(q) + tau_FRI`, `tau_FRI = u - g(q)`: the controller's
//! torque, clamped to each joint's torque limit. The controllers see only the measured angles,
//! filtered by the first-order low-pass of 5.3 (`alpha_filter = 0.3`) with the velocity by
//! backward difference, at T = 2 ms; the plant is integrated at 0.5 ms under a zero-order hold.

use std::fmt::Write as _;
use std::path::Path;

use control::dynamic::{
    Adaptive, AdaptiveKind, AdaptiveParams, Idfl, JointGains, JointReference, PidGravity,
};
use dq::PureDualQuat;
use model::dynamics::mass_matrix_condition_number;
use model::{ChainData, MotorInertia, SerialChain};
use serde_json::{Value, json};

use crate::ExperimentError;
use crate::registry::Context;
use crate::setup::{
    Curves, FilteredTorquePlant, INITIAL_ESTIMATES, Run, acd_conditioning, as_series,
    draws_summary, load_chain, median, thirty_runs, torque_beyond_gravity,
    with_motor_inertia_scaled, write,
};
use plot::{box_plot, line_plot};

/// The control period of 5.3 (s).
const T: f64 = 2e-3;
/// Plant steps per control period.
const SUBSTEPS: usize = 4;
/// The duration of a run (s): the thesis's `t_end = 14 s`.
const DURATION: f64 = 14.0;
/// The steady state is the mean error norm over the last this many seconds.
const STEADY: f64 = 2.0;
/// `K_P`, `K_D`, `K_I` of 5.3, for all three controllers.
const KP: f64 = 100.0;
const KD: f64 = 20.0;
const KI: f64 = 50.0;

/// The three controllers, in the thesis's order.
pub(crate) const LAWS: [&str; 3] = ["IDFL", "PID", "ACD"];

/// The metrics of one run (5.3.2-5.3.4), `NaN` where the run diverged.
#[derive(Clone, Copy, Debug)]
struct Metrics {
    /// Mean `|q_e|` over the last [`STEADY`] seconds (rad).
    steady_state_error: f64,
    /// `sqrt(int |u|^2 dt)` (N m s^1/2).
    effort: f64,
    /// `max |u|` (N m).
    max_u: f64,
    /// `mean |u|` (N m).
    mean_u: f64,
    /// `sqrt(int |e - q_e|^2 dt)`, `e` the designed error dynamics.
    discrepancy_integral: f64,
    /// `max |e - q_e|` (rad).
    discrepancy_max: f64,
    /// `mean |e - q_e|` (rad).
    discrepancy_mean: f64,
    /// ACD: steps at which `cond(M + D) >= cond(M)` (0 for the others).
    cond_violations: usize,
    /// Steps at which a joint torque was clamped to its limit.
    saturated_steps: usize,
}

/// The metric names, as in the summary and the CSV.
const METRICS: [&str; 7] = [
    "steady_state_error_rad",
    "control_effort",
    "max_control_signal_nm",
    "mean_control_signal_nm",
    "discrepancy_integral",
    "discrepancy_max_rad",
    "discrepancy_mean_rad",
];

impl Metrics {
    fn values(&self) -> [f64; 7] {
        [
            self.steady_state_error,
            self.effort,
            self.max_u,
            self.mean_u,
            self.discrepancy_integral,
            self.discrepancy_max,
            self.discrepancy_mean,
        ]
    }

    fn diverged() -> Metrics {
        Metrics {
            steady_state_error: f64::NAN,
            effort: f64::NAN,
            max_u: f64::NAN,
            mean_u: f64::NAN,
            discrepancy_integral: f64::NAN,
            discrepancy_max: f64::NAN,
            discrepancy_mean: f64::NAN,
            cond_violations: 0,
            saturated_steps: 0,
        }
    }
}

/// One of the three controllers compared.
///
/// Not [`control::motion::MotionController`]: these are joint-space laws (IDFL (4.38), PID with
/// gravity compensation (4.41), ACD (4.46), (4.52)-(4.56)) tracking a [`JointReference`], which
/// the cell's motion set does not hold (its laws track a pose trajectory in task space: the
/// second-order kinematic controller, TPID, TIDFL, TAC); and the study reads ACD's estimates and
/// the singular values of `M` for the check of Theorem 4.3.
enum Law {
    Idfl(Idfl),
    Pid(PidGravity),
    Acd(Box<Adaptive>),
}

impl Law {
    fn new(name: &str, model: &SerialChain) -> Result<Law, ExperimentError> {
        let n = model.dof();
        let gains = JointGains::uniform(n, KP, KD, KI, 1.0);
        Ok(match name {
            "IDFL" => Law::Idfl(Idfl::new(gains, model).map_err(ExperimentError::unsuitable)?),
            "PID" => Law::Pid(PidGravity::new(gains, model).map_err(ExperimentError::unsuitable)?),
            _ => Law::Acd(Box::new(
                Adaptive::new(
                    AdaptiveParams {
                        gains,
                        alpha: 0.5,
                        rates: vec![0.1; n],
                        initial: INITIAL_ESTIMATES.to_vec(),
                        kind: AdaptiveKind::Acd {
                            return_rate: vec![1.0; n],
                        },
                    },
                    model,
                )
                .map_err(ExperimentError::unsuitable)?,
            )),
        })
    }

    fn step(
        &mut self,
        model: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &JointReference,
    ) -> Option<&[f64]> {
        match self {
            Law::Idfl(c) => c.step(model, q, qd, reference, T).ok(),
            Law::Pid(c) => c.step(model, q, qd, reference, T).ok(),
            Law::Acd(c) => c.step(model, q, qd, reference, T).ok(),
        }
    }
}

/// The designed error dynamics `e''' + K_D e'' + K_P e' + K_I e = 0` written on `(int e, e, e')`
/// (footnote 5 of 5.3.4), one RK4 step of `dt` per joint.
fn designed_error_step(state: &mut [[f64; 3]], dt: f64) {
    let f = |s: [f64; 3]| [s[1], s[2], -KD * s[2] - KP * s[1] - KI * s[0]];
    for s in state.iter_mut() {
        let add =
            |a: [f64; 3], b: [f64; 3], h: f64| [a[0] + h * b[0], a[1] + h * b[1], a[2] + h * b[2]];
        let k1 = f(*s);
        let k2 = f(add(*s, k1, dt / 2.0));
        let k3 = f(add(*s, k2, dt / 2.0));
        let k4 = f(add(*s, k3, dt));
        for i in 0..3 {
            s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// What one run leaves behind besides its metrics, for the plots of one execution.
#[derive(Default)]
struct Trace {
    /// `(t, |q_e|)`.
    error: Vec<(f64, f64)>,
    /// `(t, cond M(q))` along the run's own trajectory.
    cond_m: Vec<(f64, f64)>,
    /// ACD: `(t, cond(M + D))`.
    cond_md: Vec<(f64, f64)>,
}

/// Runs one controller on one run; `trace` collects every 10th step when given.
fn run_one(
    model: &SerialChain,
    plant: &SerialChain,
    law_name: &str,
    run: &Run,
    duration: f64,
    mut trace: Option<&mut Trace>,
) -> Result<Metrics, ExperimentError> {
    let n = model.dof();
    let mut law = Law::new(law_name, model)?;
    let mut arm = FilteredTorquePlant::new(plant, &run.q0, T, SUBSTEPS)?;
    let zeros = vec![0.0; n];
    let reference = JointReference {
        q: &run.goal,
        qd: &zeros,
        qdd: &zeros,
    };
    let mut data = ChainData::new(model);
    let mut designed: Vec<[f64; 3]> = (0..n)
        .map(|i| [0.0, run.goal[i] - run.q0[i], 0.0])
        .collect();
    let steps = (duration / T).round() as usize;
    let steady_from = steps - (STEADY / T).round() as usize;
    let (mut u2, mut u_max, mut u_sum) = (0.0, 0.0_f64, 0.0);
    let (mut d2, mut d_max, mut d_sum) = (0.0, 0.0_f64, 0.0);
    let (mut steady, mut violations, mut saturated) = (0.0, 0, 0);
    let mut tau = vec![0.0; n];
    for k in 0..steps {
        let t = k as f64 * T;
        // the measured error and the designed one at t
        let q = arm.q().to_vec();
        let err: f64 = (0..n)
            .map(|i| (run.goal[i] - q[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let dis: f64 = (0..n)
            .map(|i| (designed[i][1] - (run.goal[i] - q[i])).powi(2))
            .sum::<f64>()
            .sqrt();
        d2 += dis * dis * T;
        d_max = d_max.max(dis);
        d_sum += dis;
        if k >= steady_from {
            steady += err;
        }
        designed_error_step(&mut designed, T);
        // the controller on the filtered measurement
        let (q_hat, qd_hat) = arm.filtered();
        let Some(out) = law.step(model, &q_hat, &qd_hat, &reference) else {
            return Ok(Metrics::diverged());
        };
        tau.copy_from_slice(out);
        let u = torque_beyond_gravity(model, &mut data, &q_hat, &tau)?;
        u2 += u * u * T;
        u_max = u_max.max(u);
        u_sum += u;
        saturated += usize::from(arm.clamp(&mut tau));
        // Theorem 4.3: cond(M + D) < cond(M)
        let mut cond_md = f64::NAN;
        if let Law::Acd(c) = &law {
            let (cond_m, cond_m_plus_d) = acd_conditioning(c);
            cond_md = cond_m_plus_d;
            if cond_md >= cond_m {
                violations += 1;
            }
        }
        if let Some(tr) = trace.as_deref_mut()
            && k % 10 == 0
        {
            tr.error.push((t, err));
            let c = mass_matrix_condition_number(model, &mut data, &q, MotorInertia::Exclude)
                .map_err(ExperimentError::unsuitable)?;
            tr.cond_m.push((t, c));
            if cond_md.is_finite() {
                tr.cond_md.push((t, cond_md));
            }
        }
        if !arm.hold(&tau, |_| Ok(PureDualQuat::ZERO))? {
            return Ok(Metrics::diverged());
        }
    }
    Ok(Metrics {
        steady_state_error: steady / (steps - steady_from) as f64,
        effort: u2.sqrt(),
        max_u: u_max,
        mean_u: u_sum / steps as f64,
        discrepancy_integral: d2.sqrt(),
        discrepancy_max: d_max,
        discrepancy_mean: d_sum / steps as f64,
        cond_violations: violations,
        saturated_steps: saturated,
    })
}

/// The 30-run study with the plant's `Mm` scaled by `scale`: the metrics of every run, per law;
/// every 10 runs a line to `progress`.
fn study(
    model: &SerialChain,
    runs: &[Run],
    scale: f64,
    mut trace: Option<&mut [Trace; 3]>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<[Vec<Metrics>; 3], ExperimentError> {
    let plant = with_motor_inertia_scaled(model, scale)?;
    let mut out: [Vec<Metrics>; 3] = Default::default();
    for (r, run) in runs.iter().enumerate() {
        for (l, law) in LAWS.iter().enumerate() {
            let tr = if r == 0 {
                trace.as_deref_mut().map(|t| &mut t[l])
            } else {
                None
            };
            out[l].push(run_one(model, &plant, law, run, DURATION, tr)?);
        }
        if (r + 1) % 10 == 0 {
            progress(&format!(
                "E4: Mm x{scale}: {} of {} runs",
                r + 1,
                runs.len()
            ));
        }
    }
    Ok(out)
}

/// Kruskal-Wallis and Holm-corrected pairwise Wilcoxon tests of one metric (5.3.1).
fn tests(groups: &[Vec<f64>; 3]) -> Value {
    let refs: Vec<&[f64]> = groups.iter().map(Vec::as_slice).collect();
    let kw = stats::kruskal_wallis(&refs).map(|r| r.p_value).ok();
    let pairs = stats::pairwise_wilcoxon(&refs, stats::Correction::Holm).ok();
    let pair = |i: usize, j: usize| {
        pairs
            .as_ref()
            .and_then(|p| p.iter().find(|t| t.0 == i && t.1 == j).map(|t| t.2))
    };
    json!({
        "kruskal_wallis_p": kw,
        "wilcoxon_holm_p": {
            "IDFL-PID": pair(0, 1),
            "IDFL-ACD": pair(0, 2),
            "PID-ACD": pair(1, 2),
        },
        "median": {
            "IDFL": median(&groups[0]),
            "PID": median(&groups[1]),
            "ACD": median(&groups[2]),
        },
    })
}

/// The summary of one study: per metric the tests, plus divergences and the ACD check.
fn summarize(metrics: &[Vec<Metrics>; 3]) -> Value {
    let mut per_metric = serde_json::Map::new();
    for (k, name) in METRICS.iter().enumerate() {
        let groups: [Vec<f64>; 3] =
            std::array::from_fn(|l| metrics[l].iter().map(|m| m.values()[k]).collect());
        per_metric.insert((*name).to_string(), tests(&groups));
    }
    let diverged: Vec<usize> = metrics
        .iter()
        .map(|m| m.iter().filter(|x| x.effort.is_nan()).count())
        .collect();
    json!({
        "metrics": per_metric,
        "diverged_runs": { "IDFL": diverged[0], "PID": diverged[1], "ACD": diverged[2] },
        "acd_steps_with_cond_m_plus_d_not_below_cond_m":
            metrics[2].iter().map(|m| m.cond_violations).sum::<usize>(),
        "runs_with_torque_saturation": {
            "IDFL": metrics[0].iter().filter(|m| m.saturated_steps > 0).count(),
            "PID": metrics[1].iter().filter(|m| m.saturated_steps > 0).count(),
            "ACD": metrics[2].iter().filter(|m| m.saturated_steps > 0).count(),
        },
    })
}

/// The motor-inertia scales of the sensitivity study (the nominal study is scale 1).
const MM_SCALES: [f64; 3] = [0.5, 2.0, 4.0];

/// Runs E4.
pub(crate) fn run(ctx: &Context, dir: &Path) -> Result<Value, ExperimentError> {
    let model = load_chain(ctx.robots, "lwr4plus.toml")?;
    let runs = thirty_runs(&model)?;
    let mut traces: [Trace; 3] = Default::default();
    let nominal = study(&model, &runs, 1.0, Some(&mut traces), ctx.progress)?;

    // the metrics of every run
    let mut csv = String::from("run,start,law");
    for m in METRICS {
        let _ = write!(csv, ",{m}");
    }
    csv.push_str(",acd_cond_violations,saturated_steps\n");
    for (l, law) in LAWS.iter().enumerate() {
        for (r, m) in nominal[l].iter().enumerate() {
            let _ = write!(csv, "{r},{},{law}", runs[r].start_index);
            for v in m.values() {
                let _ = write!(csv, ",{v}");
            }
            let _ = writeln!(csv, ",{},{}", m.cond_violations, m.saturated_steps);
        }
    }
    write(&dir.join("e4_runs.csv"), &csv)?;

    // one execution (Fig. 5.12a, 5.15)
    let mut csv =
        String::from("t,error_idfl,error_pid,error_acd,cond_m_idfl,cond_m_acd,cond_m_plus_d_acd\n");
    for (k, &(t, e0)) in traces[0].error.iter().enumerate() {
        let get = |v: &Vec<(f64, f64)>| v.get(k).map_or(f64::NAN, |p| p.1);
        let _ = writeln!(
            csv,
            "{t},{e0},{},{},{},{},{}",
            get(&traces[1].error),
            get(&traces[2].error),
            get(&traces[0].cond_m),
            get(&traces[2].cond_m),
            get(&traces[2].cond_md)
        );
    }
    write(&dir.join("e4_run0.csv"), &csv)?;
    let curves: Curves = LAWS
        .iter()
        .zip(&traces)
        .map(|(l, t)| ((*l).to_string(), t.error.clone()))
        .collect();
    line_plot(
        &dir.join("e4_error_norm.png"),
        "E4: joint error norm, one execution (Fig. 5.12a)",
        "time (s)",
        "|q_d - q| (rad)",
        &as_series(&curves),
        true,
    )?;
    let curves: Curves = vec![
        (
            "cond M, IDFL's trajectory".to_string(),
            traces[0].cond_m.clone(),
        ),
        (
            "cond M, ACD's trajectory".to_string(),
            traces[2].cond_m.clone(),
        ),
        ("cond(M + D), ACD".to_string(), traces[2].cond_md.clone()),
    ];
    line_plot(
        &dir.join("e4_conditioning.png"),
        "E4: conditioning of the JSIM, one execution (Fig. 5.15)",
        "time (s)",
        "condition number (-)",
        &as_series(&curves),
        true,
    )?;
    let boxes = |k: usize| -> Vec<(String, Vec<f64>)> {
        LAWS.iter()
            .enumerate()
            .map(|(l, name)| {
                (
                    (*name).to_string(),
                    nominal[l]
                        .iter()
                        .map(|m| m.values()[k])
                        .filter(|v| v.is_finite())
                        .collect(),
                )
            })
            .collect()
    };
    box_plot(
        &dir.join("e4_box_steady_state_error.png"),
        "E4: steady-state error norm, 30 runs (Fig. 5.12b)",
        "mean |q_d - q| over the last 2 s (rad)",
        &boxes(0),
        true,
    )?;
    box_plot(
        &dir.join("e4_box_control_effort.png"),
        "E4: control effort, 30 runs (Fig. 5.13a)",
        "sqrt(int |u|^2 dt) (N m s^0.5)",
        &boxes(1),
        false,
    )?;
    box_plot(
        &dir.join("e4_box_discrepancy.png"),
        "E4: designed against measured error dynamics, 30 runs (Fig. 5.14a)",
        "sqrt(int |e - q_e|^2 dt) (rad s^0.5)",
        &boxes(4),
        true,
    )?;

    // sensitivity to the assumed motor inertias
    let mut sensitivity = serde_json::Map::new();
    sensitivity.insert("1".to_string(), summarize(&nominal));
    for s in MM_SCALES {
        let m = study(&model, &runs, s, None, ctx.progress)?;
        sensitivity.insert(format!("{s}"), summarize(&m));
    }
    Ok(json!({
        "thesis": "Kruskal-Wallis then pairwise Wilcoxon: IDFL differs (steady-state error p = 4.5e-11 against PID and ACD), PID ~ ACD (p = 0.70); cond(M + D) < cond(M) at every step of every run",
        "measured": {
            "runs": runs.len(),
            "goals": draws_summary(&runs),
            "nominal": summarize(&nominal),
            "motor_inertia_sensitivity": Value::Object(sensitivity),
        },
        "note": "the plant is the LWR4+ with the assumed reflected motor inertias Mm (docs/models.md) and viscous joint friction (PLANT_FRICTION, crates/thesis/src/setup.rs), which no controller's model has; its three initial configurations are this project's (INITIAL_CONFIGURATIONS, the same file), the thesis shows them only as pictures; the Wilcoxon p-values are Holm-corrected, as R's pairwise.wilcox.test does by default",
    }))
}

/// The verdict on E4: the row of the results table (IDFL differs, PID ~ ACD, cond(M + D) <
/// cond(M) at every step), with the control-signal findings of 5.3.3 reported beside it.
pub(crate) fn verdict(r: &Value) -> (&'static str, String) {
    let m = &r["measured"]["nominal"];
    let p = |metric: &str, pair: &str| {
        m["metrics"][metric]["wilcoxon_holm_p"][pair]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    let kw = |metric: &str| {
        m["metrics"][metric]["kruskal_wallis_p"]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    let med = |metric: &str, law: &str| {
        m["metrics"][metric]["median"][law]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    let violations = m["acd_steps_with_cond_m_plus_d_not_below_cond_m"]
        .as_u64()
        .unwrap_or(u64::MAX);
    let diverged: u64 = LAWS
        .iter()
        .map(|l| m["diverged_runs"][l].as_u64().unwrap_or(1))
        .sum();
    let differs = |metric: &str| {
        p(metric, "IDFL-PID") < 0.01
            && p(metric, "IDFL-ACD") < 0.01
            && p(metric, "PID-ACD") > 0.01
            && med(metric, "IDFL") > med(metric, "PID")
    };
    let sse = "steady_state_error_rad";
    let dis = "discrepancy_integral";
    let why = format!(
        "steady-state error medians IDFL {:.2e}, PID {:.2e}, ACD {:.2e} rad (Kruskal-Wallis p = {:.2e}; Wilcoxon, Holm: IDFL-PID {:.2e}, IDFL-ACD {:.2e}, PID-ACD {:.2}); the error-dynamics discrepancy likewise (IDFL-PID p = {:.2e}, PID-ACD p = {:.2}); {} steps of the 30 ACD runs with cond(M + D) >= cond(M); {} diverged runs. Unlike the thesis (IDFL's effort and peak signal larger, p = 3.9e-3 and 2.4e-4), the control signals do not differ here (Kruskal-Wallis p = {:.2} effort, {:.2} peak, {:.2} mean): the peak is the first step's K_P q_e, the same for all three, and IDFL's attenuated wrist torques have only viscous friction to overcome here, no stiction, so they take longer but cost no more",
        med(sse, "IDFL"),
        med(sse, "PID"),
        med(sse, "ACD"),
        kw(sse),
        p(sse, "IDFL-PID"),
        p(sse, "IDFL-ACD"),
        p(sse, "PID-ACD"),
        p(dis, "IDFL-PID"),
        p(dis, "PID-ACD"),
        violations,
        diverged,
        kw("control_effort"),
        kw("max_control_signal_nm"),
        kw("mean_control_signal_nm"),
    );
    // the sensitivity to the assumed motor inertias
    let mut sens = String::new();
    if let Some(map) = r["measured"]["motor_inertia_sensitivity"].as_object() {
        let mut scales: Vec<(&String, &Value)> = map.iter().collect();
        scales.sort_by(|a, b| {
            let f = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
            f(a.0).total_cmp(&f(b.0))
        });
        for (scale, s) in scales {
            let m = &s["metrics"][sse];
            let _ = write!(
                sens,
                "{}x Mm: IDFL {:.1e}, PID {:.1e}, ACD {:.1e} rad (IDFL-PID p = {:.1e}, PID-ACD p = {:.2}, {} diverged, {} cond steps); ",
                scale,
                m["median"]["IDFL"].as_f64().unwrap_or(f64::NAN),
                m["median"]["PID"].as_f64().unwrap_or(f64::NAN),
                m["median"]["ACD"].as_f64().unwrap_or(f64::NAN),
                m["wilcoxon_holm_p"]["IDFL-PID"]
                    .as_f64()
                    .unwrap_or(f64::NAN),
                m["wilcoxon_holm_p"]["PID-ACD"].as_f64().unwrap_or(f64::NAN),
                LAWS.iter()
                    .map(|l| s["diverged_runs"][l].as_u64().unwrap_or(0))
                    .sum::<u64>(),
                s["acd_steps_with_cond_m_plus_d_not_below_cond_m"]
                    .as_u64()
                    .unwrap_or(0),
            );
        }
    }
    let why = format!(
        "{why}. Sensitivity to the assumed motor inertias (steady-state error medians): {}",
        sens.trim_end_matches("; ")
    );
    let v = if differs(sse) && differs(dis) && violations == 0 && diverged == 0 {
        "reproduced"
    } else if violations == 0 && (differs(sse) || differs(dis)) {
        "partly"
    } else {
        "not reproduced"
    };
    (v, why)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::setup::tests::lwr;

    /// The headline of E4 on one of its runs, shortened to 8 s: with the motor inertias in the
    /// plant and not in the model, IDFL's wrist is left far behind PID and ACD, which agree;
    /// and ACD's cond(M + D) stays below cond(M) at every step.
    #[test]
    fn idfl_lags_pid_and_acd_agree_and_acd_conditions_better_at_every_step() {
        let model = lwr();
        let plant = with_motor_inertia_scaled(&model, 1.0).unwrap();
        let q0 = crate::setup::INITIAL_CONFIGURATIONS[1];
        let offset = [0.3, -0.2, 0.2, 0.3, -0.3, 0.4, 0.5];
        let run = &Run {
            start_index: 1,
            q0: q0.to_vec(),
            goal: q0.iter().zip(offset).map(|(q, o)| q + o).collect(),
            redrawn: 0,
        };
        let m: Vec<Metrics> = LAWS
            .iter()
            .map(|law| run_one(&model, &plant, law, run, 8.0, None).unwrap())
            .collect();
        let (idfl, pid, acd) = (m[0], m[1], m[2]);
        assert!(
            idfl.steady_state_error > 3.0 * pid.steady_state_error,
            "{idfl:?} {pid:?}"
        );
        assert!(
            idfl.discrepancy_integral > 5.0 * pid.discrepancy_integral,
            "{idfl:?} {pid:?}"
        );
        let rel = (acd.steady_state_error - pid.steady_state_error).abs() / pid.steady_state_error;
        assert!(rel < 0.5, "PID {pid:?} ACD {acd:?}");
        assert_eq!(acd.cond_violations, 0);
    }

    /// The designed error dynamics, integrated at the control step, agrees with a fine-step
    /// integration (so the discrepancy metric measures the arm, not the integrator) and decays.
    #[test]
    fn designed_error_dynamics_converges_with_the_step() {
        let run = |dt: f64| {
            let mut s = vec![[0.0, 1.0, 0.0]];
            for _ in 0..(2.0 / dt).round() as usize {
                designed_error_step(&mut s, dt);
            }
            s[0][1]
        };
        let (coarse, fine) = (run(2e-3), run(1e-5));
        assert!((coarse - fine).abs() < 1e-9, "{coarse} {fine}");
        assert!(fine.abs() < 0.2, "{fine}");
    }
}
