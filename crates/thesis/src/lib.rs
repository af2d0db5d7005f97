//! The thesis's experiments E1-E11 reproduced in simulation (`../shared/thesis/GUIDE.md`):
//! each writes CSV time series and PNG plots and returns its summary (what the thesis reports,
//! what was measured), judged by its verdict; [`write_report`] turns the summaries into the
//! results table, `docs/results.md`.
//!
//! - [`registry`]: the table of (id, run, verdict) that `cellctl experiment` selects from;
//! - `e1` ... `e11`: one module per experiment (E5 and E6 share one, `e5_e6`: one closed loop on
//!   one plant over the same 30 runs, E6 with other outer loops than E5);
//! - `setup`: what the experiments share: the robot descriptions, the simulated plants, the
//!   gains and laws several of them run, the 30 runs of the statistical studies, CSV and plot
//!   helpers.
//!
//! The experiments use the set-up, the registry uses the experiments; no experiment uses
//! another. The crate parses no command line and reads no clock: the caller passes the robots'
//! folder and a sink for progress lines in a [`Context`].

mod e1;
mod e10;
mod e11;
mod e2;
mod e3;
mod e4;
mod e5_e6;
mod e7;
mod e8;
mod e9;
mod error;
pub mod registry;
mod report;
mod setup;

pub use error::{ExperimentError, RobotKind};
pub use registry::{Context, EXPERIMENTS, Experiment, Verdict, find, select};
pub use report::write_report;
