//! The supervisor process: the safety policy of [`crate::supervisor`] over the cell's topics
//! (`docs/safety.md`): each cycle what every watched topic said goes to the core, and its verdict
//! goes out as the servo's command and the cell's status. The status also says when the servo
//! holds by itself while the verdict runs (`servo/status`, [`crate::supervisor::status`]); the
//! command does not change for it.

use std::sync::atomic::{AtomicBool, Ordering};

use bus::{
    AdmittanceEnergy, AdmittanceGainsInForce, Cell, CellStatus, CompliantReference, CycleStats,
    FtSample, Heartbeat, OperatorCommand, Process, RobotState, ServoStatus, SupervisorCommand,
    WrenchState,
};
use dq::UnitDualQuat;

use super::ProcessError;
use crate::plan::Plan;
use crate::shell::{Beat, OnBus, cycle_stats, periodic_loop};
use crate::supervisor::{
    HoldReason, Observer, SERVO_WORD_GRACE_S, ServoWatch, SupervisorCore, Verdict, Watched,
    status_of, status_text,
};

/// The supervisor process of `plan`, until `stop`.
pub fn run_supervisor(plan: &Plan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let sp = &plan.supervisor;
    let n = plan.chain.dof();
    let mut core = SupervisorCore::new(&sp.required)
        .with_limits(sp.limits.clone())
        .with_reactions(sp.reactions)
        .with_gain_change_energy(sp.gain_change_energy_j);
    let p = Process::Supervisor;
    let cell = Cell::open(&plan.name, p).on_bus(p)?;
    let mut beats = cell.subscriber::<Heartbeat>().on_bus(p)?;
    let mut states = cell.subscriber::<RobotState>().on_bus(p)?;
    let mut references = cell.subscriber::<CompliantReference>().on_bus(p)?;
    let mut wrenches = cell.subscriber::<WrenchState>().on_bus(p)?;
    let mut raw = cell.subscriber::<FtSample>().on_bus(p)?;
    let mut energies = cell.subscriber::<AdmittanceEnergy>().on_bus(p)?;
    let mut gains = cell.subscriber::<AdmittanceGainsInForce>().on_bus(p)?;
    let mut operator = cell.subscriber::<OperatorCommand>().on_bus(p)?;
    let mut servo_status = cell.subscriber::<ServoStatus>().on_bus(p)?;
    let mut commands = cell.publisher::<SupervisorCommand>().on_bus(p)?;
    let mut status = cell.publisher::<CellStatus>().on_bus(p)?;
    let mut beat = Beat::new(&cell, p)?;
    let topic_deadline = sp.topic_deadline_s;
    let mut lp = periodic_loop(sp.period_ns, "supervisor")?;
    let origin = std::time::Instant::now();
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    let mut observe = Observer::new(sp.servo_period_s);
    // the servo's own hold, once it has had two of this loop's cycles and a margin to take a
    // new word
    let period_s = sp.period_ns as f64 * 1e-9;
    let mut servo_watch = ServoWatch::new(SERVO_WORD_GRACE_S + 2.0 * period_s, topic_deadline);
    let mut last_text = String::new();
    // the newest timestamp of each watched topic, once it has spoken
    let mut seen_ns: [Option<u64>; 5] = [None; 5];
    while !stop.load(Ordering::Relaxed) {
        lp.wait();
        let t = origin.elapsed().as_secs_f64();
        let now_ns = bus::monotonic_ns();
        let _ = beats.for_each(|h| {
            let p = crate::supervisor::Process::from_u32(h.process);
            if let Some(p) = p
                && h.state != Heartbeat::STOPPING
            {
                core.heartbeat(p, t);
            }
        });
        let _ = operator.for_each(|c| match c.command {
            OperatorCommand::HOLD => core.operator_hold(true),
            OperatorCommand::RESUME => core.operator_hold(false),
            OperatorCommand::RESET => core.reset(),
            _ => {}
        });
        // the robot's state: limits, then the end-effector's speed against the last cycle's
        let mut finite = true;
        let mut newest_state = None;
        let _ = states.for_each(|s| {
            finite &= s.all_finite();
            newest_state = Some(*s);
        });
        if !finite {
            core.not_finite(Watched::State as u32);
        } else if let Some(s) = newest_state
            && s.n as usize == n
        {
            seen_ns[0] = Some(s.header.timestamp_ns);
            if s.mode != RobotState::STARTING {
                // a pose that is not one cannot be checked against the workspace: the same
                // reaction as a value that is not finite
                match UnitDualQuat::try_from_array(&s.pose) {
                    Ok(x) => observe.state(
                        &mut core,
                        s.header.sequence,
                        (&s.q[..n], &s.qd[..n], &s.tau[..n]),
                        &x,
                    ),
                    Err(_) => core.not_finite(Watched::State as u32),
                }
            }
        }
        // the reference: finite, and how far the admittance has bent x_d
        let mut finite = true;
        let mut newest_ref = None;
        let _ = references.for_each(|r| {
            finite &= r.all_finite();
            newest_ref = Some(*r);
        });
        if !finite {
            core.not_finite(Watched::Reference as u32);
        } else if let Some(r) = newest_ref {
            seen_ns[1] = Some(r.header.timestamp_ns);
            servo_watch.reference(r.header.is_valid());
            if r.header.is_valid() {
                match (
                    UnitDualQuat::try_from_array(&r.x),
                    UnitDualQuat::try_from_array(&r.goal),
                ) {
                    (Ok(x_c), Ok(x_d)) => observe.reference(&mut core, &x_c, &x_d),
                    _ => core.not_finite(Watched::Reference as u32),
                }
            }
        }
        // the wrench: magnitude, rate against the last cycle's, samples the pipeline refused
        let mut finite = true;
        let mut newest_wrench = None;
        let _ = wrenches.for_each(|s| {
            finite &= s.all_finite();
            newest_wrench = Some(*s);
        });
        if !finite {
            core.not_finite(Watched::Wrench as u32);
        } else if let Some(w) = newest_wrench {
            seen_ns[2] = Some(w.header.timestamp_ns);
            observe.wrench(
                &mut core,
                w.header.sequence,
                w.header.is_valid(),
                &w.compensated,
                (w.invalid_samples, w.not_finite_samples),
            );
        }
        // the raw samples: finite, and whether the sensor's sequence skipped
        // (a full buffer may have overflowed: the gap to the previous cycle's last sample is then
        // the supervisor's own loss, not the sensor's, and is not counted)
        let mut finite = true;
        observe.raw.begin();
        let _ = raw.for_each(|s| {
            finite &= s.all_finite();
            seen_ns[3] = Some(s.header.timestamp_ns);
            observe.raw.sample(s.sensor_sequence);
        });
        let missing = observe.raw.end(<FtSample as bus::Topic>::SETTINGS.buffer);
        if !finite {
            core.not_finite(Watched::RawWrench as u32);
        }
        core.sequence_gap(Watched::RawWrench, missing);
        // the passivity monitor
        // (the gain changes first: the admittance publishes one before the account that
        // carries its energy jump)
        let _ = gains.for_each(|g| {
            if g.outcome == AdmittanceGainsInForce::APPLIED && g.header.is_valid() {
                core.gain_change(g.started_ns, g.cycle, g.energy_after - g.energy_before);
            }
        });
        let mut newest_energy = None;
        let _ = energies.for_each(|e| newest_energy = Some(*e));
        if let Some(e) = newest_energy {
            seen_ns[4] = Some(e.header.timestamp_ns);
            core.check_energy_at(t, e.generated, e.started_ns, e.header.sequence);
        }
        // freshness of every topic that has spoken
        for (k, ts) in seen_ns.iter().enumerate() {
            if let (Some(ts), Some(topic)) = (ts, Watched::from_u32(k as u32)) {
                let age = now_ns.saturating_sub(*ts) as f64 * 1e-9;
                core.check_fresh(topic, age, topic_deadline);
            }
        }
        let verdict = core.verdict(t);
        // the servo's own word: shown in the status, never in the command
        if let Ok(Some(s)) = servo_status.latest() {
            servo_watch.servo(&s);
        }
        let servo_hold = servo_watch.hold(&verdict, now_ns);
        let mut cmd = SupervisorCommand {
            command: match verdict {
                Verdict::Run | Verdict::Warn(_) => SupervisorCommand::RUN,
                Verdict::Hold(_) => SupervisorCommand::HOLD,
                Verdict::Stop(_) => SupervisorCommand::STOP,
            },
            ..SupervisorCommand::default()
        };
        let _ = commands.publish_stamped(&mut cmd, true);
        let (state, cause) = status_of(&verdict, servo_hold);
        let mut st = CellStatus {
            state,
            cause: cause.map_or(0, HoldReason::code),
            alive: core.alive_mask(t),
            ..CellStatus::default()
        };
        if let Some((limit, value)) = cause.and_then(HoldReason::limit_value) {
            st.limit = limit;
            st.value = value;
        }
        let text = status_text(&verdict, servo_hold);
        st.set_text(&text);
        if text != last_text {
            match (verdict, servo_hold) {
                (Verdict::Run, None) => tracing::info!("supervisor: {text}"),
                (Verdict::Run, Some(_)) | (Verdict::Warn(_) | Verdict::Hold(_), _) => {
                    tracing::warn!("supervisor: {text}");
                }
                (Verdict::Stop(_), _) => tracing::error!("supervisor: {text}"),
            }
            last_text = text;
        }
        let _ = status.publish_stamped(&mut st, true);
        lp.cycle_done();
        beat.send(
            Heartbeat::RUNNING,
            cycle_stats(&lp.stats().snapshot()),
            false,
        );
    }
    // leaving: tell the servo to hold before going
    let mut cmd = SupervisorCommand {
        command: SupervisorCommand::HOLD,
        ..SupervisorCommand::default()
    };
    let _ = commands.publish_stamped(&mut cmd, true);
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
