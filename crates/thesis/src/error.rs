//! Why an experiment, or the report, could not be made.

use core::fmt;
use std::path::PathBuf;

/// The kind of robot an experiment needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobotKind {
    /// One serial arm (the LWR4+, the LBR4+).
    SerialArm,
    /// A two-arm mobile manipulator (BAZAR).
    BimanualMobile,
}

/// Why an experiment could not be run, or its results or the report not written.
#[derive(Debug)]
pub enum ExperimentError {
    /// No experiment has this id: the ids are `E1` ... `E11`, or `all`.
    UnknownExperiment {
        /// The id asked for.
        id: String,
    },
    /// A robot description could not be read, or was refused (the error names the file, and the
    /// line or the key): fix the file, or point to another folder of descriptions.
    RobotDescription(model::DescriptionError),
    /// A robot description loaded, but describes another kind of robot than the experiment runs.
    WrongRobotKind {
        /// The description file.
        file: PathBuf,
        /// What the experiment needs.
        expected: RobotKind,
    },
    /// The robot does not suit the experiment: its model, a controller set up for it or the
    /// simulated plant refused it (a joint count, a matrix, a parameter out of its domain).
    UnsuitableRobot(Box<dyn std::error::Error + Send + Sync>),
    /// A closed loop refused a step while it ran (it diverged, or met a singularity).
    StepFailed {
        /// The experiment (`E8`).
        experiment: &'static str,
        /// The part of the loop that refused (`admittance`, `inner loop`).
        stage: &'static str,
        /// The simulated time of the step (s).
        t: f64,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// One of the statistical studies' initial configurations is outside the robot's comfortable
    /// workspace (near a joint limit or a singularity).
    InadmissibleStart {
        /// The robot's name.
        robot: String,
        /// Which configuration (0, 1, 2).
        start_index: usize,
    },
    /// No admissible goals could be drawn around one of the studies' initial configurations.
    NoAdmissibleGoals {
        /// Which configuration (0, 1, 2).
        start_index: usize,
    },
    /// A folder or a file of the results could not be written.
    Write {
        /// The folder or file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A folder of the results could not be read (the report lists each experiment's plots).
    Read {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A plot could not be drawn or written (the error names the file).
    Plot(plot::PlotError),
    /// A worker thread of an experiment's parallel study panicked.
    WorkerPanicked {
        /// The experiment.
        experiment: &'static str,
    },
}

impl ExperimentError {
    /// What a model, a controller or the plant refused: [`ExperimentError::UnsuitableRobot`].
    pub(crate) fn unsuitable(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        ExperimentError::UnsuitableRobot(Box::new(e))
    }

    /// A step of `experiment`'s closed loop that `stage` refused at `t`:
    /// [`ExperimentError::StepFailed`].
    pub(crate) fn step_failed(
        experiment: &'static str,
        stage: &'static str,
        t: f64,
        e: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        ExperimentError::StepFailed {
            experiment,
            stage,
            t,
            source: Box::new(e),
        }
    }
}

impl fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExperimentError::UnknownExperiment { id } => {
                write!(f, "{id}: unknown experiment (E1 ... E11 or all)")
            }
            ExperimentError::RobotDescription(e) => write!(f, "{e}"),
            ExperimentError::WrongRobotKind { file, expected } => {
                let kind = match expected {
                    RobotKind::SerialArm => "a serial arm",
                    RobotKind::BimanualMobile => "a bimanual mobile robot",
                };
                write!(f, "{}: not {kind}", file.display())
            }
            ExperimentError::UnsuitableRobot(e) => write!(f, "{e}"),
            ExperimentError::StepFailed {
                experiment,
                stage,
                t,
                source,
            } => write!(f, "{experiment} {stage} at t = {t}: {source}"),
            ExperimentError::InadmissibleStart { robot, start_index } => write!(
                f,
                "initial configuration {start_index} is not admissible for {robot}"
            ),
            ExperimentError::NoAdmissibleGoals { start_index } => write!(
                f,
                "cannot draw admissible goals around initial configuration {start_index}"
            ),
            ExperimentError::Write { path, source } | ExperimentError::Read { path, source } => {
                write!(f, "{}: {source}", path.display())
            }
            ExperimentError::Plot(e) => write!(f, "{e}"),
            ExperimentError::WorkerPanicked { experiment } => {
                write!(f, "{experiment}: a worker thread panicked")
            }
        }
    }
}

impl std::error::Error for ExperimentError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ExperimentError::RobotDescription(e) => Some(e),
            ExperimentError::UnsuitableRobot(e) | ExperimentError::StepFailed { source: e, .. } => {
                Some(e.as_ref())
            }
            ExperimentError::Write { source, .. } | ExperimentError::Read { source, .. } => {
                Some(source)
            }
            ExperimentError::Plot(e) => Some(e),
            ExperimentError::UnknownExperiment { .. }
            | ExperimentError::WrongRobotKind { .. }
            | ExperimentError::InadmissibleStart { .. }
            | ExperimentError::NoAdmissibleGoals { .. }
            | ExperimentError::WorkerPanicked { .. } => None,
        }
    }
}

impl From<plot::PlotError> for ExperimentError {
    fn from(e: plot::PlotError) -> Self {
        ExperimentError::Plot(e)
    }
}

impl From<model::DescriptionError> for ExperimentError {
    fn from(e: model::DescriptionError) -> Self {
        ExperimentError::RobotDescription(e)
    }
}
