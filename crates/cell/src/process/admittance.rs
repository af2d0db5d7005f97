//! The admittance process: each cycle (as the cell's pace says), the robot state, the goals,
//! gain sets and operator commands, the raw wrench samples since the last cycle, the admittance
//! core ([`crate::admittance`]), and the compliant reference, the wrench state and the energy
//! account out. With `cell.sensor = "netft"` its sensor thread reads the Net F/T box
//! ([`crate::link::sensor`]); the loop reads the `FtSample` topic either way. While the servo
//! holds (its state's mode, or its `servo/status`), the core keeps x_c at the arm and lets the
//! goal wait ([`AdmittanceCore::set_servo_holding`]).

use std::sync::atomic::{AtomicBool, Ordering};

use bus::cause::GainRefusal;
use bus::{
    AdmittanceEnergy, AdmittanceGains, AdmittanceGainsInForce, Cell, CompliantReference,
    CycleStats, FtSample, Goal, Heartbeat, OperatorCommand, Process, RobotState, ServoStatus,
    WrenchState,
};
use dq::{DualQuat, UnitDualQuat};
use wrench::{RawSample, WrenchPipeline};

use super::{CoreError, ProcessError};
use crate::admittance::{AdmittanceCore, AdmittanceCycle, AdmittanceLaw};
use crate::link::sensor::FT_EVENT;
use crate::link::shm::LOCKSTEP_TIMEOUT;
use crate::link::{open_netft_driver, run_netft_driver};
use crate::plan::{Plan, SensorPlan};
use crate::shell::{Beat, OnBus, cycle_stats, periodic_loop, prepare_rt};
use crate::trigger::{Gate, SensorGate, Trigger, lockstep_cycle};

/// The admittance process of `plan`, until `stop`; with a Net F/T sensor, its driver's thread
/// beside the loop.
pub fn run_admittance(plan: &Plan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let SensorPlan::Netft(nf) = &plan.sensor else {
        return run_admittance_loop(plan, stop);
    };
    let driver = open_netft_driver(nf)?;
    let quit = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let sensor = scope.spawn(|| {
            // the sensor's thread runs at the admittance's real-time priority (a starved
            // driver loses records and lets the wrench go stale: the soak on a loaded machine
            // showed both); the policy is per thread, so it is set here
            prepare_rt(&plan.admittance.rt, "admittance: Net F/T thread")?;
            run_netft_driver(&plan.name, nf, driver, &quit)
        });
        let result = run_admittance_loop(plan, stop);
        quit.store(true, Ordering::Relaxed);
        match sensor.join() {
            Ok(Ok(st)) => tracing::info!(
                "admittance: Net F/T: {} samples, {} missing in {} gaps, {} out of order, {} \
                 malformed, {} foreign, {} flagged",
                st.yielded,
                st.missing,
                st.gaps,
                st.out_of_order,
                st.malformed,
                st.foreign,
                st.status_flagged
            ),
            Ok(Err(e)) => tracing::error!("admittance: {e}"),
            Err(_) => tracing::error!("admittance: the Net F/T thread ended abnormally"),
        }
        result
    })
}

/// The admittance's pace (`admittance.trigger`, [`crate::trigger`]): its own periodic loop
/// (the timer), the F/T samples' arrival (the sensor), or, in lockstep, the servo's state
/// events (an admittance cycle on the servo cycles [`crate::trigger::lockstep_cycle`] says, each
/// state once, and only the F/T samples of cycles up to it).
// one value per process, made once
#[allow(clippy::large_enum_variant)]
enum Pace {
    Periodic(rt::PeriodicLoop),
    /// Real time, woken by the `ft` event: a cycle when [`SensorGate`] says so.
    Sensor {
        ft_event: bus::Listener,
        gate: SensorGate,
        stats: rt::CycleStatistics,
        woke_ns: Option<u64>,
    },
    Lockstep {
        state_event: bus::Listener,
        ratio: u64,
        trigger: Trigger,
    },
}

struct StateFeed {
    pace: Pace,
    last_state: Option<u64>,
    /// With the sensor trigger: the F/T samples taken off the topic while waiting (to see
    /// which arrived) and not yet handed to a cycle (in lockstep, those of later cycles).
    held: Vec<FtSample>,
}

impl StateFeed {
    /// The F/T samples on the topic into `held` (the oldest dropped when it is full); returns
    /// the newest one's sensor sequence and stamp.
    fn hold(held: &mut Vec<FtSample>, ft: &mut bus::Subscriber<FtSample>) -> Option<(u64, u64)> {
        let mut newest = None;
        let _ = ft.for_each(|s| {
            if held.len() == held.capacity() && !held.is_empty() {
                held.remove(0);
            }
            held.push(*s);
            newest = Some((s.sensor_sequence, s.header.timestamp_ns));
        });
        newest
    }

    /// The robot state to run this cycle on, waiting as the pace says.
    fn next(
        &mut self,
        states: &mut bus::Subscriber<RobotState>,
        ft: &mut bus::Subscriber<FtSample>,
    ) -> Option<RobotState> {
        match &mut self.pace {
            Pace::Periodic(lp) => {
                lp.wait();
                states.latest().ok().flatten()
            }
            Pace::Sensor {
                ft_event,
                gate,
                stats,
                woke_ns,
            } => {
                loop {
                    let newest = StateFeed::hold(&mut self.held, ft);
                    let now = bus::monotonic_ns();
                    match gate.decide(now, newest.map(|n| n.0)) {
                        Gate::Sample => {
                            // lateness: from the sample's publication to this wake
                            let stamp = newest.map_or(now, |n| n.1);
                            stats.record_wake(now.saturating_sub(stamp), 0);
                            break;
                        }
                        Gate::Silent => {
                            // a cycle without a sample counts as an overrun
                            stats.record_wake(0, 1);
                            break;
                        }
                        Gate::Wait { until_ns } => {
                            let left =
                                std::time::Duration::from_nanos(until_ns.saturating_sub(now));
                            if ft_event.wait(left).is_err() {
                                // interrupted (a signal) or broken: no busy loop until the
                                // silent cycle
                                std::thread::sleep(left.min(std::time::Duration::from_millis(1)));
                            }
                        }
                    }
                }
                *woke_ns = Some(bus::monotonic_ns());
                states.latest().ok().flatten()
            }
            Pace::Lockstep {
                state_event,
                ratio,
                trigger,
            } => {
                let _ = state_event.wait(LOCKSTEP_TIMEOUT);
                if matches!(trigger, Trigger::Sensor { .. }) {
                    let _ = StateFeed::hold(&mut self.held, ft);
                }
                let held = &self.held;
                let mut newest = None;
                let _ = states.for_each(|s| {
                    let k = s.header.sequence;
                    // the sample published with measurement k, if one was
                    let sample = held
                        .iter()
                        .rev()
                        .find(|f| f.header.sequence == k)
                        .map(|f| f.sensor_sequence);
                    if lockstep_cycle(*trigger, *ratio, k, sample) {
                        newest = Some(*s);
                    }
                });
                newest.filter(|s| Some(s.header.sequence) != self.last_state)
            }
        }
    }

    /// The F/T samples of the cycle of `state`, each to `f`: in lockstep those of cycles up to
    /// it (with the timer the later ones are dropped, as they always were; with the sensor they
    /// wait for their cycle), in real time all that came.
    fn take_samples(
        &mut self,
        ft: &mut bus::Subscriber<FtSample>,
        state: &RobotState,
        mut f: impl FnMut(&FtSample),
    ) {
        let k = state.header.sequence;
        match &self.pace {
            Pace::Periodic(_) => {
                let _ = ft.for_each(|s| f(s));
            }
            Pace::Lockstep {
                trigger: Trigger::Timer,
                ..
            } => {
                let _ = ft.for_each(|s| {
                    if s.header.sequence <= k {
                        f(s);
                    }
                });
            }
            Pace::Sensor { .. } => {
                let _ = StateFeed::hold(&mut self.held, ft);
                for s in &self.held {
                    f(s);
                }
                self.held.clear();
            }
            Pace::Lockstep { .. } => {
                let _ = StateFeed::hold(&mut self.held, ft);
                self.held.retain(|s| {
                    let now = s.header.sequence <= k;
                    if now {
                        f(s);
                    }
                    !now
                });
            }
        }
    }

    /// The cycle is over: its statistics.
    fn cycle_done(&mut self) -> CycleStats {
        match &mut self.pace {
            Pace::Periodic(lp) => {
                lp.cycle_done();
                cycle_stats(&lp.stats().snapshot())
            }
            Pace::Sensor { stats, woke_ns, .. } => {
                if let Some(w) = woke_ns.take() {
                    stats.record_compute(bus::monotonic_ns().saturating_sub(w));
                }
                cycle_stats(&stats.snapshot())
            }
            Pace::Lockstep { .. } => CycleStats::default(),
        }
    }
}

/// Whether the servo holds at `state`: its mode (the mode before that cycle's step), or its
/// status when that is newer than the state (published after a later step) and says it holds.
fn servo_holds(state: &RobotState, status: Option<&ServoStatus>) -> bool {
    state.mode == RobotState::HOLDING
        || status.is_some_and(|s| {
            s.header.is_valid()
                && s.header.timestamp_ns >= state.header.timestamp_ns
                && s.hold != ServoStatus::TRACKING
        })
}

fn run_admittance_loop(plan: &Plan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let ap = &plan.admittance;
    let chain = &plan.chain;
    let n = chain.dof();
    let core_error = |source| ProcessError::Core {
        process: Process::Admittance,
        source,
    };
    let mut core = AdmittanceCore::new(
        chain,
        &ap.law,
        WrenchPipeline::new(ap.wrench.clone()),
        ap.wrench_timeout_s,
    )
    .map_err(|e| core_error(CoreError::Admittance(e)))?;
    if ap.tare_at_start {
        core.tare_at_start()
            .map_err(|e| core_error(CoreError::Tare(e)))?;
    }
    let p = Process::Admittance;
    let cell = Cell::open(&plan.name, p).on_bus(p)?;
    let mut states = cell.subscriber::<RobotState>().on_bus(p)?;
    let mut ft = cell.subscriber::<FtSample>().on_bus(p)?;
    let mut goals = cell.subscriber::<Goal>().on_bus(p)?;
    let mut gains = cell.subscriber::<AdmittanceGains>().on_bus(p)?;
    let mut operator = cell.subscriber::<OperatorCommand>().on_bus(p)?;
    let mut servo_status = cell.subscriber::<ServoStatus>().on_bus(p)?;
    let mut servo_word: Option<ServoStatus> = None;
    let mut held = false;
    let mut references = cell.publisher::<CompliantReference>().on_bus(p)?;
    let mut wrenches = cell.publisher::<WrenchState>().on_bus(p)?;
    let mut energies = cell.publisher::<AdmittanceEnergy>().on_bus(p)?;
    let mut in_force = cell.publisher::<AdmittanceGainsInForce>().on_bus(p)?;
    let started_ns = bus::monotonic_ns();
    let goal_limits = ap.goal_limits;
    let mut running_law = ap.law.clone();
    let mut answers = GainAnswers {
        sequence: 0,
        period_ns: ap.period_ns,
        started_ns,
        last_ns: 0,
    };
    let e0 = core.law_energy();
    answers.publish(
        &mut in_force,
        &running_law,
        AdmittanceGainsInForce::START,
        None,
        (0, 0, 0),
        (e0, e0),
        "",
    );
    let mut beat = Beat::new(&cell, p)?;
    let dt = ap.period_ns as f64 * 1e-9;
    let mut pace = StateFeed {
        pace: match (plan.robot.is_lockstep(), ap.trigger) {
            (true, trigger) => Pace::Lockstep {
                state_event: cell.listener("state").on_bus(p)?,
                ratio: ap.servo_ratio,
                trigger,
            },
            (false, Trigger::Timer) => {
                prepare_rt(&ap.rt, "admittance")?;
                Pace::Periodic(periodic_loop(ap.period_ns, "admittance")?)
            }
            (false, Trigger::Sensor { every }) => {
                prepare_rt(&ap.rt, "admittance")?;
                Pace::Sensor {
                    ft_event: cell.listener(FT_EVENT).on_bus(p)?,
                    gate: SensorGate::new(every, ap.period_ns, bus::monotonic_ns()),
                    stats: rt::CycleStatistics::new(),
                    woke_ns: None,
                }
            }
        },
        last_state: None,
        held: Vec::with_capacity(64),
    };
    let reference_ready = cell.notifier("reference").on_bus(p)?;
    let mut samples: Vec<RawSample> = Vec::with_capacity(64);
    let mut last_seq: Option<u64> = None;
    let mut pending_goal: Option<Goal> = None;
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    match ap.trigger {
        Trigger::Timer => tracing::info!("admittance: {:?} at {} Hz", ap.law, ap.rate_hz),
        Trigger::Sensor { every } => tracing::info!(
            "admittance: {:?} on the F/T samples, every {every} ({} Hz at most)",
            ap.law,
            1e9 / ap.period_ns as f64
        ),
    }
    while !stop.load(Ordering::Relaxed) {
        let state = pace.next(&mut states, &mut ft);
        let Some(state) = state else {
            beat.send(Heartbeat::STARTING, CycleStats::default(), false);
            continue;
        };
        if !(state.all_finite() && state.n as usize == n) {
            beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
            continue;
        }
        pace.last_state = Some(state.header.sequence);
        // goals: validated by the core; a refused one leaves the goal in effect. Before the first
        // cycle there is no goal yet (it starts at the measured pose): a goal already waiting
        // (the topic's history, for a restarted admittance) is kept for after it
        let _ = goals.for_each(|g| pending_goal = Some(*g));
        let starting = core.is_starting();
        if let (Some(g), false, Some(goal)) = (pending_goal, starting, core.goal_mut()) {
            pending_goal = None;
            // within the supervisor's workspace and speeds: refused outside, slowed down
            // when too fast
            // the goal's pose is a pose, checked as one (refused with the reason otherwise)
            let result = match UnitDualQuat::try_from_array(&g.x) {
                Err(e) => Err(GoalRefused::NotAPose(e)),
                Ok(x) if g.kind == Goal::KIND_TARGET => goal
                    .move_to_within(&x.dual_quat(), g.duration_s, &goal_limits)
                    .map(|used| {
                        if used > g.duration_s {
                            tracing::warn!(
                                "admittance: goal slowed down to the speed limits: {used:.2} s \
                                 instead of {:.2} s",
                                g.duration_s
                            );
                        }
                    })
                    .map_err(GoalRefused::Goal),
                Ok(x) => goal
                    .set_sample_within(
                        &x.dual_quat(),
                        &DualQuat::from_array(&g.dx),
                        &DualQuat::from_array(&g.ddx),
                        &goal_limits,
                    )
                    .map_err(GoalRefused::Goal),
            };
            if let Err(e) = result {
                tracing::warn!("admittance: {e}");
            }
        }
        // a new gain set: validated (the running law's, positive definite, within the
        // supervisor's bounds, a finite energy), refused sets leave the running gains; each is
        // answered on admittance/gains_in_force, from this cycle on
        let cycle = state.header.sequence;
        let _ = gains.for_each(|g| {
            if !g.header.is_valid() {
                return;
            }
            let request = (g.header.sequence, g.header.timestamp_ns, cycle);
            let before = core.law_energy();
            match apply_gains(g, &running_law, &ap.gain_bounds, &mut core) {
                Ok(law) => {
                    tracing::info!("admittance: new gains: {law:?}");
                    running_law = law;
                    let after = core.law_energy();
                    answers.publish(
                        &mut in_force,
                        &running_law,
                        AdmittanceGainsInForce::APPLIED,
                        None,
                        request,
                        (before, after),
                        "",
                    );
                }
                Err((cause, why)) => {
                    tracing::warn!("admittance: gain set refused: {why}");
                    answers.publish(
                        &mut in_force,
                        &running_law,
                        AdmittanceGainsInForce::REFUSED,
                        Some(cause),
                        request,
                        (before, before),
                        &why,
                    );
                }
            }
        });
        // a late reader (`cellctl gains --show`, `status`, a recorder) gets the topic's last
        // value when the publisher acts: every 25th cycle (50 ms at 500 Hz), and the gains
        // said again once a second
        if cycle % 50 == 0 {
            let _ = in_force.update_connections();
        }
        let now_ns = bus::monotonic_ns();
        if now_ns.saturating_sub(answers.last_ns) >= 1_000_000_000 {
            let e = core.law_energy();
            answers.publish(
                &mut in_force,
                &running_law,
                AdmittanceGainsInForce::PERIODIC,
                None,
                (0, 0, cycle),
                (e, e),
                "",
            );
        }
        // an operator's tare or tool change (validated by the pipeline)
        let _ = operator.for_each(|c| match c.command {
            OperatorCommand::TARE => match core.pipeline_mut().tare() {
                Ok(()) => tracing::info!("admittance: taring"),
                Err(e) => tracing::warn!("admittance: tare refused: {e}"),
            },
            OperatorCommand::TOOL => {
                let tool = wrench::ToolParams {
                    mass: c.values[0],
                    center_of_mass: [c.values[1], c.values[2], c.values[3]],
                };
                match core.pipeline_mut().change_tool(&tool) {
                    Ok(()) => tracing::info!("admittance: tool changed: {tool:?}"),
                    Err(e) => tracing::warn!("admittance: tool change refused: {e}"),
                }
            }
            _ => {}
        });
        samples.clear();
        pace.take_samples(&mut ft, &state, |s| {
            // a sample the sensor flagged (Net F/T status) is not passed on
            if samples.len() < samples.capacity()
                && s.header.is_valid()
                && last_seq.is_none_or(|l| s.sensor_sequence > l)
            {
                samples.push(RawSample {
                    sequence: s.sensor_sequence,
                    wrench: s.wrench,
                });
            }
        });
        if let Some(s) = samples.last() {
            last_seq = Some(s.sequence);
        }
        // while the servo holds, x_c stays at the arm and the goal waits
        if let Ok(Some(s)) = servo_status.latest() {
            servo_word = Some(s);
        }
        let holds = servo_holds(&state, servo_word.as_ref());
        if holds != held {
            held = holds;
            tracing::debug!(
                "admittance: {}",
                if held {
                    "the servo holds: x_c kept at the arm, the goal waits"
                } else {
                    "the servo tracks: the goal goes on"
                }
            );
        }
        core.set_servo_holding(holds);
        let out = match core.step(
            &AdmittanceCycle {
                q: &state.q[..n],
                samples: &samples,
            },
            dt,
        ) {
            Ok(o) => o,
            Err(e) => {
                tracing::warn!("admittance: {e}");
                continue;
            }
        };
        let now_ns = bus::monotonic_ns();
        let r = CompliantReference {
            // stamped with the servo cycle it answers (lockstep counts ages in cycles)
            header: bus::Header::new(state.header.sequence, now_ns, out.valid),
            x: out.reference.x.to_array(),
            dx: out.reference.dx.to_array(),
            ddx: out.reference.ddx.to_array(),
            valid_for_ns: ap.reference_horizon_ns,
            goal: out.desired.x.to_array(),
            wrench_sequence: last_seq.unwrap_or(0),
        };
        if r.all_finite() {
            let _ = references.publish(&r);
        }
        let _ = reference_ready.notify();
        let counts = *core.pipeline().invalid_counts();
        let c = out.compensated.map_or([0.0; 6], |c| c.vec6());
        let w = WrenchState {
            header: bus::Header::new(state.header.sequence, now_ns, out.compensated.is_some()),
            raw: out.raw,
            compensated: c,
            removed: out.compensated.map_or([0.0; 6], |c| c.removed),
            invalid_samples: counts.total(),
            last_error: out.last_error.map_or(0, wrench_error_code),
            not_finite_samples: u32::try_from(counts.not_finite).unwrap_or(u32::MAX),
        };
        let _ = wrenches.publish(&w);
        let e = AdmittanceEnergy {
            header: bus::Header::new(state.header.sequence, now_ns, true),
            energy: out.energy,
            port_power: out.port_power,
            port_work: out.port_work,
            generated: out.generated,
            started_ns,
        };
        if e.all_finite() {
            let _ = energies.publish(&e);
        }
        let stats = pace.cycle_done();
        beat.send(
            if out.valid {
                Heartbeat::RUNNING
            } else {
                Heartbeat::HOLDING
            },
            stats,
            false,
        );
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// `WrenchState.last_error`: 1 frozen sequence, 2 backwards sequence, 3 not finite, 4 beyond
/// the rated range, 5 the pose not finite.
fn wrench_error_code(e: wrench::WrenchStepError) -> u32 {
    use wrench::WrenchStepError as E;
    match e {
        E::SequenceFrozen { .. } => 1,
        E::SequenceBackwards { .. } => 2,
        E::NotFinite { .. } => 3,
        E::OutOfRange { .. } => 4,
        E::PoseNotFinite => 5,
    }
}

/// Why a goal off the topic was not taken (the goal in effect is kept).
#[derive(Debug)]
enum GoalRefused {
    /// Its pose is not a unit dual quaternion within `dq::POSE_TOLERANCE`.
    NotAPose(dq::NotUnitError),
    /// The goal trajectory refused it (outside the workspace, not finite, ...).
    Goal(crate::goal::GoalError),
}

impl core::fmt::Display for GoalRefused {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GoalRefused::NotAPose(e) => write!(f, "goal refused: its pose is not one ({e})"),
            GoalRefused::Goal(e) => write!(f, "{e}"),
        }
    }
}

/// A gain set for another law than the running one (`AdmittanceGains.law`).
#[derive(Debug)]
struct OtherLaw<'a> {
    given: u32,
    running: &'a AdmittanceLaw,
}

impl core::fmt::Display for OtherLaw<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let given = match self.given {
            AdmittanceGains::ACLOG => "aclog".to_string(),
            AdmittanceGains::ACLOG_ONLY => "aclog_only".to_string(),
            AdmittanceGains::ACIM => "acim".to_string(),
            other => format!("number {other}"),
        };
        write!(
            f,
            "law {given} is not the running law, {} (not switched while running)",
            self.running.kind()
        )
    }
}

/// The answers to gain sets (`admittance/gains_in_force`).
struct GainAnswers {
    sequence: u64,
    period_ns: u64,
    started_ns: u64,
    last_ns: u64,
}

impl GainAnswers {
    /// Publishes `law` as in force with `outcome`; `request` is `(sequence, stamp, cycle)`,
    /// `energy` the law's stored energy before and after.
    #[allow(clippy::too_many_arguments)]
    fn publish(
        &mut self,
        out: &mut bus::Publisher<AdmittanceGainsInForce>,
        law: &AdmittanceLaw,
        outcome: u32,
        cause: Option<GainRefusal>,
        request: (u64, u64, u64),
        energy: (f64, f64),
        why: &str,
    ) {
        self.sequence += 1;
        let now_ns = bus::monotonic_ns();
        let (kind, inertia, damping, stiffness) = message_gains(law);
        let mut m = AdmittanceGainsInForce {
            header: bus::Header::new(self.sequence, now_ns, true),
            request_sequence: request.0,
            request_stamp_ns: request.1,
            outcome,
            cause: cause.map_or(0, GainRefusal::code),
            law: kind,
            inertia,
            damping,
            stiffness,
            period_ns: self.period_ns,
            cycle: request.2,
            started_ns: self.started_ns,
            energy_before: energy.0,
            energy_after: energy.1,
            ..AdmittanceGainsInForce::default()
        };
        m.set_text(why);
        if m.all_finite() {
            let _ = out.publish(&m);
        } else {
            // a non-finite energy is not published (the gains are said without it)
            m.energy_before = 0.0;
            m.energy_after = 0.0;
            let _ = out.publish(&m);
        }
        self.last_ns = now_ns;
    }
}

/// A law's gains as the messages carry them: `(law, inertia, damping, stiffness)`.
fn message_gains(law: &AdmittanceLaw) -> (u32, [f64; 6], [f64; 6], [f64; 6]) {
    let (inertia, damping, stiffness) = law.diagonals();
    let kind = match law.kind() {
        control::admittance::AdmittanceKind::AcLog => AdmittanceGains::ACLOG,
        control::admittance::AdmittanceKind::AcLogOnly => AdmittanceGains::ACLOG_ONLY,
        control::admittance::AdmittanceKind::AcIm => AdmittanceGains::ACIM,
    };
    (kind, inertia, damping, stiffness)
}

/// A gain set off the bus, checked and applied: the running law's kind, positive definite,
/// within `bounds`, a finite energy; the cause and the words otherwise (nothing changed).
fn apply_gains(
    g: &AdmittanceGains,
    running: &AdmittanceLaw,
    bounds: &control::admittance::GainBounds,
    core: &mut AdmittanceCore,
) -> Result<AdmittanceLaw, (GainRefusal, String)> {
    use control::admittance::AdmittanceGainError as E;
    let law = gains_of(g, running).map_err(|e| (GainRefusal::NotTheRunningLaw, e.to_string()))?;
    control::admittance::AdmittanceController::new(&law)
        .map_err(|e| (GainRefusal::NotPositiveDefinite, e.to_string()))?;
    bounds
        .check(&law)
        .map_err(|e| (GainRefusal::OutOfBounds, e.to_string()))?;
    core.set_gains(&law).map_err(|e| {
        let cause = match e {
            E::Law(_) => GainRefusal::NotPositiveDefinite,
            E::OtherLaw { .. } => GainRefusal::NotTheRunningLaw,
            E::NonFiniteEnergy => GainRefusal::EnergyNotFinite,
        };
        (cause, e.to_string())
    })?;
    Ok(law)
}

/// The gain set of a message, as the running law's kind (another law is refused).
fn gains_of<'a>(
    g: &AdmittanceGains,
    running: &'a AdmittanceLaw,
) -> Result<AdmittanceLaw, OtherLaw<'a>> {
    use AdmittanceLaw as L;
    let rot = [g.stiffness[0], g.stiffness[1], g.stiffness[2]];
    let trans = [g.stiffness[3], g.stiffness[4], g.stiffness[5]];
    let law = match (g.law, running) {
        (AdmittanceGains::ACLOG, L::Aclog { .. }) => L::Aclog {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        (AdmittanceGains::ACLOG_ONLY, L::AclogOnly { .. }) => L::AclogOnly {
            inertia: g.inertia,
            damping: g.damping,
            stiffness: g.stiffness,
        },
        (AdmittanceGains::ACIM, L::Acim { .. }) => L::Acim {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        (given, _) => return Err(OtherLaw { given, running }),
    };
    Ok(law)
}
