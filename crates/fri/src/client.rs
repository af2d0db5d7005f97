//! The remote side of FRI, the one the servo runs: a pure state machine ([`RemoteClient`]) and
//! a thin UDP wrapper around it ([`RemoteSocket`]).
//!
//! Every accepted measurement is answered at once with a command reflecting its sequence
//! number. What the command carries:
//! - the target (joint positions, or joint impedance with zero stiffness plus added torques)
//!   only when the interface is in CMD, the quality is at least OK, all drives are on and the
//!   robot's control mode can take the target;
//! - otherwise the position the cabinet commands now (`cmd_jnt_pos + cmd_jnt_pos_fri_offset`),
//!   which is what the cabinet expects while monitoring.
//!
//! A commanded joint position never moves more than `max_joint_speed * cycle` from the
//! position the cabinet commands now (the step is clamped, and counted), and a non-finite
//! target is refused before it is stored.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use crate::codec::{
    COMMAND_SIZE, CommandDatagram, CommandFlags, ControlMode, DecodeError, EncodeError, FriState,
    JOINTS, MeasurementDatagram, Quality,
};

/// Boolean 0 of the KRL block, remote to cabinet: the remote asks for command mode (KRL's
/// `friStart()` when `$FRI_FRM_BOOL[1]` is set; [`crate::CabinetSim`] does it).
pub const KRL_BOOL_REQUEST_CMD: usize = 0;
/// Boolean 1 of the KRL block, cabinet to remote: the cabinet dropped from CMD to MON because of
/// the connection's quality; latched until the remote withdraws its request.
pub const KRL_BOOL_DROPPED: usize = 1;

/// Joint speed limits of the LWR4+, rad/s (110, 110, 128, 128, 204, 184, 184 deg/s).
pub const LWR4_MAX_JOINT_SPEED: [f64; JOINTS] = [1.92, 1.92, 2.23, 2.23, 3.56, 3.21, 3.21];

/// Configuration of a [`RemoteClient`].
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteConfig {
    /// Joint speed limits, rad/s: the largest step a command may take is this times the cycle.
    pub max_joint_speed: [f64; JOINTS],
    /// A measurement arriving more than this many cycles after the previous one is late.
    pub late_factor: f64,
    /// The cycle used before the first measurement says it (`desired_msr_sample_time`), s.
    pub default_cycle_s: f64,
}

impl Default for RemoteConfig {
    fn default() -> Self {
        Self {
            max_joint_speed: LWR4_MAX_JOINT_SPEED,
            late_factor: 1.5,
            default_cycle_s: 0.001,
        }
    }
}

/// Why a [`RemoteConfig`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// A joint speed limit is not finite and positive.
    BadSpeedLimit {
        /// The joint.
        joint: usize,
    },
    /// `late_factor` is not finite and at least 1.
    BadLateFactor,
    /// `default_cycle_s` is not finite and positive.
    BadCycle,
}

/// What the servo wants the robot to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Hold: command the position the cabinet commands now.
    Hold,
    /// Joint positions, rad (joint-position or joint-impedance control).
    JointPosition([f64; JOINTS]),
    /// Joint torques, N m, sent as joint impedance with zero stiffness and damping plus an added
    /// torque (the torque path; needs joint-impedance control). The position part follows the
    /// measured joints.
    JointTorque([f64; JOINTS]),
}

/// Why a target was refused (the previous target stays).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetError {
    /// A value is NaN or infinite.
    NotFinite {
        /// The joint.
        joint: usize,
    },
}

/// Why a received datagram was not answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// It did not decode.
    Malformed(DecodeError),
    /// Its sequence number is not newer than the last accepted one (duplicate or reordered).
    OutOfOrder {
        /// Its sequence number.
        seq: u16,
        /// The last accepted one.
        last: u16,
    },
    /// The answer could not be encoded (cannot happen with finite inputs; counted if it does).
    Unencodable(EncodeError),
    /// [`RemoteClient::answer`] without an accepted measurement to answer.
    NothingPending,
}

/// The counters of a [`RemoteClient`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RemoteStats {
    /// Measurements accepted (each answered).
    pub received: u64,
    /// Commands produced (one per accepted measurement).
    pub answered: u64,
    /// Answers that carried the target (CMD, quality >= OK, drives on).
    pub commanded: u64,
    /// Answers that echoed the cabinet's commanded position.
    pub echoed: u64,
    /// Measurements missing: gaps in the cabinet's sequence numbers.
    pub missing: u64,
    /// Measurements that arrived later than `late_factor` cycles after the previous one.
    pub late: u64,
    /// Datagrams that did not decode.
    pub malformed: u64,
    /// Datagrams whose sequence number was not newer than the last.
    pub out_of_order: u64,
    /// Datagrams from another address or port than the configured peer (counted by
    /// [`RemoteSocket`]).
    pub foreign: u64,
    /// Targets refused as non-finite.
    pub refused_targets: u64,
    /// Commands whose step was clamped to the speed limit.
    pub clamped: u64,
    /// Answers that held because the control mode cannot take the target.
    pub mode_mismatch: u64,
    /// Times the cabinet reported a drop from CMD to MON.
    pub drops: u64,
    /// Accepted measurements never answered (a newer one was accepted first).
    pub unanswered: u64,
    /// The last decode error.
    pub last_error: Option<DecodeError>,
}

impl RemoteStats {
    /// Answered measurements over expected ones (accepted plus missing), 1 before any.
    #[must_use]
    pub fn answer_rate(&self) -> f64 {
        let expected = self.received + self.missing;
        if expected == 0 {
            1.0
        } else {
            self.answered as f64 / expected as f64
        }
    }
}

/// The answer to one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reply {
    /// The measurement answered.
    pub measurement: MeasurementDatagram,
    /// The command sent back.
    pub command: CommandDatagram,
    /// True iff the command carried the target (false: it echoed or held).
    pub commanded: bool,
}

/// The remote side's state machine: no I/O, time given by the caller.
#[derive(Debug, Clone)]
pub struct RemoteClient {
    config: RemoteConfig,
    target: Target,
    request_cmd: bool,
    send_seq: u16,
    last_seq: Option<u16>,
    last_rx_ns: Option<u64>,
    dropped_seen: bool,
    last: Option<MeasurementDatagram>,
    pending: Option<MeasurementDatagram>,
    last_reply: Option<Reply>,
    stats: RemoteStats,
}

impl RemoteClient {
    /// A client holding, not requesting command mode.
    pub fn new(config: RemoteConfig) -> Result<Self, ConfigError> {
        for (joint, v) in config.max_joint_speed.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(ConfigError::BadSpeedLimit { joint });
            }
        }
        if !(config.late_factor.is_finite() && config.late_factor >= 1.0) {
            return Err(ConfigError::BadLateFactor);
        }
        if !(config.default_cycle_s.is_finite() && config.default_cycle_s > 0.0) {
            return Err(ConfigError::BadCycle);
        }
        Ok(Self {
            config,
            target: Target::Hold,
            request_cmd: false,
            send_seq: 0,
            last_seq: None,
            last_rx_ns: None,
            dropped_seen: false,
            last: None,
            pending: None,
            last_reply: None,
            stats: RemoteStats::default(),
        })
    }

    /// Sets the target; a non-finite one is refused (and counted) and the previous one stays.
    pub fn set_target(&mut self, target: Target) -> Result<(), TargetError> {
        let values = match &target {
            Target::Hold => None,
            Target::JointPosition(q) | Target::JointTorque(q) => Some(q),
        };
        if let Some(v) = values
            && let Some(joint) = v.iter().position(|x| !x.is_finite())
        {
            self.stats.refused_targets += 1;
            return Err(TargetError::NotFinite { joint });
        }
        self.target = target;
        Ok(())
    }

    /// The current target.
    #[must_use]
    pub fn target(&self) -> Target {
        self.target
    }

    /// Asks the cabinet for command mode (true) or monitor mode (false), through
    /// [`KRL_BOOL_REQUEST_CMD`]. The request is withdrawn by the client itself when the cabinet
    /// reports a drop ([`KRL_BOOL_DROPPED`]): re-engaging after a drop is the caller's decision.
    pub fn request_command_mode(&mut self, on: bool) {
        self.request_cmd = on;
    }

    /// True iff command mode is requested.
    #[must_use]
    pub fn command_mode_requested(&self) -> bool {
        self.request_cmd
    }

    /// The counters.
    #[must_use]
    pub fn stats(&self) -> &RemoteStats {
        &self.stats
    }

    /// Counts a datagram from a foreign source (for socket wrappers).
    pub fn count_foreign(&mut self) {
        self.stats.foreign += 1;
    }

    /// The last accepted measurement.
    #[must_use]
    pub fn last_measurement(&self) -> Option<&MeasurementDatagram> {
        self.last.as_ref()
    }

    /// The last measurement answered and its command.
    #[must_use]
    pub fn last_reply(&self) -> Option<&Reply> {
        self.last_reply.as_ref()
    }

    /// The interface state of the last measurement (OFF before any).
    #[must_use]
    pub fn state(&self) -> FriState {
        self.last.map_or(FriState::Off, |m| m.intf.state)
    }

    /// The quality of the last measurement (UNACCEPTABLE before any).
    #[must_use]
    pub fn quality(&self) -> Quality {
        self.last.map_or(Quality::Unacceptable, |m| m.intf.quality)
    }

    /// Handles one received datagram at `now_ns` (any monotonic clock): on success the
    /// command is encoded into `out`, ready to be sent to the cabinet. The same as
    /// [`RemoteClient::accept`] followed by [`RemoteClient::answer`] with the target as it is.
    pub fn on_datagram(
        &mut self,
        bytes: &[u8],
        now_ns: u64,
        out: &mut [u8; COMMAND_SIZE],
    ) -> Result<Reply, Rejected> {
        self.accept(bytes, now_ns)?;
        self.answer(out)
    }

    /// The first half of a cycle: decodes and checks one received datagram at `now_ns` and
    /// makes it the measurement to answer. The caller computes its target from it, sets it,
    /// then calls [`RemoteClient::answer`]: the command then answers the measurement it was
    /// computed from, in the same cycle. A measurement accepted while the previous one is
    /// unanswered counts that one as unanswered (`unanswered`).
    pub fn accept(&mut self, bytes: &[u8], now_ns: u64) -> Result<&MeasurementDatagram, Rejected> {
        let m = match MeasurementDatagram::decode(bytes) {
            Ok(m) => m,
            Err(e) => {
                self.stats.malformed += 1;
                self.stats.last_error = Some(e);
                return Err(Rejected::Malformed(e));
            }
        };
        let seq = m.header.send_seq;
        if let Some(last) = self.last_seq {
            let ahead = seq.wrapping_sub(last);
            if ahead == 0 || ahead >= 0x8000 {
                self.stats.out_of_order += 1;
                return Err(Rejected::OutOfOrder { seq, last });
            }
            self.stats.missing += u64::from(ahead - 1);
        }
        let cycle_s = self.cycle_of(&m);
        if let Some(prev) = self.last_rx_ns {
            let gap_s = now_ns.saturating_sub(prev) as f64 * 1e-9;
            if gap_s > self.config.late_factor * cycle_s {
                self.stats.late += 1;
            }
        }
        if self.pending.is_some() {
            self.stats.unanswered += 1;
        }
        self.last_seq = Some(seq);
        self.last_rx_ns = Some(now_ns);
        self.stats.received += 1;

        let dropped = m.krl.bool(KRL_BOOL_DROPPED);
        if dropped && !self.dropped_seen {
            self.stats.drops += 1;
            self.request_cmd = false;
        }
        self.dropped_seen = dropped;
        self.last = Some(m);
        Ok(self.pending.insert(m))
    }

    /// The measurement accepted and not answered yet.
    #[must_use]
    pub fn pending(&self) -> Option<&MeasurementDatagram> {
        self.pending.as_ref()
    }

    /// True iff a command sent now with the current target would carry it (the last measurement
    /// is in CMD with quality at least OK and the drives on). The servo follows its
    /// reference only then; otherwise it holds where the cabinet commands.
    #[must_use]
    pub fn may_command(&self) -> bool {
        self.last.is_some_and(|m| {
            m.intf.state == FriState::Cmd && m.intf.quality >= Quality::Ok && m.robot.drives_on()
        })
    }

    /// The second half of a cycle: encodes into `out` the command answering the pending
    /// measurement, with the target as it is now. Fails when nothing is pending.
    pub fn answer(&mut self, out: &mut [u8; COMMAND_SIZE]) -> Result<Reply, Rejected> {
        let Some(m) = self.pending else {
            return Err(Rejected::NothingPending);
        };
        let cycle_s = self.cycle_of(&m);
        let (command, commanded) = self.build(&m, cycle_s);
        if let Err(e) = command.encode(out) {
            return Err(Rejected::Unencodable(e));
        }
        self.pending = None;
        self.send_seq = self.send_seq.wrapping_add(1);
        self.stats.answered += 1;
        if commanded {
            self.stats.commanded += 1;
        } else {
            self.stats.echoed += 1;
        }
        let reply = Reply {
            measurement: m,
            command,
            commanded,
        };
        self.last_reply = Some(reply);
        Ok(reply)
    }

    fn cycle_of(&self, m: &MeasurementDatagram) -> f64 {
        let t = f64::from(m.intf.desired_msr_sample_time);
        if t.is_finite() && t > 0.0 {
            t
        } else {
            self.config.default_cycle_s
        }
    }

    /// Builds the answer to `m`: the target when allowed, otherwise the echo.
    fn build(&mut self, m: &MeasurementDatagram, cycle_s: f64) -> (CommandDatagram, bool) {
        let mut c = CommandDatagram::default();
        c.header.send_seq = self.send_seq;
        c.header.reflected_seq = m.header.send_seq;
        c.krl.set_bool(KRL_BOOL_REQUEST_CMD, self.request_cmd);
        let echo = m.data.commanded_joint_position();
        c.cmd.flags = CommandFlags(CommandFlags::JOINT_POSITION);
        c.cmd.jnt_pos = echo;
        let may_command =
            m.intf.state == FriState::Cmd && m.intf.quality >= Quality::Ok && m.robot.drives_on();
        if !may_command {
            return (c, false);
        }
        match self.target {
            Target::Hold => (c, false),
            Target::JointPosition(q) => {
                if !matches!(
                    m.robot.control,
                    ControlMode::Position | ControlMode::JointImpedance
                ) {
                    self.stats.mode_mismatch += 1;
                    return (c, false);
                }
                let mut clamped = false;
                for i in 0..JOINTS {
                    let step = self.config.max_joint_speed[i] * cycle_s;
                    let from = f64::from(echo[i]);
                    let to = q[i].clamp(from - step, from + step);
                    clamped |= to != q[i];
                    c.cmd.jnt_pos[i] = to as f32;
                }
                if clamped {
                    self.stats.clamped += 1;
                }
                (c, true)
            }
            Target::JointTorque(tau) => {
                if m.robot.control != ControlMode::JointImpedance {
                    self.stats.mode_mismatch += 1;
                    return (c, false);
                }
                c.cmd.flags = CommandFlags(
                    CommandFlags::JOINT_POSITION
                        | CommandFlags::JOINT_STIFFNESS
                        | CommandFlags::JOINT_DAMPING
                        | CommandFlags::JOINT_TORQUE,
                );
                // zero stiffness: the position part only has to stay near the arm; it follows
                // the measured joints, still within one step of the commanded position
                for i in 0..JOINTS {
                    let step = self.config.max_joint_speed[i] * cycle_s;
                    let from = f64::from(echo[i]);
                    let to = f64::from(m.data.msr_jnt_pos[i]).clamp(from - step, from + step);
                    c.cmd.jnt_pos[i] = to as f32;
                    c.cmd.add_jnt_trq[i] = tau[i] as f32;
                }
                (c, true)
            }
        }
    }
}

/// Why a [`RemoteSocket`] could not be opened.
#[derive(Debug)]
pub enum OpenError {
    /// The local address is unspecified (0.0.0.0 or ::): the client binds one interface only.
    UnspecifiedInterface,
    /// The peer address or port is unspecified.
    UnspecifiedPeer,
    /// The socket call failed.
    Io(io::Error),
}

impl std::fmt::Display for OpenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnspecifiedInterface => write!(f, "the local address must name one interface"),
            Self::UnspecifiedPeer => write!(f, "the peer address and port must be given"),
            Self::Io(e) => write!(f, "socket: {e}"),
        }
    }
}

impl std::error::Error for OpenError {}

/// What one [`RemoteSocket::poll`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polled {
    /// A measurement was answered ([`RemoteClient::last_reply`] has both datagrams).
    Answered {
        /// True iff the command carried the target.
        commanded: bool,
    },
    /// A datagram was dropped (foreign source, malformed, out of order); see the counters.
    Dropped,
    /// Nothing arrived before the read timeout.
    Idle,
}

/// What one [`RemoteSocket::receive`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// A measurement was accepted and waits for its answer ([`RemoteClient::pending`]).
    Measurement,
    /// A datagram was dropped (foreign source, malformed, out of order); see the counters.
    Dropped,
    /// Nothing arrived before the read timeout.
    Idle,
}

/// [`RemoteClient`] over a UDP socket bound to one interface, talking to one peer.
#[derive(Debug)]
pub struct RemoteSocket {
    socket: UdpSocket,
    peer: SocketAddr,
    client: RemoteClient,
    rx: [u8; 2048],
    tx: [u8; COMMAND_SIZE],
}

impl RemoteSocket {
    /// Binds `local` (one interface; port 0 picks one) and accepts datagrams only from `peer`
    /// (the cabinet's address and source port). `timeout` bounds each [`RemoteSocket::poll`]
    /// (`None` blocks).
    pub fn open(
        local: SocketAddr,
        peer: SocketAddr,
        client: RemoteClient,
        timeout: Option<Duration>,
    ) -> Result<Self, OpenError> {
        if local.ip().is_unspecified() {
            return Err(OpenError::UnspecifiedInterface);
        }
        if peer.ip().is_unspecified() || peer.port() == 0 {
            return Err(OpenError::UnspecifiedPeer);
        }
        let socket = UdpSocket::bind(local).map_err(OpenError::Io)?;
        socket.set_read_timeout(timeout).map_err(OpenError::Io)?;
        Ok(Self {
            socket,
            peer,
            client,
            rx: [0; 2048],
            tx: [0; COMMAND_SIZE],
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The state machine (target, request, counters).
    #[must_use]
    pub fn client(&self) -> &RemoteClient {
        &self.client
    }

    /// The state machine, to set the target or the request.
    pub fn client_mut(&mut self) -> &mut RemoteClient {
        &mut self.client
    }

    /// Waits for one datagram (up to the timeout) and accepts it if it is a valid measurement
    /// from the peer ([`RemoteClient::accept`]): the first half of a servo cycle. The caller
    /// then sets its target from [`RemoteClient::pending`] and calls [`RemoteSocket::answer`].
    /// `now_ns` is read after the datagram arrived.
    pub fn receive(&mut self, now_ns: impl FnOnce() -> u64) -> io::Result<Received> {
        let (len, from) = match self.socket.recv_from(&mut self.rx) {
            Ok(r) => r,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                return Ok(Received::Idle);
            }
            Err(e) => return Err(e),
        };
        if from != self.peer {
            self.client.count_foreign();
            return Ok(Received::Dropped);
        }
        let now = now_ns();
        let bytes = self.rx.get(..len).unwrap_or(&[]);
        match self.client.accept(bytes, now) {
            Ok(_) => Ok(Received::Measurement),
            Err(_) => Ok(Received::Dropped),
        }
    }

    /// Sends the command answering the accepted measurement, with the target as it is now:
    /// the second half of a servo cycle. `Ok(None)` when nothing was pending.
    pub fn answer(&mut self) -> io::Result<Option<Reply>> {
        match self.client.answer(&mut self.tx) {
            Ok(reply) => {
                self.socket.send_to(&self.tx, self.peer)?;
                Ok(Some(reply))
            }
            Err(_) => Ok(None),
        }
    }

    /// Waits for one datagram (up to the timeout); answers it if it is a valid measurement
    /// from the peer. `now_ns` is the caller's monotonic clock, read when this returns data:
    /// pass a closure so that it is read after the datagram arrived.
    pub fn poll(&mut self, now_ns: impl FnOnce() -> u64) -> io::Result<Polled> {
        let (len, from) = match self.socket.recv_from(&mut self.rx) {
            Ok(r) => r,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(Polled::Idle);
            }
            Err(e) => return Err(e),
        };
        if from != self.peer {
            self.client.count_foreign();
            return Ok(Polled::Dropped);
        }
        let now = now_ns();
        let bytes = self.rx.get(..len).unwrap_or(&[]);
        match self.client.on_datagram(bytes, now, &mut self.tx) {
            Ok(reply) => {
                self.socket.send_to(&self.tx, self.peer)?;
                Ok(Polled::Answered {
                    commanded: reply.commanded,
                })
            }
            Err(_) => Ok(Polled::Dropped),
        }
    }
}
