//! The simulated robot process.

use super::shell::{Beat, cycle_stats, prepare_rt};
#[allow(clippy::wildcard_imports)]
use super::*;

fn apply_pushes(robot: &mut SimRobot, pushes: &mut bus::Subscriber<SimPush>) {
    let _ = pushes.for_each(|p| {
        let w = PureDualQuat::new(
            Vec3::new(p.wrench[0], p.wrench[1], p.wrench[2]),
            Vec3::new(p.wrench[3], p.wrench[4], p.wrench[5]),
        );
        if let Err(e) = robot.push(w, p.duration_s) {
            tracing::warn!("sim: {e}");
        }
    });
}

/// The simulated sensor's faults a client asked for (`SimFault`), applied to its readings.
#[derive(Clone, Copy, Debug, Default)]
struct SensorFaults {
    nan_until: f64,
    inf_until: f64,
    freeze_until: f64,
    spike: Option<[f64; 6]>,
    bias: [f64; 6],
}

impl SensorFaults {
    fn take(&mut self, faults: &mut bus::Subscriber<SimFault>, t: f64) {
        let _ = faults.for_each(|f| {
            let d = if f.duration_s.is_finite() && f.duration_s > 0.0 {
                f.duration_s
            } else {
                0.0
            };
            let finite = f.value.iter().all(|v| v.is_finite());
            match f.kind {
                SimFault::NAN => self.nan_until = t + d,
                SimFault::INFINITE => self.inf_until = t + d,
                SimFault::FREEZE => self.freeze_until = t + d,
                SimFault::SPIKE if finite => self.spike = Some(f.value),
                SimFault::BIAS_STEP if finite => {
                    for (b, v) in self.bias.iter_mut().zip(f.value) {
                        *b += v;
                    }
                }
                _ => tracing::warn!(
                    "sim: fault {} refused (unknown kind or non-finite value)",
                    f.kind
                ),
            }
        });
    }

    /// The reading at `t` with the faults, or `None` while frozen (no new sample).
    fn apply(&mut self, t: f64, wrench: [f64; 6]) -> Option<[f64; 6]> {
        if t < self.freeze_until {
            return None;
        }
        let mut w = wrench;
        for (w, b) in w.iter_mut().zip(self.bias) {
            *w += b;
        }
        if let Some(s) = self.spike.take() {
            for (w, s) in w.iter_mut().zip(s) {
                *w += s;
            }
        }
        if t < self.nan_until {
            w = [f64::NAN; 6];
        } else if t < self.inf_until {
            w = [f64::INFINITY; 6];
        }
        Some(w)
    }
}

/// Where the simulator's wrist sensor goes: the `FtSample` topic, or an RDT stream on
/// `netft.sensor` as the Net F/T box serves it.
enum SensorOut {
    Shm(bus::Publisher<FtSample>),
    NetFt(Box<netft::SensorSim<LatestWrench>>),
}

impl SensorOut {
    fn open(config: &CellConfig, cell: &Cell) -> Result<SensorOut, RuntimeError> {
        match config.cell.sensor {
            SensorLink::Shm => Ok(SensorOut::Shm(tri!(cell.publisher::<FtSample>(), "sim"))),
            SensorLink::Netft => {
                let (_, sensor) = config.netft_addresses().map_err(RuntimeError)?;
                let Some(n) = &config.netft else {
                    return Err(RuntimeError("sim: no [netft] table".into()));
                };
                let calibration = netft::Calibration::new(n.counts_per_force, n.counts_per_torque)
                    .map_err(|e| RuntimeError(format!("sim: netft: {e:?}")))?;
                let s = netft::SensorSim::open(
                    netft::SensorSimConfig {
                        local: sensor,
                        rate_hz: n.rate_hz,
                        calibration,
                    },
                    LatestWrench::default(),
                )
                .map_err(|e| RuntimeError(format!("sim: serving RDT on {sensor}: {e}")))?;
                tracing::info!("sim: the Net F/T sensor served on {sensor}");
                Ok(SensorOut::NetFt(Box::new(s)))
            }
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`, at simulated time
    /// `t`, with the faults in effect.
    fn emit_faulty(
        &mut self,
        faults: &mut SensorFaults,
        t: f64,
        k: u64,
        wrench: [f64; 6],
        seq: u64,
    ) -> Result<(), RuntimeError> {
        match faults.apply(t, wrench) {
            Some(w) => self.emit(k, w, seq),
            None => Ok(()),
        }
    }

    /// The sensor's reading `wrench` (sample `seq`) at servo cycle `k`.
    fn emit(&mut self, k: u64, wrench: [f64; 6], seq: u64) -> Result<(), RuntimeError> {
        match self {
            SensorOut::Shm(p) => {
                let f = FtSample {
                    header: bus::Header::now(k, true),
                    sensor_sequence: seq,
                    wrench,
                };
                tri!(p.publish(&f), "sim");
            }
            SensorOut::NetFt(s) => {
                s.source_mut().0 = wrench;
                // a socket error is a lost record for the driver, not a reason to stop the arm
                let _ = s.tick(bus::monotonic_ns());
            }
        }
        Ok(())
    }
}

/// The simulator as the LWR4+'s controller cabinet: FRI on `fri.cabinet`, measurements sent to
/// `fri.local` every servo period, the commands answered applied to the simulated arm.
fn run_sim_cabinet(
    config: &CellConfig,
    chain: &SerialChain,
    robot: SimRobot,
    (ft, fault_topic): (&mut SensorOut, &mut bus::Subscriber<SimFault>),
    pushes: &mut bus::Subscriber<SimPush>,
    beat: &mut Beat,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let (servo, cabinet) = config.fri_addresses().map_err(RuntimeError)?;
    let torque = config.servo.inner.is_torque();
    let cycle_s = 1.0 / config.servo.rate_hz;
    let arm = SimCabinetArm::new(robot, chain)?;
    let sim = fri::CabinetSim::new(
        fri::CabinetConfig {
            cycle_s,
            control: if torque {
                fri::ControlMode::JointImpedance
            } else {
                fri::ControlMode::Position
            },
            ..fri::CabinetConfig::default()
        },
        arm,
    )
    .map_err(|e| RuntimeError(format!("sim: cabinet: {e:?}")))?;
    let mut socket = fri::CabinetSocket::open(cabinet, servo, sim)
        .map_err(|e| RuntimeError(format!("sim: binding the cabinet's {cabinet}: {e}")))?;
    // the cabinet is a hard real-time controller: the simulator runs as one, just below the
    // servo, so that its own lateness does not rate the servo's answers late
    let mut rt_settings = config.servo.rt;
    rt_settings.priority = rt_settings.priority.map(|p| p.saturating_sub(1).max(1));
    rt_settings.cpu = None;
    prepare_rt(&rt_settings.loop_config(config.servo.rate_hz), "sim")?;
    let mut lp = tri!(rt::PeriodicLoop::new((cycle_s * 1e9).round() as u64), "sim");
    // the answer is awaited up to half a cycle after each measurement (the cabinet expects it
    // within the cycle); one that comes later is still taken before the next tick
    let answer_within = Duration::from_secs_f64(0.5 * cycle_s);
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "sim: the simulated {} behind an FRI cabinet on {cabinet} ({} control), sending to {servo}",
        chain.name(),
        if torque {
            "joint-impedance"
        } else {
            "joint-position"
        }
    );
    let mut k: u64 = 0;
    let mut last_state = None;
    let mut faults = SensorFaults::default();
    while !stop.load(Ordering::Relaxed) {
        lp.wait();
        apply_pushes(&mut socket.sim_mut().arm_mut().robot, pushes);
        match socket.cycle(bus::monotonic_ns()) {
            Ok((tick, sent)) => {
                if sent {
                    let _ = socket.wait_answer(answer_within, bus::monotonic_ns);
                }
                if last_state != Some((tick.state, tick.quality)) {
                    tracing::info!("sim: FRI {:?}, quality {:?}", tick.state, tick.quality);
                    last_state = Some((tick.state, tick.quality));
                }
            }
            Err(e) => tracing::warn!("sim: FRI: {e}"),
        }
        k += 1;
        let arm = socket.sim().arm();
        let t = arm.robot.time();
        faults.take(fault_topic, t);
        ft.emit_faulty(&mut faults, t, k, arm.wrench, arm.sensor_sequence)?;
        lp.cycle_done();
        beat.send(
            Heartbeat::RUNNING,
            cycle_stats(&lp.stats().snapshot()),
            false,
        );
    }
    let st = socket.sim().stats();
    tracing::info!(
        "sim: FRI cabinet: {} sent, {} answered in time, {} missed, {} late, {} foreign, {} drops \
         to MON, {} refused",
        st.sent,
        st.timely,
        st.missed,
        st.late,
        st.foreign,
        st.drops,
        st.refused_jumps + st.refused_flags
    );
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}

/// The simulated robot process.
pub fn run_sim(
    config_path: &str,
    config: &CellConfig,
    stop: &AtomicBool,
) -> Result<(), RuntimeError> {
    let chain = load_chain(config_path, config)?;
    let Some(s) = &config.sim else {
        return Err(RuntimeError("the configuration has no [sim] table".into()));
    };
    let sensor = FtSensorParams {
        sensor_in_flange: UnitDualQuat::IDENTITY,
        tool_mass: s.tool_mass,
        tool_com: Vec3::new(s.tool_com[0], s.tool_com[1], s.tool_com[2]),
        bias: s.bias,
        noise_std: s.noise_std,
        resolution: s.resolution,
        seed: s.seed,
    };
    let torque = config.servo.inner.is_torque();
    let cell = tri!(Cell::open(&config.cell.name, Process::Sim), "sim");
    // a restarted simulator resumes the arm where the cell last measured it (a robot does not
    // jump because its simulator restarted): the robot state's history holds it
    let resumed = {
        let mut states = tri!(cell.subscriber::<RobotState>(), "sim");
        let until = std::time::Instant::now() + RESUME_WAIT;
        let mut last = None;
        while last.is_none() && std::time::Instant::now() < until {
            if let Ok(Some(st)) = states.latest()
                && st.all_finite()
                && st.n as usize == chain.dof()
                && st.mode != RobotState::STARTING
            {
                last = Some(st);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        last
    };
    let q0: Vec<f64> = match &resumed {
        Some(st) => {
            tracing::info!(
                "sim: resuming the arm at the last measured joints (servo cycle {})",
                st.header.sequence
            );
            st.q[..chain.dof()].to_vec()
        }
        None => s.q0.clone(),
    };
    let mut robot = tri!(
        SimRobot::new(&chain, &q0, torque, s.lag_s, sensor, Environment::Free),
        "sim"
    );
    let mut ft = SensorOut::open(config, &cell)?;
    let mut pushes = tri!(cell.subscriber::<SimPush>(), "sim");
    let mut fault_topic = tri!(cell.subscriber::<SimFault>(), "sim");
    let mut faults = SensorFaults::default();
    let mut beat = Beat::new(&cell, Process::Sim)?;
    let dt = 1.0 / config.servo.rate_hz;
    let n = chain.dof();
    if config.cell.link == Link::Fri {
        return run_sim_cabinet(
            config,
            &chain,
            robot,
            (&mut ft, &mut fault_topic),
            &mut pushes,
            &mut beat,
            stop,
        );
    }
    let mut measurements = tri!(cell.publisher::<JointMeasurement>(), "sim");
    let mut commands = tri!(cell.subscriber::<JointCommand>(), "sim");
    let publish = |k: u64,
                   answered: u64,
                   q: &[f64],
                   wrench: [f64; 6],
                   seq: u64,
                   measurements: &mut bus::Publisher<JointMeasurement>,
                   ft: &mut SensorOut,
                   faults: &mut SensorFaults,
                   t: f64|
     -> Result<(), RuntimeError> {
        let mut m = JointMeasurement {
            header: bus::Header::now(k, true),
            n: n as u32,
            command_sequence: answered,
            ..JointMeasurement::default()
        };
        m.q[..n].copy_from_slice(q);
        tri!(measurements.publish(&m), "sim");
        ft.emit_faulty(faults, t, k, wrench, seq)
    };
    let q0 = robot.q().to_vec();
    let zeros = vec![0.0; n];
    // the first measurement: the arm at rest at q0, the sensor's reading there
    let first = tri!(robot.step(&q0, &zeros, 1e-9), "sim");
    let (mut wrench, mut seq) = (first.wrench, first.sensor_sequence);
    let mut q = first.q.to_vec();
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "sim: the simulated {} at its start joints, {} mode, {}",
        chain.name(),
        if torque { "torque" } else { "position" },
        if config.cell.lockstep {
            "lockstep"
        } else {
            "real time"
        }
    );
    if config.cell.lockstep {
        let ready = tri!(cell.notifier("measurement"), "sim");
        let command_event = tri!(cell.listener("command"), "sim");
        // resumed: the cycle count goes on from the servo's last
        let mut k: u64 = resumed.map_or(0, |st| st.header.sequence);
        publish(
            k,
            0,
            &q,
            wrench,
            seq,
            &mut measurements,
            &mut ft,
            &mut faults,
            robot.time(),
        )?;
        let _ = ready.notify();
        while !stop.load(Ordering::Relaxed) {
            beat.send(Heartbeat::RUNNING, CycleStats::default(), false);
            let _ = command_event.wait(2 * LOCKSTEP_TIMEOUT);
            let mut cmd = None;
            let _ = commands.for_each(|c| {
                if c.header.sequence == k && c.all_finite() && c.n as usize == n {
                    cmd = Some(*c);
                }
            });
            let Some(c) = cmd else {
                // not answered yet (or a peer restarted): say it again
                publish(
                    k,
                    k.saturating_sub(1),
                    &q,
                    wrench,
                    seq,
                    &mut measurements,
                    &mut ft,
                    &mut faults,
                    robot.time(),
                )?;
                let _ = ready.notify();
                continue;
            };
            apply_pushes(&mut robot, &mut pushes);
            faults.take(&mut fault_topic, robot.time());
            let sample = tri!(robot.step(&c.q[..n], &c.tau[..n], dt), "sim");
            q.copy_from_slice(sample.q);
            (wrench, seq) = (sample.wrench, sample.sensor_sequence);
            k += 1;
            let t = robot.time();
            publish(
                k,
                k - 1,
                &q,
                wrench,
                seq,
                &mut measurements,
                &mut ft,
                &mut faults,
                t,
            )?;
            let _ = ready.notify();
        }
    } else {
        let mut lp = tri!(rt::PeriodicLoop::new((dt * 1e9).round() as u64), "sim");
        let mut last_cmd: Option<JointCommand> = None;
        let mut k: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            lp.wait();
            if let Ok(Some(c)) = commands.latest()
                && c.all_finite()
                && c.n as usize == n
            {
                last_cmd = Some(c);
            }
            apply_pushes(&mut robot, &mut pushes);
            faults.take(&mut fault_topic, robot.time());
            // no command yet: hold where it is, no torque
            let sample = match &last_cmd {
                Some(c) => tri!(robot.step(&c.q[..n], &c.tau[..n], dt), "sim"),
                None => tri!(robot.step(&q, &zeros, dt), "sim"),
            };
            q.copy_from_slice(sample.q);
            k += 1;
            let answered = last_cmd.map_or(0, |c| c.header.sequence);
            let (w, sq) = (sample.wrench, sample.sensor_sequence);
            let t = robot.time();
            publish(
                k,
                answered,
                &q,
                w,
                sq,
                &mut measurements,
                &mut ft,
                &mut faults,
                t,
            )?;
            lp.cycle_done();
            beat.send(
                Heartbeat::RUNNING,
                cycle_stats(&lp.stats().snapshot()),
                false,
            );
        }
    }
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
