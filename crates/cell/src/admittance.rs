//! The admittance process's core: the raw F/T sample through the wrench pipeline
//! (`crates/wrench`), then the admittance law (section 4.1) from the goal to the compliant
//! reference `(x_c, dx_c, ddx_c)`.
//!
//! It starts bumpless: on the first step `x_c` is the measured pose (the displacement is reset
//! to `x_cd = x^* x_d`, at rest). A step without a valid wrench sample newer than
//! `wrench_timeout` marks the reference invalid (the servo then holds): a compliant arm must not
//! act on a wrench it no longer measures.
//!
//! While the servo holds ([`AdmittanceCore::set_servo_holding`], for any cause), the arm stands
//! and x_c must not run away from it (wind-up: under a push the law would go on deflecting x_c,
//! and the arm would lurch after it when commanding resumes). So, while held:
//!
//! - the law's port is closed: the measured wrench does not drive it (the arm stands, so the
//!   wrench does no work on it; its readings still go out);
//! - x_c is kept at the arm: once it would be more than [`REANCHOR_DISTANCE_M`] or
//!   [`REANCHOR_ANGLE_RAD`] from the measured pose, it is re-anchored there (the bumpless start's
//!   reset: `x_c = x`, at rest, [`AdmittanceCore::restart`]), and every later cycle of the hold
//!   ends re-anchored there too (the law steps, then is reset to the arm), so that the law goes
//!   on from the arm at rest when the servo tracks again;
//! - the goal's clock slows to a stop (over [`GOAL_RAMP_S`]) and starts again the same way once
//!   the servo tracks: a goal move waits where the arm stopped instead of running ahead of it.
//!
//! Commanding then resumes with x_c at the arm (or, if it never left the bounds, within them),
//! at rest relative to the paused goal: no lurch, and the wrench drives the law again from
//! there. A re-anchor is a reset of the law: as at start it is not counted in the energy the law
//! generated (`generated`: it changes the stored energy by where the arm stands, not by the
//! law's own dynamics); the steps are counted as ever, with no supply (a spring relaxing from
//! rest generates nothing: its account only falls), so the supervisor's passivity monitor sees
//! no generation across a hold, however strong the push. The bounds and the ramp are what keep
//! x_c smooth when a slow motion is held: x_c follows the goal as it slows, within the bounds
//! of the stopped arm, and is not reset at all.
//!
//! The law is one of `control::admittance::AdmittanceController`, built from
//! `[admittance.law]` ([`AdmittanceLaw`], re-exported from `control::admittance`).

use control::admittance::{
    AdmittanceController, AdmittanceGainError, AdmittanceInput, AdmittanceLawError,
    AdmittanceStepError, PoseTrajectory,
};
use dq::{PureDualQuat, UnitDualQuat, Vec6};
use model::kinematics::forward_kinematics;
use model::{ChainData, SerialChain};
use wrench::{CompensatedWrench, RawSample, WrenchPipeline, WrenchStepError};

use crate::goal::GoalTrajectory;

pub use control::admittance::AdmittanceLaw;

/// Why the admittance core could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdmittanceConfigError {
    /// `wrench_timeout_s` is not a finite number > 0.
    WrenchTimeout {
        /// The value given (s).
        value: f64,
    },
    /// The law's parameters (`[admittance.law]`) were refused; the cause names the key.
    Law(AdmittanceLawError),
}

impl core::fmt::Display for AdmittanceConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AdmittanceConfigError::WrenchTimeout { value } => {
                write!(f, "wrench_timeout_s = {value}: must be > 0")
            }
            AdmittanceConfigError::Law(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for AdmittanceConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AdmittanceConfigError::WrenchTimeout { .. } => None,
            AdmittanceConfigError::Law(e) => Some(e),
        }
    }
}

/// While the servo holds, x_c is re-anchored at the measured pose once it is farther from it than
/// this (m).
pub const REANCHOR_DISTANCE_M: f64 = 5e-4;
/// While the servo holds, x_c is re-anchored at the measured pose once it is turned from it by
/// more than this (rad).
pub const REANCHOR_ANGLE_RAD: f64 = 5e-3;
/// How long the goal's clock takes to stop when the servo holds, and to reach its pace again
/// when the servo tracks (s): x_d slows down and speeds up smoothly (its speed scaled by a
/// linear ramp).
pub const GOAL_RAMP_S: f64 = 0.1;

/// The goal's sample with its clock running at `rate` (changing by `rate_dot` per s): the
/// velocity scaled by `rate`, the acceleration by `rate^2` plus `rate_dot` times the velocity.
fn paced(p: PoseTrajectory, rate: f64, rate_dot: f64) -> PoseTrajectory {
    if rate == 1.0 && rate_dot == 0.0 {
        return p;
    }
    PoseTrajectory {
        x: p.x,
        dx: p.dx * rate,
        ddx: p.ddx * (rate * rate) + p.dx * rate_dot,
    }
}

/// Whether `x_c` is farther from `x` than the re-anchoring bounds.
fn away(x_c: &UnitDualQuat, x: &UnitDualQuat) -> bool {
    let d = (x_c.translation() - x.translation()).norm();
    let phi = (x_c.rotation().inverse() * x.rotation()).angle();
    let angle = phi.min(2.0 * core::f64::consts::PI - phi).abs();
    !(d <= REANCHOR_DISTANCE_M && angle <= REANCHOR_ANGLE_RAD)
}

/// The name [`AdmittanceCore::new`]'s error had when it was a `String` (the processes' error
/// types name it so): now [`AdmittanceConfigError`].
pub type LawError = AdmittanceConfigError;

/// The power a wrench puts into the law through its port over a step, from the dual
/// velocities before and after it (trapezoid): `-zeta^T I# varsigma^c dt` (the supply rate of
/// Theorem 4.1; `I#` swaps force and moment).
fn port_work(z0: &Vec6, z1: &Vec6, wrench_c: &PureDualQuat, dt: f64) -> f64 {
    let w = wrench_c.vec6();
    let flipped = Vec6::from([w[3], w[4], w[5], w[0], w[1], w[2]]);
    -((z0 + z1) * 0.5).dot(&flipped) * dt
}

/// The inputs of one admittance cycle.
#[derive(Clone, Copy, Debug)]
pub struct AdmittanceCycle<'a> {
    /// The measured joints (from the servo's robot state).
    pub q: &'a [f64],
    /// The F/T samples received since the last cycle, oldest first (may be empty).
    pub samples: &'a [RawSample],
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug)]
pub struct AdmittanceOutput {
    /// The compliant reference.
    pub reference: PoseTrajectory,
    /// The desired trajectory it was bent from.
    pub desired: PoseTrajectory,
    /// Whether the servo may follow it (a valid, fresh wrench and a finite reference).
    pub valid: bool,
    /// The last raw sample (sensor frame, `[f; m]`).
    pub raw: [f64; 6],
    /// The last compensated wrench, if any sample was valid.
    pub compensated: Option<CompensatedWrench>,
    /// The last refused sample's cause, if the last sample was refused.
    pub last_error: Option<WrenchStepError>,
    /// The law's stored energy (kinetic plus potential) (J).
    pub energy: f64,
    /// The power the wrench put in through the port this step (W).
    pub port_power: f64,
    /// The work put in through the port since the core started (J).
    pub port_work: f64,
    /// The energy the law generated since the core started: the sum of `dE - port work` over
    /// its steps and gain changes (resets excluded) (J). Theorem 4.1: it does not rise.
    pub generated: f64,
    /// Whether x_c was re-anchored at the measured pose this cycle (the servo holds, and x_c
    /// left the bounds this cycle or an earlier one of the hold).
    pub reanchored: bool,
}

/// Why a cycle was refused (the state is left as it was).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdmittanceCycleError {
    /// The measured joints are of the wrong length or not finite.
    BadJoints,
    /// The admittance law refused the step.
    Law(AdmittanceStepError),
}

impl core::fmt::Display for AdmittanceCycleError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AdmittanceCycleError::BadJoints => {
                write!(
                    f,
                    "admittance: the measured joints are of the wrong size or not finite"
                )
            }
            AdmittanceCycleError::Law(e) => write!(f, "admittance: {e}"),
        }
    }
}

impl std::error::Error for AdmittanceCycleError {}

/// The admittance process's core.
#[derive(Clone, Debug)]
pub struct AdmittanceCore {
    chain: SerialChain,
    data: ChainData,
    law: AdmittanceController,
    pipeline: WrenchPipeline,
    goal: Option<GoalTrajectory>,
    wrench: PureDualQuat,
    since_wrench: f64,
    wrench_timeout: f64,
    raw: [f64; 6],
    compensated: Option<CompensatedWrench>,
    last_error: Option<WrenchStepError>,
    taring: bool,
    port_work: f64,
    generated: f64,
    servo_holding: bool,
    anchored: bool,
    goal_rate: f64,
    reanchors: u64,
}

impl AdmittanceCore {
    /// The core for `chain`, with its law, its wrench pipeline, and the time after which a
    /// missing wrench makes the reference invalid (s).
    pub fn new(
        chain: &SerialChain,
        law: &AdmittanceLaw,
        pipeline: WrenchPipeline,
        wrench_timeout: f64,
    ) -> Result<AdmittanceCore, AdmittanceConfigError> {
        if !(wrench_timeout.is_finite() && wrench_timeout > 0.0) {
            return Err(AdmittanceConfigError::WrenchTimeout {
                value: wrench_timeout,
            });
        }
        Ok(AdmittanceCore {
            chain: chain.clone(),
            data: ChainData::new(chain),
            law: AdmittanceController::new(law).map_err(AdmittanceConfigError::Law)?,
            pipeline,
            goal: None,
            wrench: PureDualQuat::ZERO,
            since_wrench: f64::INFINITY,
            wrench_timeout,
            raw: [0.0; 6],
            compensated: None,
            last_error: None,
            taring: false,
            port_work: 0.0,
            generated: 0.0,
            servo_holding: false,
            anchored: false,
            goal_rate: 1.0,
            reanchors: 0,
        })
    }

    /// Whether the servo holds now (its robot state's mode, or its status): while it does, the
    /// next cycles keep x_c at the arm and let the goal wait (the module's documentation).
    pub fn set_servo_holding(&mut self, holding: bool) {
        self.servo_holding = holding;
    }

    /// How many cycles ended with x_c re-anchored at the arm while the servo held.
    #[must_use]
    pub fn reanchors(&self) -> u64 {
        self.reanchors
    }

    /// The goal's clock rate now: 1 at its pace, 0 stopped while the servo holds.
    #[must_use]
    pub fn goal_rate(&self) -> f64 {
        self.goal_rate
    }

    /// The law's stored energy now (kinetic plus potential, J): [`AdmittanceController::energy`].
    #[must_use]
    pub fn law_energy(&self) -> f64 {
        self.law.energy()
    }

    /// Replaces the law's gains by `law`'s, keeping its state (displacement and velocity), so
    /// that `x_c` does not jump. Refused, with the running gains kept, when `law` does not
    /// validate, is another law or gives a non-finite energy. A gain change that raises the
    /// stored energy (a stiffer spring while deflected) is energy the law generated: it is
    /// added to `generated`, where the passivity monitor sees it. The process announces the
    /// jump (`admittance/gains_in_force`: `energy_before`, `energy_after`, `cycle`), and the
    /// supervisor takes an announced jump off the account
    /// (`cell::supervisor::SupervisorCore::gain_change`): ordered, not generated by the
    /// law's dynamics.
    pub fn set_gains(&mut self, law: &AdmittanceLaw) -> Result<(), AdmittanceGainError> {
        let next = self.law.with_gains(law)?;
        let before = self.law.energy();
        let after = next.energy();
        self.law = next;
        self.generated += after - before;
        Ok(())
    }

    /// Tares the sensor before the first motion: until the tare has been averaged and blended
    /// in, `x_c` stays at the measured pose and the reference is marked invalid (the servo
    /// holds), so the sensor's start-up offset is never felt as a push.
    pub fn tare_at_start(&mut self) -> Result<(), wrench::TareError> {
        self.pipeline.tare()?;
        self.taring = true;
        Ok(())
    }

    /// The goal, once started (`None` before the first cycle).
    pub fn goal_mut(&mut self) -> Option<&mut GoalTrajectory> {
        self.goal.as_mut()
    }

    /// Whether the start-up tare is still running (the reference is invalid, and goals wait).
    #[must_use]
    pub fn is_starting(&self) -> bool {
        self.taring
    }

    /// The wrench pipeline (its counters).
    #[must_use]
    pub fn pipeline(&self) -> &WrenchPipeline {
        &self.pipeline
    }

    /// The wrench pipeline (tare, tool change).
    pub fn pipeline_mut(&mut self) -> &mut WrenchPipeline {
        &mut self.pipeline
    }

    /// One cycle of `dt`.
    pub fn step(
        &mut self,
        cycle: &AdmittanceCycle,
        dt: f64,
    ) -> Result<AdmittanceOutput, AdmittanceCycleError> {
        if cycle.q.len() != self.chain.dof() || !cycle.q.iter().all(|v| v.is_finite()) {
            return Err(AdmittanceCycleError::BadJoints);
        }
        let x = *forward_kinematics(&self.chain, &mut self.data, cycle.q)
            .map_err(|_| AdmittanceCycleError::BadJoints)?;
        // the wrench: every new sample through the pipeline (its filter runs at the sensor's
        // rate); the newest valid one is used
        self.since_wrench += dt;
        for s in cycle.samples {
            // the raw reading is reported as is unless it is not finite (the pipeline refuses
            // it and counts it; no non-finite number leaves the process)
            if s.wrench.iter().all(|v| v.is_finite()) {
                self.raw = s.wrench;
            }
            match self.pipeline.step(s, &x) {
                Ok(w) => {
                    self.wrench = w.wrench;
                    self.compensated = Some(w);
                    self.since_wrench = 0.0;
                    self.last_error = None;
                }
                Err(e) => self.last_error = Some(e),
            }
        }
        let fresh = self.since_wrench <= self.wrench_timeout;
        if self.taring && !self.pipeline.is_blending() {
            self.taring = false;
            // the start-up tare is in: start from the pose the arm is at now
            if self.goal.is_some() {
                self.goal = Some(GoalTrajectory::hold(x));
                self.law.reset_at_rest(UnitDualQuat::IDENTITY);
            }
        }
        // the goal's clock: stopping while the servo holds, at its pace otherwise, ramped
        let rate0 = self.goal_rate;
        let ramp = if dt.is_finite() && dt > 0.0 {
            dt / GOAL_RAMP_S
        } else {
            0.0
        };
        let rate = if self.servo_holding {
            (rate0 - ramp).max(0.0)
        } else {
            (rate0 + ramp).min(1.0)
        };
        self.goal_rate = rate;
        let rate_dot = if ramp > 0.0 { (rate - rate0) / dt } else { 0.0 };
        // bumpless start: x_c = x, x_d = x unless a goal is set
        let goal = match &mut self.goal {
            Some(g) => {
                g.advance(dt * 0.5 * (rate0 + rate));
                g
            }
            None => {
                let g = self.goal.insert(GoalTrajectory::hold(x));
                self.law.reset_at_rest(x.inverse() * g.sample().x);
                g
            }
        };
        if self.taring {
            // while the start-up tare runs, the desired and the compliant pose are where the arm
            // is (it may still be coming to rest): the first motion starts from there
            *goal = GoalTrajectory::hold(x);
            self.law.reset_at_rest(UnitDualQuat::IDENTITY);
        }
        let desired = paced(goal.sample(), rate, rate_dot);
        // while the servo holds the port is closed: the arm stands, the wrench does no work on
        // it, and driving x_c with it would only throw the work away at the next re-anchor (the
        // law restarted from rest each cycle under a strong push would count the discrete step's
        // first-step bias, 0.5 K x v dt, as generated: a false rise for the passivity monitor)
        let held = self.servo_holding && !self.taring;
        let wrench = if fresh && !held {
            self.wrench
        } else {
            PureDualQuat::ZERO
        };
        // the energy account across the step (Theorem 4.1): the supply through the port, and
        // what the law itself added
        let (x_cd0, z0) = self.law.state();
        let e0 = self.law.energy();
        let r_c = (desired.x * x_cd0.inverse()).rotation();
        let wrench_c = control::admittance::wrench_in_compliant_frame(&r_c, &x.rotation(), &wrench);
        let reference = self
            .law
            .step(
                &AdmittanceInput {
                    desired,
                    wrench,
                    r_eff: x.rotation(),
                },
                dt,
            )
            .map_err(AdmittanceCycleError::Law)?;
        let (_, z1) = self.law.state();
        let work = port_work(&z0, &z1, &wrench_c, dt);
        let e1 = self.law.energy();
        if work.is_finite() && e1.is_finite() && e0.is_finite() {
            self.port_work += work;
            self.generated += e1 - e0 - work;
        }
        // while the servo holds, x_c stays at the arm: once it would leave the bounds it is
        // re-anchored there (at rest relative to the goal, as at start), and from then on every
        // held cycle ends there, so that commanding resumes from the arm at rest; a reset, not
        // counted in `generated`
        let mut reference = reference;
        let mut reanchored = false;
        if held && (self.anchored || away(&reference.x, &x)) {
            let x_cd = x.inverse() * desired.x;
            self.law.reset_at_rest(x_cd);
            let c = x_cd.inverse().dual_quat();
            reference = PoseTrajectory {
                x,
                dx: desired.dx * c,
                ddx: desired.ddx * c,
            };
            self.anchored = true;
            self.reanchors += 1;
            reanchored = true;
        }
        if !held {
            self.anchored = false;
        }
        Ok(AdmittanceOutput {
            reference,
            desired,
            valid: fresh && !self.taring,
            raw: self.raw,
            compensated: self.compensated,
            last_error: self.last_error,
            energy: self.law.energy(),
            port_power: work / dt,
            port_work: self.port_work,
            generated: self.generated,
            reanchored,
        })
    }

    /// Restarts from the measured joints `q` (bumpless: `x_c = x`), keeping the goal.
    pub fn restart(&mut self, q: &[f64]) -> Result<(), AdmittanceCycleError> {
        let x = *forward_kinematics(&self.chain, &mut self.data, q)
            .map_err(|_| AdmittanceCycleError::BadJoints)?;
        let x_d = self.goal.map_or(x, |g| g.sample().x);
        self.law.reset_at_rest(x.inverse() * x_d);
        Ok(())
    }
}
