//! The experiments as a table: each one's id, how it runs, and how its summary is judged.
//! `cellctl experiment` selects from it and runs what it selected; the report follows its order.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::setup::write;
use crate::{ExperimentError, e1, e2, e3, e4, e5_e6, e7, e8, e9, e10, e11};

/// What the experiments are run with.
pub struct Context<'a> {
    /// The folder of the robot descriptions (`config/robots`): `lbr4plus.toml`,
    /// `lwr4plus.toml`, `bazar.toml`.
    pub robots: &'a Path,
    /// Told a line of progress now and then by the long experiments (`E4: Mm x1: 10 of 30
    /// runs`), from their worker threads too; `cellctl` prints the lines to standard error.
    pub progress: &'a (dyn Fn(&str) + Sync),
}

/// How far an experiment reproduces what the thesis reports (`reproduced`, `partly`, `not`,
/// `not reproduced`), and why: its measured numbers in a sentence.
pub type Verdict = (&'static str, String);

/// One experiment of the thesis's results table.
pub struct Experiment {
    /// `E1` ... `E11`.
    pub id: &'static str,
    /// Runs it: writes its CSV files and plots into the folder given and returns its summary
    /// (`thesis`: what the thesis reports; `measured`; an optional `note`).
    pub run: fn(&Context, &Path) -> Result<Value, ExperimentError>,
    /// Its verdict on a summary its `run` returned.
    pub verdict: fn(&Value) -> Verdict,
}

impl Experiment {
    /// Its folder of results under `out` (`out/e1`).
    pub fn folder(&self, out: &Path) -> PathBuf {
        out.join(self.id.to_ascii_lowercase())
    }

    /// Runs it into its [`folder`](Experiment::folder) under `out`: creates the folder, tells
    /// `ctx.progress` it is running, writes its files and its `summary.json` there, and returns
    /// the summary.
    pub fn execute(&self, ctx: &Context, out: &Path) -> Result<Value, ExperimentError> {
        let dir = self.folder(out);
        std::fs::create_dir_all(&dir).map_err(|source| ExperimentError::Write {
            path: dir.clone(),
            source,
        })?;
        (ctx.progress)(&format!("{}: running ...", self.id));
        let summary = (self.run)(ctx, &dir)?;
        write(
            &dir.join("summary.json"),
            &serde_json::to_string_pretty(&summary).unwrap_or_default(),
        )?;
        Ok(summary)
    }
}

/// E1 ... E11, in the results table's order.
pub static EXPERIMENTS: [Experiment; 11] = [
    Experiment {
        id: "E1",
        run: e1::run,
        verdict: e1::verdict,
    },
    Experiment {
        id: "E2",
        run: e2::run,
        verdict: e2::verdict,
    },
    Experiment {
        id: "E3",
        run: e3::run,
        verdict: e3::verdict,
    },
    Experiment {
        id: "E4",
        run: e4::run,
        verdict: e4::verdict,
    },
    Experiment {
        id: "E5",
        run: e5_e6::run_e5,
        verdict: e5_e6::verdict_e5,
    },
    Experiment {
        id: "E6",
        run: e5_e6::run_e6,
        verdict: e5_e6::verdict_e6,
    },
    Experiment {
        id: "E7",
        run: e7::run,
        verdict: e7::verdict,
    },
    Experiment {
        id: "E8",
        run: e8::run,
        verdict: e8::verdict,
    },
    Experiment {
        id: "E9",
        run: e9::run,
        verdict: e9::verdict,
    },
    Experiment {
        id: "E10",
        run: e10::run,
        verdict: e10::verdict,
    },
    Experiment {
        id: "E11",
        run: e11::run,
        verdict: e11::verdict,
    },
];

/// The experiment with this id (`E1` ... `E11`, in any case).
pub fn find(id: &str) -> Result<&'static Experiment, ExperimentError> {
    let id = id.to_ascii_uppercase();
    EXPERIMENTS
        .iter()
        .find(|e| e.id == id)
        .ok_or(ExperimentError::UnknownExperiment { id })
}

/// The experiments `ids` name, in their order (a repeated id runs again): `E1` ... `E11` in any
/// case, or `all` for every one in the table's order.
pub fn select<S: AsRef<str>>(ids: &[S]) -> Result<Vec<&'static Experiment>, ExperimentError> {
    let mut selected = Vec::new();
    for id in ids {
        if id.as_ref().eq_ignore_ascii_case("all") {
            selected.extend(EXPERIMENTS.iter());
        } else {
            selected.push(find(id.as_ref())?);
        }
    }
    Ok(selected)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn ids_are_selected_in_order_in_any_case_and_all_is_every_one() {
        let ids = |s: &[&str]| -> Vec<&str> { select(s).unwrap().iter().map(|e| e.id).collect() };
        assert_eq!(ids(&["e7", "E1"]), ["E7", "E1"]);
        let all = ids(&["all"]);
        assert_eq!(all.len(), 11);
        assert_eq!(all.first(), Some(&"E1"));
        assert_eq!(all.last(), Some(&"E11"));
        for (i, e) in EXPERIMENTS.iter().enumerate() {
            assert_eq!(e.id, format!("E{}", i + 1));
        }
        match select(&["E1", "e42"]) {
            Err(e @ ExperimentError::UnknownExperiment { .. }) => {
                assert_eq!(e.to_string(), "E42: unknown experiment (E1 ... E11 or all)");
            }
            _ => panic!("e42 is not an experiment"),
        }
    }

    #[test]
    fn an_experiment_folder_is_its_id_in_lower_case() {
        let e = find("E10").unwrap();
        assert_eq!(e.folder(Path::new("out")), Path::new("out/e10"));
    }
}
