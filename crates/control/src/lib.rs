//! The controllers of chapter 4: admittance outer loops (section 4.1) and motion inner loops
//! (sections 4.2-4.3).
//!
//! Every controller is a plain value: validated parameters, internal state, and
//! `step(&mut self, input, dt) -> output`. No clock, no I/O, no allocation in `step`; time
//! comes in as `dt`. The same step runs in a test, in the simulator and on the robot.
//!
//! The closed sets the code above dispatches over, each built from its parameter set as the
//! cell's configuration writes it: [`admittance::AdmittanceController`] (ACLog, ACLogOnly,
//! ACIm, from [`admittance::AdmittanceLaw`]) and [`motion::MotionController`] (the
//! second-order kinematic controller, TPID, TIDFL, TAC, from [`motion::InnerLoop`]).
//!
//! The desired trajectory the admittance bends, [`goal::GoalTrajectory`]: a pose at rest, a
//! client's sample, or a minimum-jerk move, within the supervisor's [`goal::GoalLimits`].

pub mod admittance;
pub mod conditioning;
pub mod dynamic;
pub mod filter;
pub mod goal;
pub mod kinematic;
pub mod linalg;
pub mod motion;
pub mod params;
pub mod task_space;

pub use params::{ParamError, Spd3, Spd6, SpdMatrix};
