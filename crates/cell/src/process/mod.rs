//! The processes: each core of this crate attached to the cell's topics (`crates/bus`) and
//! driven by its loop, one file a process, each a short loop over its pure core:
//!
//! - [`run_servo`] (`servo.rs`): the robot link ([`crate::link::RobotLink`]) and the inner loop;
//! - [`run_admittance`] (`admittance.rs`): the wrench pipeline and the admittance law, with the
//!   Net F/T driver's thread when the sensor is one;
//! - [`run_supervisor`] (`supervisor.rs`): the safety policy over every topic;
//! - [`run_sim`] (`sim.rs`): the simulated robot behind the mirror side of the link;
//! - [`run_gateway`] (`gateway.rs`): the cell's view on Zenoh (the `gateway` crate), a
//!   subscriber of the bus that no other process needs.
//!
//! They share one shell ([`crate::shell`]: heartbeat, systemd notify and watchdog, real-time
//! set-up) and take the resolved [`crate::plan::Plan`]. Who paces is the link's business:
//!
//! - **Real time**: every process runs its own periodic loop at its configured rate and reads
//!   the newest sample of each topic; nobody waits for anybody. Over FRI the cabinet paces the
//!   servo.
//! - **Lockstep** (with the simulator): one servo cycle `k` is one simulator step. The simulator
//!   publishes measurement `k` and notifies `measurement`; the servo publishes robot state `k`,
//!   and on an admittance cycle (`k` a multiple of the rate ratio) notifies `state` and waits for
//!   the reference stamped `k`; it then publishes command `k` and notifies `command`; the
//!   simulator steps with it. Every number is then a function of the configuration alone. A peer
//!   that does not answer within [`crate::link::shm::LOCKSTEP_TIMEOUT`] is treated as absent for
//!   that cycle (the servo holds, the simulator re-sends), so a dead process never hangs the
//!   others. Ages are counted in cycles (the reference's horizon in servo periods), wall time
//!   only for heartbeats.
//!
//! Every process publishes a heartbeat every [`crate::shell::HEARTBEAT_PERIOD`], and the
//! supervisor's command is obeyed only while fresh: without a live supervisor saying `run`, the
//! servo holds.

mod admittance;
mod error;
mod gateway;
mod servo;
mod sim;
mod supervisor;

pub use admittance::run_admittance;
pub use error::{CoreError, ProcessError};
pub use gateway::run_gateway;
pub use servo::run_servo;
pub use sim::{RESUME_WAIT, run_sim};
pub use supervisor::run_supervisor;
