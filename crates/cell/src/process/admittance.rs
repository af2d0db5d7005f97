//! The admittance process.

use super::shell::{Beat, cycle_stats, prepare_rt};
#[allow(clippy::wildcard_imports)]
use super::*;

/// The admittance process; with `cell.sensor = "netft"`, its sensor thread reads the Net F/T
/// box and publishes the raw wrench topic that the admittance's loop reads.
pub fn run_admittance(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    if config.cell.sensor != SensorLink::Netft {
        return run_admittance_loop(config_path, config, stop);
    }
    let driver = crate::link::open_netft_driver(config)?;
    let quit = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let sensor = scope.spawn(|| {
            // the sensor's thread runs at the admittance's real-time priority (a starved
            // driver loses records and lets the wrench go stale: the soak on a loaded machine
            // showed both); the policy is per thread, so it is set here
            prepare_rt(
                &config.admittance.rt.loop_config(config.admittance.rate_hz),
                "admittance: Net F/T thread",
            )?;
            crate::link::run_netft_driver(config, driver, &quit)
        });
        let result = run_admittance_loop(config_path, config, stop);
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

fn run_admittance_loop(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let n = chain.dof();
    let pipeline = WrenchPipeline::new(load_wrench(config_path, config)?);
    let mut core = tri!(
        AdmittanceCore::new(
            &chain,
            &config.admittance.law,
            pipeline,
            config.admittance.wrench_timeout_s,
        ),
        "admittance"
    );
    if config.admittance.tare_at_start {
        tri!(core.tare_at_start(), "admittance");
    }
    let cell = tri!(
        Cell::open(&config.cell.name, Process::Admittance),
        "admittance"
    );
    let mut states = tri!(cell.subscriber::<RobotState>(), "admittance");
    let mut ft = tri!(cell.subscriber::<FtSample>(), "admittance");
    let mut goals = tri!(cell.subscriber::<Goal>(), "admittance");
    let mut gains = tri!(cell.subscriber::<AdmittanceGains>(), "admittance");
    let mut operator = tri!(cell.subscriber::<OperatorCommand>(), "admittance");
    let mut references = tri!(cell.publisher::<CompliantReference>(), "admittance");
    let mut wrenches = tri!(cell.publisher::<WrenchState>(), "admittance");
    let mut energies = tri!(cell.publisher::<AdmittanceEnergy>(), "admittance");
    let started_ns = bus::monotonic_ns();
    let goal_limits = config.supervisor.goal_limits();
    let running_law = config.admittance.law.clone();
    let mut beat = Beat::new(&cell, Process::Admittance)?;
    let lockstep = config.cell.lockstep;
    let period_ns = (1e9 / config.admittance.rate_hz).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let horizon_ns = (config.admittance.reference_horizon_s * 1e9).round() as u64;
    let mut lp = if lockstep {
        None
    } else {
        prepare_rt(
            &config.admittance.rt.loop_config(config.admittance.rate_hz),
            "admittance",
        )?;
        Some(tri!(rt::PeriodicLoop::new(period_ns), "admittance"))
    };
    let state_event = if lockstep {
        Some(tri!(cell.listener("state"), "admittance"))
    } else {
        None
    };
    let reference_ready = tri!(cell.notifier("reference"), "admittance");
    let mut samples: Vec<RawSample> = Vec::with_capacity(64);
    let mut last_seq: Option<u64> = None;
    let mut last_state: Option<u64> = None;
    let mut pending_goal: Option<Goal> = None;
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "admittance: {:?} at {} Hz",
        config.admittance.law,
        config.admittance.rate_hz
    );
    let ratio = (config.servo.rate_hz / config.admittance.rate_hz)
        .round()
        .max(1.0) as u64;
    while !stop.load(Ordering::Relaxed) {
        let state = if let Some(lp) = &mut lp {
            lp.wait();
            states.latest().ok().flatten()
        } else {
            let _ = state_event.as_ref().map(|l| l.wait(LOCKSTEP_TIMEOUT));
            let mut newest = None;
            let _ = states.for_each(|s| {
                if s.header.sequence.is_multiple_of(ratio) {
                    newest = Some(*s);
                }
            });
            newest.filter(|s| Some(s.header.sequence) != last_state)
        };
        let Some(state) = state else {
            beat.send(Heartbeat::STARTING, CycleStats::default(), false);
            continue;
        };
        if !(state.all_finite() && state.n as usize == n) {
            beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
            continue;
        }
        last_state = Some(state.header.sequence);
        // goals: validated by the core; a refused one leaves the goal in effect. Before the first
        // cycle there is no goal yet (it starts at the measured pose): a goal already waiting
        // (the topic's history, for a restarted admittance) is kept for after it
        let _ = goals.for_each(|g| pending_goal = Some(*g));
        let starting = core.is_starting();
        if let (Some(g), false, Some(goal)) = (pending_goal, starting, core.goal_mut()) {
            pending_goal = None;
            // within the supervisor's workspace and speeds: refused outside, slowed down
            // when too fast
            let result = if g.kind == Goal::KIND_TARGET {
                goal.move_to_within(&pose_of(&g.x), g.duration_s, &goal_limits)
                    .map(|used| {
                        if used > g.duration_s {
                            tracing::warn!(
                                "admittance: goal slowed down to the speed limits: {used:.2} s \
                                 instead of {:.2} s",
                                g.duration_s
                            );
                        }
                    })
            } else {
                goal.set_sample_within(
                    &pose_of(&g.x),
                    &pose_of(&g.dx),
                    &pose_of(&g.ddx),
                    &goal_limits,
                )
            };
            if let Err(e) = result {
                tracing::warn!("admittance: {e}");
            }
        }
        // a new gain set: validated, refused sets leave the running gains
        let _ = gains.for_each(|g| match gains_of(g, &running_law) {
            Ok(law) => match core.set_gains(&law) {
                Ok(()) => tracing::info!("admittance: new gains: {law:?}"),
                Err(e) => tracing::warn!("admittance: gain set refused: {e}"),
            },
            Err(e) => tracing::warn!("admittance: gain set refused: {e}"),
        });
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
        let _ = ft.for_each(|s| {
            // a sample the sensor flagged (Net F/T status) is not passed on
            if samples.len() < samples.capacity()
                && s.header.is_valid()
                && (!lockstep || s.header.sequence <= state.header.sequence)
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
            x: vec8_of(&out.reference.x.dual_quat()),
            dx: vec8_of(&out.reference.dx),
            ddx: vec8_of(&out.reference.ddx),
            valid_for_ns: horizon_ns,
            goal: vec8_of(&out.desired.x.dual_quat()),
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
        let stats = match &mut lp {
            Some(lp) => {
                lp.cycle_done();
                cycle_stats(&lp.stats().snapshot())
            }
            None => CycleStats::default(),
        };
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

/// The gain set of a message, as the running law's kind (another law is refused).
fn gains_of(
    g: &AdmittanceGains,
    running: &crate::admittance::AdmittanceLaw,
) -> Result<crate::admittance::AdmittanceLaw, String> {
    use crate::admittance::AdmittanceLaw as L;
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
        (k, _) => {
            return Err(format!(
                "law {k} is not the running law ({running:?}); the law is not switched while running"
            ));
        }
    };
    Ok(law)
}
