//! The servo process.

use super::shell::{Beat, cycle_stats, prepare_rt};
#[allow(clippy::wildcard_imports)]
use super::*;

/// The servo process.
pub fn run_servo(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let n = chain.dof();
    let mut core = tri!(
        ServoCore::new(
            &chain,
            &config.servo.inner,
            config.servo.filter_alpha,
            config.servo.hold_deceleration,
        )
        .and_then(|c| c.with_hold_time(config.servo.hold_time_s)),
        "servo"
    );
    let cell = tri!(Cell::open(&config.cell.name, Process::Servo), "servo");
    // the robot link: FRI (the servo publishes what it measures, for the cell's observers) or
    // the simulator's topics
    let over_fri = config.cell.link == Link::Fri;
    let mut fri = if over_fri {
        prepare_rt(&config.servo.rt.loop_config(config.servo.rate_hz), "servo")?;
        let f = FriServo::open(config, &chain, FRI_RECEIVE_TIMEOUT)?;
        tracing::info!(
            "servo: FRI on {}, accepting the cabinet {} only",
            f.local_addr()
                .map_or_else(|| "?".to_string(), |a| a.to_string()),
            config.fri.as_ref().map_or("?", |f| f.cabinet.as_str())
        );
        Some(f)
    } else {
        None
    };
    let mut measured = if over_fri {
        Some(tri!(cell.publisher::<JointMeasurement>(), "servo"))
    } else {
        None
    };
    let mut measurements = tri!(cell.subscriber::<JointMeasurement>(), "servo");
    let mut fri_stats = rt::CycleStatistics::new();
    let mut last_rx_ns: Option<u64> = None;
    let mut references = tri!(cell.subscriber::<CompliantReference>(), "servo");
    let mut supervisor = tri!(cell.subscriber::<SupervisorCommand>(), "servo");
    let mut commands = tri!(cell.publisher::<JointCommand>(), "servo");
    let mut states = tri!(cell.publisher::<RobotState>(), "servo");
    let mut beat = Beat::new(&cell, Process::Servo)?;
    let period_ns = (1e9 / config.servo.rate_hz).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let ratio = (config.servo.rate_hz / config.admittance.rate_hz)
        .round()
        .max(1.0) as u64;
    let supervisor_timeout_ns = (config.servo.supervisor_timeout_s * 1e9) as u64;
    let lockstep = config.cell.lockstep;
    let mut last_run_ns: Option<u64> = None;
    let mut reference: Option<CompliantReference> = None;
    let torque = config.servo.inner.is_torque();
    // real time: the periodic loop; lockstep: the simulator's beat; FRI: the cabinet's
    let mut lp = if lockstep || over_fri {
        None
    } else {
        prepare_rt(&config.servo.rt.loop_config(config.servo.rate_hz), "servo")?;
        Some(tri!(rt::PeriodicLoop::new(period_ns), "servo"))
    };
    // every wake of the periodic loop, for a benchmark (docs/performance.md)
    let mut trace = match (&lp, std::env::var_os(SERVO_TRACE_ENV)) {
        (Some(_), Some(path)) => {
            let capacity = (config.servo.rate_hz * SERVO_TRACE_S) as usize;
            tracing::info!(
                "servo: tracing up to {capacity} wakes into {} ({SERVO_TRACE_ENV})",
                path.to_string_lossy()
            );
            Some((path, rt::WakeTrace::with_capacity(capacity)))
        }
        _ => None,
    };
    let measurement_event = if lockstep {
        Some(tri!(cell.listener("measurement"), "servo"))
    } else {
        None
    };
    let command_ready = tri!(cell.notifier("command"), "servo");
    let state_ready = tri!(cell.notifier("state"), "servo");
    let reference_event = if lockstep {
        Some(tri!(cell.listener("reference"), "servo"))
    } else {
        None
    };
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!("servo: {} at {} Hz", chain.name(), config.servo.rate_hz);
    let mut last_k: Option<u64> = None;
    let mut last_command: Option<JointCommand> = None;
    let mut pose_data = model::ChainData::new(&chain);
    while !stop.load(Ordering::Relaxed) {
        // the measurement of this cycle
        let mut link_hold: Option<[f64; 7]> = None;
        let mut robot_commanded: Option<[f64; 7]> = None;
        let m = if let Some(f) = &mut fri {
            let got = match f.receive() {
                Ok(g) => g,
                Err(e) => {
                    tracing::warn!("servo: {e}");
                    None
                }
            };
            let Some(fm) = got else {
                beat.send(
                    if f.cycles == 0 {
                        Heartbeat::STARTING
                    } else {
                        Heartbeat::HOLDING
                    },
                    cycle_stats(&fri_stats.snapshot()),
                    false,
                );
                continue;
            };
            let now = bus::monotonic_ns();
            if let Some(prev) = last_rx_ns {
                // lateness: how much later than one cycle after the previous measurement it
                // came; a gap of whole cycles counts the measurements missed
                let gap = now.saturating_sub(prev);
                let cycles = (gap + period_ns / 2) / period_ns.max(1);
                fri_stats.record_wake(gap.saturating_sub(period_ns), cycles.saturating_sub(1));
            }
            last_rx_ns = Some(now);
            if !fm.may_command {
                link_hold = Some(fm.commanded);
            }
            robot_commanded = Some(fm.commanded);
            let mut jm = JointMeasurement {
                header: bus::Header::new(f.cycles, now, true),
                n: n as u32,
                command_sequence: f.cycles.saturating_sub(1),
                ..JointMeasurement::default()
            };
            jm.q[..n].copy_from_slice(&fm.q[..n]);
            jm.tau[..n].copy_from_slice(&fm.tau[..n]);
            if let Some(p) = &mut measured {
                let _ = p.publish(&jm);
            }
            Some(jm)
        } else if let Some(lp) = &mut lp {
            let wake = lp.wait();
            if let Some((_, t)) = &mut trace {
                t.record(&wake);
            }
            match measurements.latest() {
                Ok(Some(m)) => Some(m),
                _ => None,
            }
        } else {
            let ev = measurement_event.as_ref();
            let _ = ev.map(|l| l.wait(LOCKSTEP_TIMEOUT));
            let mut newest = None;
            let _ = measurements.for_each(|m| newest = Some(*m));
            if newest.is_none() {
                let _ = states.update_connections();
            }
            if let (Some(m), Some(c)) = (&newest, &last_command)
                && Some(m.header.sequence) == last_k
            {
                // the simulator says cycle k again: it missed our command; send it again
                let _ = commands.publish(c);
                let _ = command_ready.notify();
                continue;
            }
            newest
        };
        let Some(m) = m else {
            // a late subscriber (a restarted simulator looking for where the arm was) gets the
            // state's history when the publisher acts
            let _ = states.update_connections();
            beat.send(Heartbeat::STARTING, CycleStats::default(), false);
            continue;
        };
        if !(m.all_finite() && m.n as usize == n) {
            // nothing is sent on a measurement that cannot be trusted (FRI: the cabinet's own
            // position is echoed)
            if let Some(f) = &mut fri {
                let _ = f.answer(None);
            }
            beat.send(Heartbeat::HOLDING, CycleStats::default(), false);
            continue;
        }
        let k = m.header.sequence;
        last_k = Some(k);
        let now_ns = bus::monotonic_ns();
        if let Ok(Some(s)) = supervisor.latest() {
            if s.command == SupervisorCommand::RUN && s.header.is_valid() {
                last_run_ns = Some(s.header.timestamp_ns);
            } else {
                last_run_ns = None;
            }
        }
        let supervised =
            last_run_ns.is_some_and(|t| now_ns.saturating_sub(t) <= supervisor_timeout_ns);
        // publish the state first: the admittance of this cycle reads it
        let mut state = RobotState {
            n: n as u32,
            mode: core.mode() as u32,
            ..RobotState::default()
        };
        state.q[..n].copy_from_slice(&m.q[..n]);
        let (_, qd_hat) = core.filtered();
        state.qd[..n].copy_from_slice(qd_hat);
        // the pose at this measurement (the core's is of the last cycle), in both modes
        if let Ok(x) = model::kinematics::forward_kinematics(&chain, &mut pose_data, &m.q[..n]) {
            state.pose = vec8_of(&x.dual_quat());
        }
        if let Some(lp) = &lp {
            state.cycle = cycle_stats(&lp.stats().snapshot());
        } else if over_fri {
            state.cycle = cycle_stats(&fri_stats.snapshot());
        }
        state.header = bus::Header::new(k, now_ns, true);
        let _ = states.publish(&state);
        if lockstep && k.is_multiple_of(ratio) {
            let _ = state_ready.notify();
            // wait for the reference of this cycle
            let deadline = std::time::Instant::now() + LOCKSTEP_TIMEOUT;
            loop {
                let _ = references.for_each(|r| reference = Some(*r));
                if reference.is_some_and(|r| r.header.sequence >= k) {
                    break;
                }
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                if left.is_zero() {
                    break;
                }
                let _ = reference_event.as_ref().map(|l| l.wait(left));
            }
        } else if let Ok(Some(r)) = references.latest() {
            reference = Some(r);
        }
        let input_reference = reference.map(|r| {
            let age_ns = if lockstep {
                k.saturating_sub(r.header.sequence) * period_ns
            } else {
                r.header.age_ns(now_ns)
            };
            let fresh = r.header.is_valid() && r.all_finite() && age_ns <= r.valid_for_ns;
            let traj = PoseTrajectory {
                x: UnitDualQuat::new_unchecked(pose_of(&r.x)),
                dx: pose_of(&r.dx),
                ddx: pose_of(&r.ddx),
            };
            (traj, fresh)
        });
        let input = ServoInput {
            q: &m.q[..n],
            reference: input_reference,
            hold: !supervised,
            link_hold: link_hold.as_ref().map(|q| &q[..n]),
            commanded: robot_commanded.as_ref().map(|q| &q[..n]),
        };
        let mut answered = false;
        if let Some(cmd) = core.step(&input, dt) {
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
            if core.mode() == ServoMode::Tracking {
                c.reference_stamp_ns = reference.map_or(0, |r| r.header.timestamp_ns);
            }
            // non-finite numbers never reach the robot
            if c.all_finite() {
                if let Some(f) = &mut fri {
                    answered = true;
                    let to_robot = if link_hold.is_some() {
                        None
                    } else if torque {
                        Some(&c.tau[..n])
                    } else {
                        Some(&c.q[..n])
                    };
                    if let Err(e) = f.answer(to_robot) {
                        tracing::warn!("servo: {e}");
                    }
                }
                let _ = commands.publish(&c);
                let _ = command_ready.notify();
                last_command = Some(c);
            }
        }
        if let (Some(f), false) = (&mut fri, answered) {
            // every measurement is answered: without a command, the cabinet's own position
            if let Err(e) = f.answer(None) {
                tracing::warn!("servo: {e}");
            }
        }
        if let (Some(_), Some(t)) = (&fri, last_rx_ns) {
            fri_stats.record_compute(bus::monotonic_ns().saturating_sub(t));
        }
        let hb_state = match core.mode() {
            ServoMode::Tracking => Heartbeat::RUNNING,
            ServoMode::Holding => Heartbeat::HOLDING,
            ServoMode::Starting => Heartbeat::STARTING,
        };
        let stats = match &mut lp {
            Some(lp) => {
                lp.cycle_done();
                cycle_stats(&lp.stats().snapshot())
            }
            None if over_fri => cycle_stats(&fri_stats.snapshot()),
            None => CycleStats::default(),
        };
        beat.send(hb_state, stats, false);
    }
    if let Some(f) = &fri {
        let st = f.stats();
        tracing::info!(
            "servo: FRI: {} measurements answered ({} commanded, {} echoed), {} missing, {} late, \
             {} malformed, {} out of order, {} foreign, {} drops to MON",
            st.answered,
            st.commanded,
            st.echoed,
            st.missing,
            st.late,
            st.malformed,
            st.out_of_order,
            st.foreign,
            st.drops
        );
    }
    if let Some((path, t)) = &trace {
        match std::fs::File::create(path).and_then(|f| t.write_to(std::io::BufWriter::new(f))) {
            Ok(()) => tracing::info!(
                "servo: {} wakes written to {} ({} beyond the trace's capacity)",
                t.wakes().len(),
                path.to_string_lossy(),
                t.dropped()
            ),
            Err(e) => tracing::warn!(
                "servo: cannot write the wake trace {}: {e}",
                path.to_string_lossy()
            ),
        }
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
