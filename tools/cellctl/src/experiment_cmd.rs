//! `cellctl experiment ID... [--out DIR]`: reproduces rows of the thesis's results table
//! (`../shared/thesis/GUIDE.md`) in simulation, writing per experiment a CSV time series, PNG
//! plots and a `summary.json`, and printing progress to standard error.
//!
//! Implemented so far: E1 (zero-torque LBR4+ and its locked variants), E2 (AC and ACM
//! estimates), E3 (joint-space control
//! and its sensitivity to the motor inertias), E7 (unwinding), E9 (the
//! norms of K_Log and K_Im), E10 (BAZAR: the whole-body admittance and kinematic control), E11
//! (a carried 0.74 kg object, the whole loop: ACLog, the second-order kinematic controller, the
//! position-actuated LWR4+). The others come with issue 5.

use std::path::PathBuf;

use clap::Args;
use serde_json::Value;

use crate::CliError;

/// Arguments of `cellctl experiment`.
#[derive(Args)]
pub struct ExperimentArgs {
    /// Experiments to run: E1 ... E11, or `all`.
    #[arg(required = true, value_name = "ID")]
    ids: Vec<String>,
    /// Where to write the results (one folder per experiment).
    #[arg(long, default_value = "out/experiments", value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// The robot descriptions' folder.
    #[arg(long, default_value = "config/robots", value_name = "DIR")]
    pub(crate) robots: PathBuf,
    /// Also write a Markdown report (thesis vs measured, verdict, plots) to this file, with the
    /// plots linked relative to it (`--out docs/results --report docs/results.md`).
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
}

impl From<thesis::Error> for CliError {
    fn from(e: thesis::Error) -> Self {
        match e {
            thesis::Error::Input(m) => CliError::Input(m),
            thesis::Error::Output(m) => CliError::Output(m),
        }
    }
}

fn io(path: &std::path::Path, e: std::io::Error) -> CliError {
    CliError::Output(format!("{}: {e}", path.display()))
}

/// Runs `cellctl experiment`.
pub fn run(args: &ExperimentArgs) -> Result<(), CliError> {
    let mut ids: Vec<String> = Vec::new();
    for id in &args.ids {
        let id = id.to_ascii_uppercase();
        if id == "ALL" {
            ids.extend(thesis::IMPLEMENTED.iter().map(|s| s.to_string()));
        } else if thesis::IMPLEMENTED.contains(&id.as_str()) {
            ids.push(id);
        } else {
            return Err(CliError::Input(format!(
                "{id}: unknown experiment (E1 ... E11 or all)"
            )));
        }
    }
    let mut all = serde_json::Map::new();
    for id in ids {
        let dir = args.out.join(id.to_ascii_lowercase());
        std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        eprintln!("{id}: running ...");
        let t0 = std::time::Instant::now();
        let result = thesis::run(&id, &args.robots, &dir)?;
        let summary = dir.join("summary.json");
        std::fs::write(
            &summary,
            serde_json::to_string_pretty(&result).unwrap_or_default(),
        )
        .map_err(|e| io(&summary, e))?;
        eprintln!(
            "{id}: done in {:.1} s, written to {}",
            t0.elapsed().as_secs_f64(),
            dir.display()
        );
        all.insert(id, result);
    }
    if let Some(path) = &args.report {
        thesis::report(path, &args.out, &all)?;
        eprintln!("report written to {}", path.display());
    }
    crate::print_line(&Value::Object(all).to_string())
}
