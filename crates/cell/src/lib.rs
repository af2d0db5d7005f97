//! The cell: the process runtimes of a dqcell robot cell and their pure cores.
//!
//! Each process is a pure core (no clock, no I/O, no allocation per cycle: a value with
//! `step`) wrapped by a runtime that attaches it to the cell's topics and its periodic loop:
//!
//! - [`servo::ServoCore`]: filters the measured joints (5.3), runs the inner loop on the newest
//!   valid compliant reference, and holds smoothly when the reference is stale, invalid or the
//!   supervisor says hold;
//! - [`admittance::AdmittanceCore`]: the wrench pipeline, then the admittance law from the goal
//!   to the compliant reference, starting bumpless at the measured pose;
//! - [`supervisor::SupervisorCore`]: heartbeats, freshness and finiteness; holds the cell when a
//!   process is missing or a value is not finite;
//! - [`sim_robot::SimRobot`]: the simulated LWR4+ and its wrist F/T sensor, driven by the servo's
//!   commands;
//! - [`link`]: the robot and sensor links over their wire protocols (KUKA FRI, ATI Net F/T RDT):
//!   the servo's FRI side, the simulator's cabinet arm and sensor, the admittance's sensor thread;
//! - [`trigger`]: when the admittance runs a cycle (its clock, or the F/T sample's arrival);
//! - [`logging`]: every process's `tracing` subscriber (the filter from `--log`, `RUST_LOG` or
//!   `cell.log`; a terminal, journal or plain format).

pub mod admittance;
// the configuration as written is its own crate (a client reads it without the daemon); its old
// path here stays
pub use cellconfig as config;
// the goal trajectory and its limits are pure control; their old path here stays
pub use control::goal;
pub mod launcher;
pub mod link;
pub mod logging;
pub mod plan;
pub mod process;
pub mod servo;
pub mod shell;
pub mod sim_robot;
pub mod supervisor;
pub mod trigger;
