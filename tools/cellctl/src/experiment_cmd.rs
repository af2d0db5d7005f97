//! `cellctl experiment ID... [--out DIR] [--robots DIR] [--report FILE]`: reproduces rows of the thesis's results table
//! (`../shared/thesis/GUIDE.md`) in simulation, writing per experiment a CSV time series, PNG
//! plots and a `summary.json`, and printing progress to standard error.
//!
//! All eleven rows are implemented, in the `thesis` crate (`crates/thesis`, one module per
//! experiment, `thesis::EXPERIMENTS` the table this command selects from); `docs/results.md` is
//! their report:
//! E1 (the zero-torque LBR4+ and its locked 5- and 3-link variants), E2 (AC's and ACM's
//! motor-inertia estimates), E3 (joint-space IDFL, PID and ACM on the LBR4+, and their
//! sensitivity to the motor inertias), E4 (joint-space IDFL, PID and ACD on the torque-controlled
//! LWR4+, 30 runs), E5 (the task-space TIDFL, TPID and TAC under ACLogOnly: a 0.44 kg object and
//! 30 runs), E6 (ACLogOnly against ACLog with TAC inside, 30 runs), E7 (ACLog with and without the unwinding switch), E8 (ACLog
//! against ACIm with the second-order kinematic inner loop: 30 runs isotropic and not, the
//! special cases near pi and -1, a constant wrench), E9 (the norms of K_Log and K_Im), E10
//! (BAZAR: the whole-body admittance and kinematic control), E11 (a carried 0.74 kg object, the
//! whole loop: ACLog, the second-order kinematic controller, the position-actuated LWR4+).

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

impl From<thesis::ExperimentError> for CliError {
    fn from(e: thesis::ExperimentError) -> Self {
        use thesis::ExperimentError as E;
        match e {
            E::Write { .. } | E::Read { .. } | E::Plot(_) => CliError::Output(e.to_string()),
            E::UnknownExperiment { .. }
            | E::RobotDescription(_)
            | E::WrongRobotKind { .. }
            | E::UnsuitableRobot(_)
            | E::StepFailed { .. }
            | E::InadmissibleStart { .. }
            | E::NoAdmissibleGoals { .. }
            | E::WorkerPanicked { .. } => CliError::Input(e.to_string()),
        }
    }
}

/// Runs `cellctl experiment`: the experiments named, in their order, each into its folder under
/// `--out`, progress on standard error; then the report if asked, and every summary on standard
/// output as one JSON object.
pub fn run(args: &ExperimentArgs) -> Result<(), CliError> {
    let experiments = thesis::select(&args.ids)?;
    let progress = |line: &str| eprintln!("{line}");
    let ctx = thesis::Context {
        robots: &args.robots,
        progress: &progress,
    };
    let mut all = serde_json::Map::new();
    for experiment in experiments {
        let t0 = std::time::Instant::now();
        let result = experiment.execute(&ctx, &args.out)?;
        eprintln!(
            "{}: done in {:.1} s, written to {}",
            experiment.id,
            t0.elapsed().as_secs_f64(),
            experiment.folder(&args.out).display()
        );
        all.insert(experiment.id.to_string(), result);
    }
    if let Some(path) = &args.report {
        thesis::write_report(path, &args.out, &all)?;
        eprintln!("report written to {}", path.display());
    }
    crate::print_line(&Value::Object(all).to_string())
}
