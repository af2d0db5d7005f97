//! `cellctl admittance --scenario FILE.toml`: one admittance law on a free-flying body with a
//! perfect inner loop (`x_d = 1`, so `x_c = x_cd^*`), stepped at `dt` with the same step the
//! admittance process runs; prints one JSON object. The scenario format is in
//! `docs/controllers.md`.

use std::path::Path;

use clap::Args;
use control::admittance::free_body::{FreeBodyLaw, FreeBodyRun, FreeBodySample};
use control::admittance::{AcIm, AcImParams, AcLog, AcLogOnly, AcLogOnlyParams, AcLogParams};
use control::{Spd3, Spd6, SpdMatrix};
use dq::{DualQuat, PureDualQuat, UnitDualQuat, Vec6, Vec8};
use serde::Deserialize;
use serde_json::{Value, json};

use crate::CliError;

/// Arguments of `cellctl admittance`.
#[derive(Args)]
#[command(after_help = "Examples:\n  \
cellctl admittance --scenario config/scenarios/e7_rotation_switched.toml\n  \
cellctl admittance --replay push.mcap --out replay\n  \
cellctl admittance --replay push.mcap --stiffness-translation 400,400,400 --out stiff\n\n\
--replay runs a recording of `cellctl record` (topics reference, wrench, state, \
admittance/gains_in_force) through the same law: its compensated wrench and goal, from its \
first tracked x_c at rest, with its own gains (and their changes) or, with gain options, \
those. It prints (or writes into --out DIR as replay.json) the scenario's JSON with a `replay` \
object, and draws the recorded and the replayed x_c (DIR/replay.png, or FILE-replay.png \
beside the recording).\n\n\
Exit status: 0 ok, 1 output failed, 2 bad input.")]
pub struct AdmittanceArgs {
    /// The scenario (TOML), e.g. config/scenarios/e7_rotation_switched.toml.
    #[arg(long, value_name = "FILE", conflicts_with = "replay")]
    scenario: Option<String>,
    /// A recording of `cellctl record` to replay through the law.
    #[arg(long, value_name = "FILE.mcap")]
    replay: Option<std::path::PathBuf>,
    /// With --replay: other gains than the recording's (the keys not given stay as recorded).
    #[command(flatten)]
    gains: crate::attach::gains_cmd::GainFlags,
    /// With --replay: write replay.json and replay.png into this folder (made if missing).
    #[arg(long, value_name = "DIR")]
    out: Option<std::path::PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    law: String,
    switch: Option<bool>,
    dt: f64,
    duration: f64,
    #[serde(default)]
    sample_times: Vec<f64>,
    inertia: Vec<Vec<f64>>,
    damping: Vec<Vec<f64>>,
    stiffness_rotation: Option<Vec<Vec<f64>>>,
    stiffness_translation: Option<Vec<Vec<f64>>>,
    stiffness: Option<Vec<Vec<f64>>>,
    initial: Option<RawInitial>,
    wrench: Option<RawWrench>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    x_cd: Option<Vec<f64>>,
    zeta: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWrench {
    constant: Option<Vec<f64>>,
    csv: Option<String>,
}

/// A wrench profile: constant, or piecewise linear in time (held after the last row and before
/// the first).
enum Wrench {
    Constant(Vec6),
    Profile(Vec<(f64, Vec6)>),
}

impl Wrench {
    fn at(&self, t: f64) -> PureDualQuat {
        let v = match self {
            Wrench::Constant(w) => *w,
            Wrench::Profile(rows) => {
                let i = rows.partition_point(|(ti, _)| *ti <= t);
                if i == 0 {
                    rows[0].1
                } else if i == rows.len() {
                    rows[rows.len() - 1].1
                } else {
                    let (t0, w0) = rows[i - 1];
                    let (t1, w1) = rows[i];
                    let s = (t - t0) / (t1 - t0);
                    w0 + (w1 - w0) * s
                }
            }
        };
        PureDualQuat::from_vec6(&v)
    }
}

fn bad(key: &str, reason: impl std::fmt::Display) -> CliError {
    CliError::Input(format!("{key}: {reason}"))
}

fn spd<const N: usize>(key: &str, rows: Vec<Vec<f64>>) -> Result<SpdMatrix<N>, CliError> {
    SpdMatrix::<N>::try_from(rows).map_err(|e| bad(key, e))
}

fn required<T>(key: &str, law: &str, v: Option<T>) -> Result<T, CliError> {
    v.ok_or_else(|| bad(key, format!("missing (law \"{law}\" needs it)")))
}

fn forbidden<T>(key: &str, law: &str, v: &Option<T>) -> Result<(), CliError> {
    if v.is_some() {
        return Err(bad(key, format!("not a key of law \"{law}\"")));
    }
    Ok(())
}

fn finite(key: &str, v: &[f64]) -> Result<(), CliError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(bad(&format!("{key}[{i}]"), "is not a finite number"));
    }
    Ok(())
}

fn read_csv(path: &Path) -> Result<Vec<(f64, Vec6)>, CliError> {
    let key = "wrench.csv";
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(key, format!("cannot read {}: {e}", path.display())))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> = match lines.next() {
        Some((_, h)) => h.split(',').map(|s| s.trim().to_string()).collect(),
        None => return Err(bad(key, format!("{} is empty", path.display()))),
    };
    if header != ["t", "fx", "fy", "fz", "mx", "my", "mz"] {
        return Err(bad(
            key,
            format!("{}: the header must be t,fx,fy,fz,mx,my,mz", path.display()),
        ));
    }
    let mut rows: Vec<(f64, Vec6)> = Vec::new();
    for (n, line) in lines {
        let vals: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let vals = vals.map_err(|_| {
            bad(
                key,
                format!("{} line {}: not a number", path.display(), n + 1),
            )
        })?;
        if vals.len() != 7 || vals.iter().any(|v| !v.is_finite()) {
            return Err(bad(
                key,
                format!(
                    "{} line {}: expected 7 finite numbers",
                    path.display(),
                    n + 1
                ),
            ));
        }
        if let Some((t_prev, _)) = rows.last()
            && vals[0] <= *t_prev
        {
            return Err(bad(
                key,
                format!("{} line {}: times must increase", path.display(), n + 1),
            ));
        }
        rows.push((vals[0], Vec6::from_column_slice(&vals[1..])));
    }
    if rows.is_empty() {
        return Err(bad(key, format!("{} has no rows", path.display())));
    }
    Ok(rows)
}

/// Parses and validates a scenario: every error names its key.
fn load(path: &str) -> Result<(FreeBodyLaw, RawTimes, Wrench), CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{path}: cannot read: {e}")))?;
    let raw: RawScenario = toml::from_str(&text).map_err(|e| {
        CliError::Input(format!(
            "{path}: {}",
            e.to_string().trim_end().replace('\n', " | ")
        ))
    })?;
    let law = raw.law.as_str();
    if !(raw.dt.is_finite() && raw.dt > 0.0) {
        return Err(bad("dt", format!("{} must be a finite number > 0", raw.dt)));
    }
    if !(raw.duration.is_finite() && raw.duration > 0.0) {
        return Err(bad(
            "duration",
            format!("{} must be a finite number > 0", raw.duration),
        ));
    }
    let steps = raw.duration / raw.dt;
    if steps > 1e9 {
        return Err(bad(
            "duration",
            format!("{steps:.0} steps of dt is too many (at most 1e9)"),
        ));
    }
    finite("sample_times", &raw.sample_times)?;
    for (i, t) in raw.sample_times.iter().enumerate() {
        if *t < 0.0 || *t > raw.duration * (1.0 + 1e-12) {
            return Err(bad(
                &format!("sample_times[{i}]"),
                format!("{t} is outside [0, duration]"),
            ));
        }
        if i > 0 && *t < raw.sample_times[i - 1] {
            return Err(bad(
                &format!("sample_times[{i}]"),
                "the times must not decrease",
            ));
        }
    }
    let inertia: Spd6 = spd("inertia", raw.inertia)?;
    let damping: Spd6 = spd("damping", raw.damping)?;
    let mut fb = match law {
        "aclog_only" => {
            forbidden("switch", law, &raw.switch)?;
            forbidden("stiffness_rotation", law, &raw.stiffness_rotation)?;
            forbidden("stiffness_translation", law, &raw.stiffness_translation)?;
            let stiffness: Spd6 = spd("stiffness", required("stiffness", law, raw.stiffness)?)?;
            FreeBodyLaw::AcLogOnly(AcLogOnly::new(AcLogOnlyParams {
                inertia,
                damping,
                stiffness,
            }))
        }
        "aclog" | "acim" => {
            forbidden("stiffness", law, &raw.stiffness)?;
            let kr: Spd3 = spd(
                "stiffness_rotation",
                required("stiffness_rotation", law, raw.stiffness_rotation)?,
            )?;
            let kp: Spd3 = spd(
                "stiffness_translation",
                required("stiffness_translation", law, raw.stiffness_translation)?,
            )?;
            if law == "aclog" {
                FreeBodyLaw::AcLog(AcLog::new(AcLogParams {
                    inertia,
                    damping,
                    stiffness_rotation: kr,
                    stiffness_translation: kp,
                    unwinding_switch: raw.switch.unwrap_or(true),
                }))
            } else {
                forbidden("switch", law, &raw.switch)?;
                FreeBodyLaw::AcIm(AcIm::new(AcImParams {
                    inertia,
                    damping,
                    stiffness_rotation: kr,
                    stiffness_translation: kp,
                }))
            }
        }
        other => {
            return Err(bad(
                "law",
                format!("unknown law \"{other}\" (expected \"aclog_only\", \"aclog\" or \"acim\")"),
            ));
        }
    };
    let (x_cd, zeta) = match raw.initial {
        None => (UnitDualQuat::IDENTITY, Vec6::zeros()),
        Some(init) => {
            let x = match init.x_cd {
                None => UnitDualQuat::IDENTITY,
                Some(v) => {
                    if v.len() != 8 {
                        return Err(bad(
                            "initial.x_cd",
                            format!("has {} entries, expected 8", v.len()),
                        ));
                    }
                    finite("initial.x_cd", &v)?;
                    let dq = DualQuat::from_vec8(&Vec8::from_column_slice(&v));
                    // within 1e-6 of unit: accepted and normalized exactly
                    UnitDualQuat::try_new(dq, 1e-6)
                        .and_then(|_| UnitDualQuat::new_normalize(dq))
                        .map_err(|e| {
                            bad("initial.x_cd", format!("not a unit dual quaternion: {e}"))
                        })?
                }
            };
            let z = match init.zeta {
                None => Vec6::zeros(),
                Some(v) => {
                    if v.len() != 6 {
                        return Err(bad(
                            "initial.zeta",
                            format!("has {} entries, expected 6", v.len()),
                        ));
                    }
                    finite("initial.zeta", &v)?;
                    Vec6::from_column_slice(&v)
                }
            };
            (x, z)
        }
    };
    fb.reset(x_cd, zeta);
    let wrench = match raw.wrench {
        None => Wrench::Constant(Vec6::zeros()),
        Some(RawWrench {
            constant: Some(_),
            csv: Some(_),
        }) => return Err(bad("wrench", "give `constant` or `csv`, not both")),
        Some(RawWrench {
            constant: Some(v),
            csv: None,
        }) => {
            if v.len() != 6 {
                return Err(bad(
                    "wrench.constant",
                    format!("has {} entries, expected 6", v.len()),
                ));
            }
            finite("wrench.constant", &v)?;
            Wrench::Constant(Vec6::from_column_slice(&v))
        }
        Some(RawWrench {
            constant: None,
            csv: Some(file),
        }) => {
            let base = Path::new(path).parent().unwrap_or(Path::new("."));
            Wrench::Profile(read_csv(&base.join(file))?)
        }
        Some(RawWrench {
            constant: None,
            csv: None,
        }) => Wrench::Constant(Vec6::zeros()),
    };
    Ok((
        fb,
        RawTimes {
            law: law.to_string(),
            dt: raw.dt,
            duration: raw.duration,
            sample_times: raw.sample_times,
        },
        wrench,
    ))
}

struct RawTimes {
    law: String,
    dt: f64,
    duration: f64,
    sample_times: Vec<f64>,
}

fn sample_json(s: &FreeBodySample) -> Value {
    json!({
        "t": s.t,
        "x_cd": s.x_cd.vec8().as_slice(),
        "zeta": s.zeta.as_slice(),
        "error_norm": s.error_norm,
        "energy": s.energy,
    })
}

fn output(times: &RawTimes, run: &FreeBodyRun) -> Value {
    json!({
        "law": times.law,
        "samples": run.samples.iter().map(sample_json).collect::<Vec<_>>(),
        "final": sample_json(&run.last),
        "rotation_travelled": run.rotation_travelled,
    })
}

/// `cellctl admittance --replay`.
fn run_replay(args: &AdmittanceArgs, file: &Path) -> Result<(), CliError> {
    use crate::attach::gains_cmd::GainChanges;
    let changes = GainChanges::parse(&args.gains)?;
    let run = crate::replay::recorded_run(file)?;
    let law = if changes.is_empty() {
        None
    } else {
        Some(changes.apply(&run.law)?)
    };
    let r = crate::replay::replay(&run, law.as_ref())?;
    let v = crate::replay::replay_json(&run, &r, file);
    let stem = file.file_stem().map_or_else(
        || "replay".to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    let title = format!("x_c recorded ({stem}) and replayed");
    match &args.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::Output(format!("cannot make the folder {}: {e}", dir.display()))
            })?;
            let json_path = dir.join("replay.json");
            std::fs::write(&json_path, v.to_string()).map_err(|e| {
                CliError::Output(format!("cannot write {}: {e}", json_path.display()))
            })?;
            let png = dir.join("replay.png");
            crate::replay::replay_plot(&r, &png, &title)?;
            crate::print_line(&format!(
                "replayed {} cycles of {}: x_c within {:.3e} m and {:.3e} rad of the recorded; \
                 wrote {} and {}",
                r.cycles.len(),
                file.display(),
                r.max_translation_difference,
                r.max_rotation_difference,
                json_path.display(),
                png.display()
            ))
        }
        None => {
            let png = file.with_file_name(format!("{stem}-replay.png"));
            crate::replay::replay_plot(&r, &png, &title)?;
            crate::print_line(&v.to_string())
        }
    }
}

/// Runs `cellctl admittance`.
pub fn run(args: &AdmittanceArgs) -> Result<(), CliError> {
    if let Some(file) = &args.replay {
        return run_replay(args, file);
    }
    let Some(scenario) = &args.scenario else {
        return Err(CliError::Input(
            "give --scenario FILE.toml (a free-body run) or --replay FILE.mcap (a recording)"
                .into(),
        ));
    };
    if !crate::attach::gains_cmd::GainChanges::parse(&args.gains)?.is_empty() || args.out.is_some()
    {
        return Err(CliError::Input(
            "the gain options and --out are --replay's; a scenario writes its gains itself".into(),
        ));
    }
    let (mut law, times, wrench) = load(scenario)?;
    let run = law
        .run(times.dt, times.duration, &times.sample_times, |t| {
            wrench.at(t)
        })
        .map_err(|(t, e)| CliError::Input(format!("at t = {t} s: {e}")))?;
    crate::print_line(&output(&times, &run).to_string())
}
