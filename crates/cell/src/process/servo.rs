//! The servo process: each cycle, a measurement from the robot link, the supervisor's word, the
//! robot state out, the newest compliant reference in, the inner loop ([`crate::servo`]), and the
//! command back to the link. Which link, and who paces, the plan chose ([`crate::link`]); this
//! loop is the same for all of them.

use std::sync::atomic::{AtomicBool, Ordering};

use bus::{
    Cell, CompliantReference, CycleStats, FtSample, Heartbeat, InnerLoopConditioning, JointCommand,
    Process, RobotState, ServoStatus, SupervisorCommand,
};
use control::admittance::PoseTrajectory;
use dq::{DualQuat, UnitDualQuat};

use super::ProcessError;
use crate::link::{self, LinkStatus, Pace, Received, shm::LOCKSTEP_TIMEOUT};
use crate::plan::Plan;
use crate::servo::{HoldCause, ServoCore, ServoInput, ServoMode};
use crate::shell::{Beat, OnBus};
use crate::trigger::{Trigger, lockstep_cycle};

/// Where the servo's reference comes from, as the link's pace says: the newest one (the servo
/// or the robot paces), or, in lockstep, the one the admittance computed for this cycle.
// one value per process, made once
#[allow(clippy::large_enum_variant)]
enum ReferenceFeed {
    /// The newest; ages in wall time.
    Newest,
    /// Lockstep: on an admittance cycle the servo tells the admittance its state is out and
    /// waits for the reference stamped with the cycle; ages count in cycles. Which cycles are
    /// admittance cycles the servo asks the admittance's own rule
    /// ([`crate::trigger::lockstep_cycle`]): with the sensor trigger, from the F/T sample
    /// published with the measurement (`ft`).
    Lockstep {
        ratio: u64,
        trigger: Trigger,
        ft: Option<bus::Subscriber<FtSample>>,
        state_ready: bus::Notifier,
        reference_event: bus::Listener,
    },
}

impl ReferenceFeed {
    fn open(
        pace: Pace,
        ratio: u64,
        trigger: Trigger,
        cell: &Cell,
    ) -> Result<ReferenceFeed, ProcessError> {
        Ok(match pace {
            Pace::Simulator => ReferenceFeed::Lockstep {
                ratio,
                trigger,
                ft: match trigger {
                    Trigger::Sensor { .. } => Some(cell.subscriber().on_bus(Process::Servo)?),
                    Trigger::Timer => None,
                },
                state_ready: cell.notifier("state").on_bus(Process::Servo)?,
                reference_event: cell.listener("reference").on_bus(Process::Servo)?,
            },
            Pace::Robot | Pace::Servo => ReferenceFeed::Newest,
        })
    }

    /// The reference for cycle `k`, into `reference` (kept when nothing newer came). In
    /// lockstep, on an admittance cycle, the admittance computes this cycle's reference from this
    /// cycle's state: `publish_state` sends it first. Returns whether it did.
    fn take(
        &mut self,
        k: u64,
        references: &mut bus::Subscriber<CompliantReference>,
        reference: &mut Option<CompliantReference>,
        publish_state: impl FnOnce(),
    ) -> bool {
        match self {
            ReferenceFeed::Newest => {
                if let Ok(Some(r)) = references.latest() {
                    *reference = Some(r);
                }
                false
            }
            ReferenceFeed::Lockstep {
                ratio,
                trigger,
                ft,
                state_ready,
                reference_event,
            } => {
                // the F/T sample of this cycle (the simulator publishes it with measurement k,
                // before it notifies)
                let mut sample = None;
                if let Some(ft) = ft {
                    let _ = ft.for_each(|s| {
                        if s.header.sequence == k {
                            sample = Some(s.sensor_sequence);
                        }
                    });
                }
                if !lockstep_cycle(*trigger, *ratio, k, sample) {
                    if let Ok(Some(r)) = references.latest() {
                        *reference = Some(r);
                    }
                    return false;
                }
                publish_state();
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
                true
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

/// The servo's status out (`servo/status`): why it holds, how its link is doing, its
/// receive-to-answer histogram; every [`ServoStatus::PERIOD_MS`] and at each change of the hold
/// or the link's state.
struct StatusOut {
    publisher: bus::Publisher<ServoStatus>,
    answer: rt::Histogram,
    last: Option<(u32, u32)>,
    last_sent: Option<std::time::Instant>,
    last_measurement_ns: Option<u64>,
    timeout_ns: u64,
}

impl StatusOut {
    /// The hold reason when no measurement came this cycle: starting before the first, and
    /// once the link has been silent longer than `timeout_ns`, no measurement.
    fn waiting(&self, now_ns: u64, measured: bool) -> Option<u32> {
        if !measured {
            return Some(ServoStatus::HOLD_STARTING);
        }
        self.last_measurement_ns
            .is_some_and(|t| now_ns.saturating_sub(t) > self.timeout_ns)
            .then_some(ServoStatus::HOLD_NO_MEASUREMENT)
    }

    /// Sends the status if due: `hold` (`None`: as before), the link's `status`, the mode.
    fn send(&mut self, mode: u32, hold: Option<u32>, link: &LinkStatus) {
        let Some(hold) = hold.or(self.last.map(|l| l.0)) else {
            return;
        };
        let now = std::time::Instant::now();
        let changed = self.last != Some((hold, link.state));
        if !changed
            && self.last_sent.is_some_and(|t| {
                now.duration_since(t) < std::time::Duration::from_millis(ServoStatus::PERIOD_MS)
            })
        {
            return;
        }
        self.last = Some((hold, link.state));
        self.last_sent = Some(now);
        let p = self.answer.percentiles();
        let mut st = ServoStatus {
            mode,
            hold,
            link_state: link.state,
            link_quality: link.quality,
            answer_p50_ns: p.p50_ns,
            answer_p99_ns: p.p99_ns,
            answer_max_ns: self.answer.max_ns(),
            answered: self.answer.count(),
            drops: link.drops,
            rearms: link.rearms,
            missing: link.missing,
            late: link.late,
            refused: link.refused,
            ..ServoStatus::default()
        };
        // a lost status is the observers' business, not a reason to stop the loop
        let _ = self.publisher.publish_stamped(&mut st, true);
    }
}

/// The `servo/status` reason of the core's mode and hold cause.
fn hold_code(mode: ServoMode, cause: Option<HoldCause>) -> u32 {
    match (mode, cause) {
        (ServoMode::Tracking, _) | (_, None) => ServoStatus::TRACKING,
        (ServoMode::Starting, _) => ServoStatus::HOLD_STARTING,
        (_, Some(c)) => match c {
            HoldCause::NoReference => ServoStatus::HOLD_NO_REFERENCE,
            HoldCause::StaleReference => ServoStatus::HOLD_STALE_REFERENCE,
            HoldCause::InvalidReference => ServoStatus::HOLD_INVALID_REFERENCE,
            HoldCause::Supervisor => ServoStatus::HOLD_SUPERVISOR,
            HoldCause::InnerLoop => ServoStatus::HOLD_INNER_LOOP,
            HoldCause::Link => ServoStatus::HOLD_LINK,
        },
    }
}

/// How often the servo publishes its inner loop's conditioning (ns of servo cycles): 10 Hz.
pub const CONDITIONING_PERIOD_NS: u64 = 100_000_000;

/// The inner loop's conditioning at the measured `q` of cycle `k` (after the cycle's answer:
/// an eigen-decomposition or a Cholesky factor of the chain's size, on preallocated storage).
fn publish_conditioning(
    c: &mut control::conditioning::Conditioning,
    out: &mut bus::Publisher<InnerLoopConditioning>,
    chain: &model::SerialChain,
    inner: &control::motion::MotionController,
    q: &[f64],
    k: u64,
    torque: bool,
) {
    let Ok((cond_mass, cond_model, manipulability)) = c.of(chain, inner, q) else {
        return;
    };
    let n = q.len().min(bus::MAX_JOINTS);
    let mut m = InnerLoopConditioning {
        header: bus::Header::new(k, bus::monotonic_ns(), true),
        n: n as u32,
        mode: if torque {
            JointCommand::MODE_TORQUE
        } else {
            JointCommand::MODE_POSITION
        },
        cond_mass,
        cond_model,
        manipulability,
        ..InnerLoopConditioning::default()
    };
    m.q[..n].copy_from_slice(&q[..n]);
    if m.all_finite() {
        let _ = out.publish(&m);
    }
}

/// The servo process of `plan`, until `stop`. Between receiving a measurement and answering it
/// the servo does only the control step (its inputs are the newest supervisor word and
/// reference); the robot state, its status, the heartbeat and the logs come after the answer
/// (in lockstep the state goes out before the reference of an admittance cycle, which is computed
/// from it: there is no clock to hurry for).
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
    let mut feed = ReferenceFeed::open(
        link.pace(),
        sp.admittance_ratio,
        sp.admittance_trigger,
        &cell,
    )?;
    let mut references = cell.subscriber().on_bus(Process::Servo)?;
    let mut supervisor = cell
        .subscriber::<SupervisorCommand>()
        .on_bus(Process::Servo)?;
    let mut states = cell.publisher::<RobotState>().on_bus(Process::Servo)?;
    let mut status = StatusOut {
        publisher: cell.publisher().on_bus(Process::Servo)?,
        answer: rt::Histogram::new(),
        last: None,
        last_sent: None,
        last_measurement_ns: None,
        timeout_ns: (5 * sp.period_ns).max(20_000_000),
    };
    let mut beat = Beat::new(&cell, Process::Servo)?;
    let period_ns = sp.period_ns;
    let dt = period_ns as f64 * 1e-9;
    let torque = sp.inner.is_torque();
    let mut last_run_ns: Option<u64> = None;
    let mut reference: Option<CompliantReference> = None;
    let mut pose_data = model::ChainData::new(chain);
    // the inner loop's conditioning, every CONDITIONING_PERIOD_NS of servo cycles, after the
    // answer (docs/controllers.md)
    let mut conditioning = control::conditioning::Conditioning::new(chain);
    let mut conditioning_out = cell
        .publisher::<InnerLoopConditioning>()
        .on_bus(Process::Servo)?;
    let conditioning_every = (CONDITIONING_PERIOD_NS / period_ns.max(1)).max(1);
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!("servo: {} at {} Hz", chain.name(), sp.rate_hz);
    while !stop.load(Ordering::Relaxed) {
        // the measurement of this cycle
        let m = match link.receive() {
            Ok(Received::Measurement(m)) => m,
            Ok(Received::Refused) => {
                // nothing is sent on a measurement that cannot be trusted (the link answered it
                // with nothing)
                status.send(
                    RobotState::HOLDING,
                    Some(ServoStatus::HOLD_MEASUREMENT_REFUSED),
                    &link.status(),
                );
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
                let measured = link.has_measured();
                let hold = status.waiting(bus::monotonic_ns(), measured);
                status.send(core.mode() as u32, hold, &link.status());
                let waiting = if measured {
                    Heartbeat::HOLDING
                } else {
                    Heartbeat::STARTING
                };
                beat.send(waiting, link.cycle_stats(), false);
                continue;
            }
        };
        let received_ns = bus::monotonic_ns();
        let q = &m.joints.q[..n];
        let k = m.joints.header.sequence;
        if let Ok(Some(s)) = supervisor.latest() {
            if s.command == SupervisorCommand::RUN && s.header.is_valid() {
                last_run_ns = Some(s.header.timestamp_ns);
            } else {
                last_run_ns = None;
            }
        }
        let supervised =
            last_run_ns.is_some_and(|t| received_ns.saturating_sub(t) <= sp.supervisor_timeout_ns);
        // the state of this measurement, as the core was before the step
        let mut state = RobotState {
            n: n as u32,
            mode: core.mode() as u32,
            ..RobotState::default()
        };
        state.q[..n].copy_from_slice(q);
        state.qd[..n].copy_from_slice(core.filtered().1);
        state.header = bus::Header::new(k, received_ns, true);
        let mut publish_state = |state: &mut RobotState, cycle: CycleStats| {
            // the pose at this measurement (the core's is of the last cycle), in both modes
            if let Ok(x) = model::kinematics::forward_kinematics(chain, &mut pose_data, q) {
                state.pose = x.to_array();
            }
            state.cycle = cycle;
            let _ = states.publish(state);
        };
        let stats = link.cycle_stats();
        let state_out = feed.take(k, &mut references, &mut reference, || {
            publish_state(&mut state, stats);
        });
        let input_reference = reference.map(|r| {
            let age_ns = feed.age_ns(&r, k, received_ns, period_ns);
            // x_c is a pose, checked as one; a reference whose x_c is not is not followed
            let x = UnitDualQuat::try_from_array(&r.x);
            let fresh =
                r.header.is_valid() && r.all_finite() && x.is_ok() && age_ns <= r.valid_for_ns;
            let traj = PoseTrajectory {
                x: x.unwrap_or(UnitDualQuat::IDENTITY),
                dx: DualQuat::from_array(&r.dx),
                ddx: DualQuat::from_array(&r.ddx),
            };
            // advanced from when it was computed to this measurement along its own dx_c and
            // ddx_c, by its age (in lockstep whole servo periods), never beyond its horizon
            // (docs/math.md, the reference's extrapolation)
            let traj = if fresh {
                traj.advanced_within(age_ns as f64 * 1e-9, r.valid_for_ns as f64 * 1e-9)
            } else {
                traj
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
                header: bus::Header::new(k, 0, true),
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
        if let Some(c) = &mut command {
            c.header.timestamp_ns = bus::monotonic_ns();
            if core.mode() == ServoMode::Tracking {
                c.reference_stamp_ns = reference.map_or(0, |r| r.header.timestamp_ns);
            }
        }
        // the answer. Non-finite numbers never reach the robot: without a command, the link
        // answers with nothing (the robot keeps the position it commands itself)
        let answered = link.answer(command.as_ref().filter(|c| c.all_finite()));
        status
            .answer
            .record(bus::monotonic_ns().saturating_sub(received_ns));
        // after the answer: the state, the status, the heartbeat, the logs
        if !state_out {
            publish_state(&mut state, stats);
        }
        if k % conditioning_every == 0 {
            publish_conditioning(
                &mut conditioning,
                &mut conditioning_out,
                chain,
                core.inner(),
                q,
                k,
                torque,
            );
        }
        status.last_measurement_ns = Some(received_ns);
        status.send(
            core.mode() as u32,
            Some(hold_code(core.mode(), core.hold_cause())),
            &link.status(),
        );
        if let Err(e) = answered {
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
