//! The servo process: each cycle, a measurement from the robot link, the supervisor's word, the
//! robot state out, the newest compliant reference in, the inner loop ([`crate::servo`]), and the
//! command back to the link. Which link, and who paces, the plan chose ([`crate::link`]); this
//! loop is the same for all of them.

use std::sync::atomic::{AtomicBool, Ordering};

use bus::{
    Cell, CompliantReference, CycleStats, Heartbeat, JointCommand, Process, RobotState,
    SupervisorCommand,
};
use control::admittance::PoseTrajectory;
use dq::{DualQuat, UnitDualQuat};

use super::ProcessError;
use crate::link::{self, Pace, Received, shm::LOCKSTEP_TIMEOUT};
use crate::plan::Plan;
use crate::servo::{ServoCore, ServoInput, ServoMode};
use crate::shell::{Beat, OnBus};

/// Where the servo's reference comes from, as the link's pace says: the newest one (the servo
/// or the robot paces), or, in lockstep, the one the admittance computed for this cycle.
// one value per process, made once
#[allow(clippy::large_enum_variant)]
enum ReferenceFeed {
    /// The newest; ages in wall time.
    Newest,
    /// Lockstep: on an admittance cycle the servo tells the admittance its state is out and
    /// waits for the reference stamped with the cycle; ages count in cycles.
    Lockstep {
        ratio: u64,
        state_ready: bus::Notifier,
        reference_event: bus::Listener,
    },
}

impl ReferenceFeed {
    fn open(pace: Pace, ratio: u64, cell: &Cell) -> Result<ReferenceFeed, ProcessError> {
        Ok(match pace {
            Pace::Simulator => ReferenceFeed::Lockstep {
                ratio,
                state_ready: cell.notifier("state").on_bus(Process::Servo)?,
                reference_event: cell.listener("reference").on_bus(Process::Servo)?,
            },
            Pace::Robot | Pace::Servo => ReferenceFeed::Newest,
        })
    }

    /// The reference for cycle `k`, into `reference` (kept when nothing newer came).
    fn take(
        &self,
        k: u64,
        references: &mut bus::Subscriber<CompliantReference>,
        reference: &mut Option<CompliantReference>,
    ) {
        match self {
            ReferenceFeed::Newest => {
                if let Ok(Some(r)) = references.latest() {
                    *reference = Some(r);
                }
            }
            ReferenceFeed::Lockstep {
                ratio,
                state_ready,
                reference_event,
            } => {
                if !k.is_multiple_of(*ratio) {
                    if let Ok(Some(r)) = references.latest() {
                        *reference = Some(r);
                    }
                    return;
                }
                let _ = state_ready.notify();
                // wait for the reference of this cycle
                let deadline = std::time::Instant::now() + LOCKSTEP_TIMEOUT;
                loop {
                    let _ = references.for_each(|r| *reference = Some(*r));
                    if reference.is_some_and(|r| r.header.sequence >= k) {
                        break;
                    }
                    let left = deadline.saturating_duration_since(std::time::Instant::now());
                    if left.is_zero() {
                        break;
                    }
                    let _ = reference_event.wait(left);
                }
            }
        }
    }

    /// The age of `r` at cycle `k` (ns): wall time, or in lockstep the servo periods since the
    /// cycle it answers.
    fn age_ns(&self, r: &CompliantReference, k: u64, now_ns: u64, period_ns: u64) -> u64 {
        match self {
            ReferenceFeed::Newest => r.header.age_ns(now_ns),
            ReferenceFeed::Lockstep { .. } => k.saturating_sub(r.header.sequence) * period_ns,
        }
    }
}

/// The servo process of `plan`, until `stop`.
pub fn run_servo(plan: &Plan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let chain = &plan.chain;
    let n = chain.dof();
    let sp = &plan.servo;
    let mut core = ServoCore::new(chain, &sp.inner, sp.filter_alpha, sp.hold_deceleration)
        .and_then(|c| c.with_hold_time(sp.hold_time_s))
        .map_err(|e| ProcessError::Core {
            process: Process::Servo,
            source: super::CoreError::Servo(e),
        })?;
    let cell = Cell::open(&plan.name, Process::Servo).on_bus(Process::Servo)?;
    let mut link = link::open(plan, &cell)?;
    let feed = ReferenceFeed::open(link.pace(), sp.admittance_ratio, &cell)?;
    let mut references = cell.subscriber().on_bus(Process::Servo)?;
    let mut supervisor = cell
        .subscriber::<SupervisorCommand>()
        .on_bus(Process::Servo)?;
    let mut states = cell.publisher::<RobotState>().on_bus(Process::Servo)?;
    let mut beat = Beat::new(&cell, Process::Servo)?;
    let period_ns = sp.period_ns;
    let dt = period_ns as f64 * 1e-9;
    let torque = sp.inner.is_torque();
    let mut last_run_ns: Option<u64> = None;
    let mut reference: Option<CompliantReference> = None;
    let mut pose_data = model::ChainData::new(chain);
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!("servo: {} at {} Hz", chain.name(), sp.rate_hz);
    while !stop.load(Ordering::Relaxed) {
        // the measurement of this cycle
        let m = match link.receive() {
            Ok(Received::Measurement(m)) => m,
            Ok(Received::Refused) => {
                // nothing is sent on a measurement that cannot be trusted (the link answered it
                // with nothing)
                beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
                continue;
            }
            got => {
                if let Err(e) = got {
                    tracing::warn!("servo: {e}");
                }
                // a late subscriber (a restarted simulator looking for where the arm was) gets
                // the state's history when the publisher acts
                let _ = states.update_connections();
                let waiting = if link.has_measured() {
                    Heartbeat::HOLDING
                } else {
                    Heartbeat::STARTING
                };
                beat.send(waiting, link.cycle_stats(), false);
                continue;
            }
        };
        let q = &m.joints.q[..n];
        let k = m.joints.header.sequence;
        let now_ns = bus::monotonic_ns();
        if let Ok(Some(s)) = supervisor.latest() {
            if s.command == SupervisorCommand::RUN && s.header.is_valid() {
                last_run_ns = Some(s.header.timestamp_ns);
            } else {
                last_run_ns = None;
            }
        }
        let supervised =
            last_run_ns.is_some_and(|t| now_ns.saturating_sub(t) <= sp.supervisor_timeout_ns);
        // publish the state first: the admittance of this cycle reads it
        let mut state = RobotState {
            n: n as u32,
            mode: core.mode() as u32,
            ..RobotState::default()
        };
        state.q[..n].copy_from_slice(q);
        let (_, qd_hat) = core.filtered();
        state.qd[..n].copy_from_slice(qd_hat);
        // the pose at this measurement (the core's is of the last cycle), in both modes
        if let Ok(x) = model::kinematics::forward_kinematics(chain, &mut pose_data, q) {
            state.pose = x.to_array();
        }
        state.cycle = link.cycle_stats();
        state.header = bus::Header::new(k, now_ns, true);
        let _ = states.publish(&state);
        feed.take(k, &mut references, &mut reference);
        let input_reference = reference.map(|r| {
            let age_ns = feed.age_ns(&r, k, now_ns, period_ns);
            // x_c is a pose, checked as one; a reference whose x_c is not is not followed
            let x = UnitDualQuat::try_from_array(&r.x);
            let fresh =
                r.header.is_valid() && r.all_finite() && x.is_ok() && age_ns <= r.valid_for_ns;
            let traj = PoseTrajectory {
                x: x.unwrap_or(UnitDualQuat::IDENTITY),
                dx: DualQuat::from_array(&r.dx),
                ddx: DualQuat::from_array(&r.ddx),
            };
            (traj, fresh)
        });
        let link_hold = m.link_hold();
        let input = ServoInput {
            q,
            reference: input_reference,
            hold: !supervised,
            link_hold: link_hold.as_ref().map(|q| &q[..n]),
            commanded: m.commanded.as_ref().map(|q| &q[..n]),
        };
        let mut command = core.step(&input, dt).map(|cmd| {
            let mut c = JointCommand {
                header: bus::Header::new(k, bus::monotonic_ns(), true),
                n: n as u32,
                mode: if torque {
                    JointCommand::MODE_TORQUE
                } else {
                    JointCommand::MODE_POSITION
                },
                ..JointCommand::default()
            };
            c.q[..n].copy_from_slice(&cmd.q);
            c.qd[..n].copy_from_slice(&cmd.qd);
            c.tau[..n].copy_from_slice(&cmd.tau);
            c
        });
        if let Some(c) = &mut command
            && core.mode() == ServoMode::Tracking
        {
            c.reference_stamp_ns = reference.map_or(0, |r| r.header.timestamp_ns);
        }
        // non-finite numbers never reach the robot: without a command, the link answers with
        // nothing (the robot keeps the position it commands itself)
        if let Err(e) = link.answer(command.as_ref().filter(|c| c.all_finite())) {
            tracing::warn!("servo: {e}");
        }
        let hb_state = match core.mode() {
            ServoMode::Tracking => Heartbeat::RUNNING,
            ServoMode::Holding => Heartbeat::HOLDING,
            ServoMode::Starting => Heartbeat::STARTING,
        };
        link.cycle_done();
        beat.send(hb_state, link.cycle_stats(), false);
    }
    link.finish();
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
