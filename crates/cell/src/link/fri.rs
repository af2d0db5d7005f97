//! The servo's side of KUKA FRI: [`FriServo`] around `crates/fri`'s remote client, and
//! [`FriLink`], the robot link over it (the cabinet paces: one answer per measurement).
//!
//! One cycle per measurement: [`FriServo::receive`], then the servo computes its command from
//! that measurement, then [`FriServo::answer`] sends it in answer to the same measurement. It
//! asks the cabinet for command mode once measurements come, and again after a drop once the
//! quality has been PERFECT for `fri.rearm_after_s`. The torque path sends `tau - g(q)`: in
//! joint-impedance control the cabinet compensates gravity itself.

use std::net::SocketAddr;
use std::time::Duration;

use bus::{Cell, CycleStats, JointCommand, JointMeasurement, Process, ServoStatus};
use fri::{
    FriState, JOINTS, MeasurementDatagram, Quality, Received as FriReceived, RemoteClient,
    RemoteConfig, RemoteSocket, Reply, Target,
};
use model::{ChainData, SerialChain};

use super::{LinkError, LinkOpenError, LinkStatus, Measurement, Pace, Received, RobotLink};
use crate::plan::{FriPlan, Plan};
use crate::shell::{OnBus, cycle_stats, prepare_rt};

/// How long the servo waits for an FRI measurement before it counts the cycle as missing
/// (several cabinet cycles; the heartbeat goes on meanwhile).
pub const FRI_RECEIVE_TIMEOUT: Duration = Duration::from_millis(20);

/// The servo's side of FRI: a [`RemoteSocket`] bound to `fri.local`, accepting only
/// `fri.cabinet`.
#[derive(Debug)]
pub struct FriServo {
    socket: RemoteSocket,
    chain: SerialChain,
    data: ChainData,
    torque: bool,
    rearm_after_ns: u64,
    perfect_since: Option<u64>,
    /// Measurements accepted, extended past FRI's u16 sequence: the servo's cycle counter.
    pub cycles: u64,
    /// Times command mode was asked for again after a drop to MON.
    pub rearms: u64,
    target: [f64; JOINTS],
}

/// One accepted measurement, as the servo uses it.
#[derive(Clone, Copy, Debug)]
pub struct FriMeasurement {
    /// The measured joints (rad).
    pub q: [f64; JOINTS],
    /// The measured joint torques (N m).
    pub tau: [f64; JOINTS],
    /// The position the cabinet commands now (rad): where the servo holds while the cabinet
    /// does not take commands.
    pub commanded: [f64; JOINTS],
    /// Whether a command answering it is carried out (CMD, quality >= OK, drives on).
    pub may_command: bool,
    /// The interface state and quality.
    pub state: FriState,
    /// See `state`.
    pub quality: Quality,
}

impl FriServo {
    /// Opens the socket of `plan` for `chain`, in torque mode or not, at the servo's `rate_hz`;
    /// `timeout` bounds each wait for a measurement.
    pub fn open(
        plan: &FriPlan,
        chain: &SerialChain,
        torque: bool,
        rate_hz: f64,
        timeout: Duration,
    ) -> Result<FriServo, LinkOpenError> {
        if chain.dof() != JOINTS {
            return Err(LinkOpenError::Joints {
                expected: JOINTS,
                chain: chain.dof(),
            });
        }
        let client = RemoteClient::new(RemoteConfig {
            late_factor: plan.late_factor,
            default_cycle_s: 1.0 / rate_hz,
            ..RemoteConfig::default()
        })
        .map_err(LinkOpenError::FriConfig)?;
        let socket = RemoteSocket::open(plan.local, plan.cabinet, client, Some(timeout)).map_err(
            |source| LinkOpenError::FriBind {
                local: plan.local,
                cabinet: plan.cabinet,
                source,
            },
        )?;
        Ok(FriServo {
            socket,
            chain: chain.clone(),
            data: ChainData::new(chain),
            torque,
            rearm_after_ns: (plan.rearm_after_s * 1e9) as u64,
            perfect_since: None,
            cycles: 0,
            rearms: 0,
            target: [0.0; JOINTS],
        })
    }

    /// The address bound.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The client's counters.
    #[must_use]
    pub fn stats(&self) -> &fri::RemoteStats {
        self.socket.client().stats()
    }

    /// Waits (up to the timeout) for the next measurement from the cabinet; `None` when none
    /// came (or a datagram was dropped: see [`FriServo::stats`]). Manages the request for
    /// command mode.
    pub fn receive(&mut self) -> Result<Option<FriMeasurement>, LinkError> {
        let got = self
            .socket
            .receive(bus::monotonic_ns)
            .map_err(LinkError::Fri)?;
        if got != FriReceived::Measurement {
            return Ok(None);
        }
        let client = self.socket.client_mut();
        let Some(m) = client.pending().copied() else {
            return Ok(None);
        };
        self.cycles += 1;
        let now = bus::monotonic_ns();
        // command mode: asked for at once, and again after a drop once the link is healthy
        let dropped = m.krl.bool(fri::KRL_BOOL_DROPPED);
        if m.intf.quality == Quality::Perfect && !dropped {
            let since = *self.perfect_since.get_or_insert(now);
            if !client.command_mode_requested()
                && (client.stats().drops == 0 || now.saturating_sub(since) >= self.rearm_after_ns)
            {
                if client.stats().drops > 0 {
                    self.rearms += 1;
                }
                client.request_command_mode(true);
            }
        } else {
            self.perfect_since = None;
            if client.stats().drops == 0 && !client.command_mode_requested() {
                client.request_command_mode(true);
            }
        }
        Ok(Some(measurement_of(&m, client.may_command())))
    }

    /// Answers the measurement received with `command` (joint positions, or torques in torque
    /// mode) or, when `None`, with the position the cabinet commands now. A non-finite command
    /// is refused by the client and the cabinet's position is echoed instead.
    pub fn answer(&mut self, command: Option<&[f64]>) -> Result<Option<Reply>, LinkError> {
        let target = match command {
            Some(v) if v.len() == JOINTS => {
                self.target.copy_from_slice(v);
                if self.torque {
                    // the cabinet compensates gravity in joint-impedance control
                    let q = self
                        .socket
                        .client()
                        .pending()
                        .map(|m| m.data.msr_jnt_pos.map(f64::from));
                    if let Some(q) = q
                        && let Ok(g) = model::dynamics::gravity(&self.chain, &mut self.data, &q)
                    {
                        for (t, g) in self.target.iter_mut().zip(g.iter()) {
                            *t -= g;
                        }
                    }
                    Target::JointTorque(self.target)
                } else {
                    Target::JointPosition(self.target)
                }
            }
            _ => Target::Hold,
        };
        let client = self.socket.client_mut();
        if client.set_target(target).is_err() {
            // refused as non-finite: hold (the client echoes the cabinet's position)
            let _ = client.set_target(Target::Hold);
        }
        self.socket.answer().map_err(LinkError::Fri)
    }
}

fn measurement_of(m: &MeasurementDatagram, may_command: bool) -> FriMeasurement {
    FriMeasurement {
        q: m.data.msr_jnt_pos.map(f64::from),
        tau: m.data.msr_jnt_trq.map(f64::from),
        commanded: m.data.commanded_joint_position().map(f64::from),
        may_command,
        state: m.intf.state,
        quality: m.intf.quality,
    }
}

/// The robot link over FRI: the cabinet paces. What the servo measures and commands is also
/// published on the cell's topics for its observers (`robot/measurement`, `robot/command`).
pub struct FriLink {
    fri: FriServo,
    n: usize,
    measured: bus::Publisher<JointMeasurement>,
    commands: bus::Publisher<JointCommand>,
    stats: rt::CycleStatistics,
    period_ns: u64,
    last_rx_ns: Option<u64>,
    may_command: bool,
    observed: Option<JointMeasurement>,
    status: LinkStatus,
}

impl FriLink {
    /// The link of `plan`'s `[fri]`: its real-time settings applied to the calling thread, the
    /// socket bound.
    pub fn open(plan: &Plan, fri: &FriPlan, cell: &Cell) -> Result<FriLink, LinkOpenError> {
        prepare_rt(&plan.servo.rt, "servo")?;
        let servo = FriServo::open(
            fri,
            &plan.chain,
            plan.servo.inner.is_torque(),
            plan.servo.rate_hz,
            FRI_RECEIVE_TIMEOUT,
        )?;
        tracing::info!(
            "servo: FRI on {}, accepting the cabinet {} only",
            servo
                .local_addr()
                .map_or_else(|| "?".to_string(), |a| a.to_string()),
            fri.cabinet
        );
        Ok(FriLink {
            fri: servo,
            n: plan.chain.dof(),
            measured: cell.publisher().on_bus(Process::Servo)?,
            commands: cell.publisher().on_bus(Process::Servo)?,
            stats: rt::CycleStatistics::new(),
            period_ns: plan.servo.period_ns,
            last_rx_ns: None,
            may_command: false,
            observed: None,
            status: LinkStatus {
                state: ServoStatus::LINK_SILENT,
                quality: 0,
                ..LinkStatus::default()
            },
        })
    }

    /// The FRI side (its counters).
    #[must_use]
    pub fn fri(&self) -> &FriServo {
        &self.fri
    }
}

impl RobotLink for FriLink {
    fn pace(&self) -> Pace {
        Pace::Robot
    }

    fn receive(&mut self) -> Result<Received, LinkError> {
        let malformed = self.fri.stats().malformed;
        let Some(fm) = self.fri.receive()? else {
            // a datagram from the cabinet that does not decode (a joint not finite, the wrong
            // size, an unknown state: FRI's decoding is strict) is a measurement that cannot be
            // trusted: refused, as the contract says, not nothing. It cannot be answered (it has
            // no sequence number to reflect): the cabinet counts the cycle missed.
            if self.fri.stats().malformed > malformed {
                self.status.refused += 1;
                return Ok(Received::Refused);
            }
            self.status.state = ServoStatus::LINK_SILENT;
            return Ok(Received::Nothing);
        };
        let now = bus::monotonic_ns();
        let period_ns = self.period_ns;
        if let Some(prev) = self.last_rx_ns {
            // lateness: how much later than one cycle after the previous measurement it came; a
            // gap of whole cycles counts the measurements missed
            let gap = now.saturating_sub(prev);
            let cycles = (gap + period_ns / 2) / period_ns.max(1);
            self.stats
                .record_wake(gap.saturating_sub(period_ns), cycles.saturating_sub(1));
        }
        self.last_rx_ns = Some(now);
        let n = self.n;
        let mut jm = JointMeasurement {
            header: bus::Header::new(self.fri.cycles, now, true),
            n: n as u32,
            command_sequence: self.fri.cycles.saturating_sub(1),
            ..JointMeasurement::default()
        };
        jm.q[..n].copy_from_slice(&fm.q[..n]);
        jm.tau[..n].copy_from_slice(&fm.tau[..n]);
        self.status.state = if fm.may_command {
            ServoStatus::LINK_COMMANDING
        } else if fm.state == fri::FriState::Cmd {
            ServoStatus::LINK_NOT_READY
        } else {
            ServoStatus::LINK_MONITOR
        };
        self.status.quality = fm.quality as u32;
        if !jm.all_finite() {
            // nothing is sent on a measurement that cannot be trusted: the cabinet's own
            // position is echoed
            let _ = self.fri.answer(None);
            self.status.refused += 1;
            let _ = self.measured.publish(&jm);
            return Ok(Received::Refused);
        }
        // for the cell's observers, once the answer is out
        self.observed = Some(jm);
        self.may_command = fm.may_command;
        let mut commanded = [0.0; bus::MAX_JOINTS];
        commanded[..n].copy_from_slice(&fm.commanded[..n]);
        Ok(Received::Measurement(Measurement {
            joints: jm,
            commanded: Some(commanded),
            may_command: fm.may_command,
        }))
    }

    fn answer(&mut self, command: Option<&JointCommand>) -> Result<(), LinkError> {
        let n = self.n;
        let to_robot = match command {
            Some(c) if self.may_command => Some(if c.mode == JointCommand::MODE_TORQUE {
                &c.tau[..n]
            } else {
                &c.q[..n]
            }),
            // every measurement is answered: without a command, the cabinet's own position
            _ => None,
        };
        let sent = self.fri.answer(to_robot);
        if let Some(t) = self.last_rx_ns {
            self.stats
                .record_compute(bus::monotonic_ns().saturating_sub(t));
        }
        // what the servo measured and commanded, for the cell's observers: after the answer
        if let Some(m) = self.observed.take() {
            let _ = self.measured.publish(&m);
        }
        if let Some(c) = command {
            let _ = self.commands.publish(c);
        }
        sent.map(|_| ())
    }

    fn has_measured(&self) -> bool {
        self.fri.cycles > 0
    }

    fn status(&self) -> LinkStatus {
        let st = self.fri.stats();
        LinkStatus {
            drops: st.drops,
            rearms: self.fri.rearms,
            missing: st.missing,
            late: st.late,
            ..self.status
        }
    }

    fn cycle_done(&mut self) {}

    fn cycle_stats(&self) -> CycleStats {
        cycle_stats(&self.stats.snapshot())
    }

    fn finish(&mut self) {
        let st = self.fri.stats();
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
}
