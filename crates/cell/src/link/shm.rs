//! The robot links over the cell's shared-memory topics, the simulator on the other side:
//! `robot/measurement` in, `robot/command` out.
//!
//! - [`PeriodicLink`]: the servo's own periodic loop paces; each cycle takes the newest
//!   measurement (none new: the cycle has nothing to answer).
//! - [`LockstepLink`]: the simulator paces. It publishes measurement `k` and notifies
//!   `measurement`; the servo answers with command `k` and notifies `command`; the simulator
//!   steps with it. When the simulator says cycle `k` again (it missed the command), the link
//!   sends the command again itself.
//!
//! The simulator marks a measurement invalid (`header.valid = false`) when the arm does not take
//! commands (drives off): the link hands it on with `may_command = false`, and the servo holds
//! at rest where the arm is. In lockstep the link then answers with nothing but still notifies
//! `command`: the simulator steps its braked arm on, so that time goes on while it refuses.

use std::time::Duration;

use bus::{Cell, CycleStats, JointCommand, JointMeasurement, Process, ServoStatus};

use super::{LinkError, LinkOpenError, LinkStatus, Measurement, Pace, Received, RobotLink};
use crate::plan::Plan;
use crate::shell::{OnBus, cycle_stats, periodic_loop, prepare_rt};

/// How long a lockstep peer is waited for before it counts as absent for the cycle.
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_millis(50);

/// With this variable set to a file name, the servo's periodic loop keeps every wake (deadline,
/// lateness, skipped deadlines; [`rt::WakeTrace`]) and writes them there when it stops: the
/// recorder benchmark compares parts of one run with it. Not for production: it holds
/// [`SERVO_TRACE_S`] of wakes in memory (16 bytes each).
pub const SERVO_TRACE_ENV: &str = "DQCELL_SERVO_TRACE";
/// The longest trace kept (s at the servo's rate): 30 minutes, 29 MB at 1 kHz.
pub const SERVO_TRACE_S: f64 = 1800.0;

/// A measurement off the topic as the servo may use it: finite and of the chain's size.
fn checked(m: &JointMeasurement, n: usize) -> Received {
    if m.all_finite() && m.n as usize == n {
        Received::Measurement(Measurement {
            joints: *m,
            commanded: None,
            may_command: m.header.is_valid(),
        })
    } else {
        Received::Refused
    }
}

/// The link's status after `got`: the state of the last measurement (a drop counted when the
/// simulator stops taking commands), refused ones counted; silent before the first.
fn track(status: &mut LinkStatus, got: &Received) {
    match got {
        Received::Measurement(m) => {
            let state = if m.may_command {
                ServoStatus::LINK_COMMANDING
            } else {
                ServoStatus::LINK_MONITOR
            };
            if status.state == ServoStatus::LINK_COMMANDING && state != status.state {
                status.drops += 1;
            }
            status.state = state;
        }
        Received::Refused => status.refused += 1,
        Received::Nothing => {}
    }
}

fn silent() -> LinkStatus {
    LinkStatus {
        state: ServoStatus::LINK_SILENT,
        quality: 3,
        ..LinkStatus::default()
    }
}

/// The shared-memory link paced by the servo's periodic loop.
pub struct PeriodicLink {
    n: usize,
    measurements: bus::Subscriber<JointMeasurement>,
    commands: bus::Publisher<JointCommand>,
    lp: rt::PeriodicLoop,
    trace: Option<(std::ffi::OsString, rt::WakeTrace)>,
    measured: bool,
    may_command: bool,
    status: LinkStatus,
}

impl PeriodicLink {
    /// The link of `plan` on `cell`: its real-time settings applied to the calling thread.
    pub fn open(plan: &Plan, cell: &Cell) -> Result<PeriodicLink, LinkOpenError> {
        let measurements = cell.subscriber().on_bus(Process::Servo)?;
        let commands = cell.publisher().on_bus(Process::Servo)?;
        prepare_rt(&plan.servo.rt, "servo")?;
        let lp = periodic_loop(plan.servo.period_ns, "servo")?;
        // every wake of the periodic loop, for a benchmark (docs/performance.md)
        let trace = std::env::var_os(SERVO_TRACE_ENV).map(|path| {
            let capacity = (plan.servo.rate_hz * SERVO_TRACE_S) as usize;
            tracing::info!(
                "servo: tracing up to {capacity} wakes into {} ({SERVO_TRACE_ENV})",
                path.to_string_lossy()
            );
            (path, rt::WakeTrace::with_capacity(capacity))
        });
        Ok(PeriodicLink {
            n: plan.chain.dof(),
            measurements,
            commands,
            lp,
            trace,
            measured: false,
            may_command: false,
            status: silent(),
        })
    }
}

impl RobotLink for PeriodicLink {
    fn pace(&self) -> Pace {
        Pace::Servo
    }

    fn receive(&mut self) -> Result<Received, LinkError> {
        let wake = self.lp.wait();
        if let Some((_, t)) = &mut self.trace {
            t.record(&wake);
        }
        let got = match self.measurements.latest() {
            Ok(Some(m)) => checked(&m, self.n),
            _ => Received::Nothing,
        };
        // a refused measurement is not one (as FRI and lockstep count): the servo is still
        // starting until the simulator publishes one it can use
        self.measured |= matches!(got, Received::Measurement(_));
        self.may_command = matches!(got, Received::Measurement(m) if m.may_command);
        track(&mut self.status, &got);
        Ok(got)
    }

    fn answer(&mut self, command: Option<&JointCommand>) -> Result<(), LinkError> {
        if let Some(c) = command.filter(|_| self.may_command) {
            // a lost command is a cycle the simulator holds its last one: not a reason to stop
            let _ = self.commands.publish(c);
        }
        Ok(())
    }

    fn has_measured(&self) -> bool {
        self.measured
    }

    fn status(&self) -> LinkStatus {
        self.status
    }

    fn cycle_done(&mut self) {
        self.lp.cycle_done();
    }

    fn cycle_stats(&self) -> CycleStats {
        cycle_stats(&self.lp.stats().snapshot())
    }

    fn finish(&mut self) {
        if let Some((path, t)) = &self.trace {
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
    }
}

/// The shared-memory link in lockstep with the simulator.
pub struct LockstepLink {
    n: usize,
    measurements: bus::Subscriber<JointMeasurement>,
    commands: bus::Publisher<JointCommand>,
    measurement_event: bus::Listener,
    command_ready: bus::Notifier,
    last_k: Option<u64>,
    last_command: Option<JointCommand>,
    may_command: bool,
    status: LinkStatus,
}

impl LockstepLink {
    /// The link of `plan` on `cell` (no real-time settings: lockstep runs as fast as it can).
    pub fn open(plan: &Plan, cell: &Cell) -> Result<LockstepLink, LinkOpenError> {
        Ok(LockstepLink {
            n: plan.chain.dof(),
            measurements: cell.subscriber().on_bus(Process::Servo)?,
            commands: cell.publisher().on_bus(Process::Servo)?,
            measurement_event: cell.listener("measurement").on_bus(Process::Servo)?,
            command_ready: cell.notifier("command").on_bus(Process::Servo)?,
            last_k: None,
            last_command: None,
            may_command: false,
            status: silent(),
        })
    }
}

impl RobotLink for LockstepLink {
    fn pace(&self) -> Pace {
        Pace::Simulator
    }

    fn receive(&mut self) -> Result<Received, LinkError> {
        let _ = self.measurement_event.wait(LOCKSTEP_TIMEOUT);
        let mut newest = None;
        let _ = self.measurements.for_each(|m| newest = Some(*m));
        let Some(m) = newest else {
            return Ok(Received::Nothing);
        };
        if let Some(c) = &self.last_command
            && Some(m.header.sequence) == self.last_k
            && c.header.sequence == m.header.sequence
        {
            // the simulator says cycle k again after we answered it: it missed our command;
            // send it again (a cycle we did not answer, such as one the arm would not take
            // commands in, is handed on again)
            let _ = self.commands.publish(c);
            let _ = self.command_ready.notify();
            return Ok(Received::Nothing);
        }
        let got = checked(&m, self.n);
        if let Received::Measurement(m) = &got {
            self.last_k = Some(m.joints.header.sequence);
        }
        self.may_command = matches!(got, Received::Measurement(m) if m.may_command);
        track(&mut self.status, &got);
        Ok(got)
    }

    fn answer(&mut self, command: Option<&JointCommand>) -> Result<(), LinkError> {
        if let Some(c) = command.filter(|_| self.may_command) {
            let _ = self.commands.publish(c);
            let _ = self.command_ready.notify();
            self.last_command = Some(*c);
        } else if !self.may_command {
            // the arm does not take commands: answered with nothing, and the simulator told so
            // (it steps on without a command)
            let _ = self.command_ready.notify();
        }
        Ok(())
    }

    fn has_measured(&self) -> bool {
        self.last_k.is_some()
    }

    fn status(&self) -> LinkStatus {
        self.status
    }

    fn cycle_done(&mut self) {}

    fn cycle_stats(&self) -> CycleStats {
        CycleStats::default()
    }

    fn finish(&mut self) {}
}
