//! The message types of a cell: `#[repr(C)]`, fixed size, no pointers, no implicit padding.
//!
//! Every type is declared through `message!`, which also
//! - proves at compile time that the fields' sizes add up to the struct's size (no padding
//!   byte is left undefined, so two builds that agree on the fields agree on every byte);
//! - sets the iceoryx2 type name (`#[type_name(..)]`) and [`Layout::TYPE_NAME`] from one literal;
//! - records the field names, offsets and sizes that go into the layout hash
//!   ([`crate::layout_hash`]);
//! - derives `Default` (all zeros) and `all_finite()` (true iff every `f64` is finite).
//!
//! Joint arrays always have [`MAX_JOINTS`] slots; `n` says how many are used, the rest are zero.
//! Poses are vec8 of a unit dual quaternion, twists and their derivatives vec8 as in the thesis,
//! wrenches vec6 `[f; m]`.

// `#[derive(ZeroCopySend)]` expands to `unsafe impl ZeroCopySend for ..` (inside iceoryx2's
// macro, so the workspace's `unsafe_code = "deny"` does not see it). This module has no unsafe
// code of its own.
//
// Why every derived `ZeroCopySend` below is sound: the trait requires a type that is
// self-contained (no pointers, references or handles into one process's memory), has a uniform
// memory representation (`#[repr(C)]`) and can be read by another process as it was written.
// Every type here is `#[repr(C)]` and built only of `u8`, `u32`, `u64`, `f64`, arrays of those
// and other types of this module; the `const` assertion each `message!` emits proves there are no
// padding bytes; the derive itself checks that every field implements `ZeroCopySend`.

use iceoryx2::prelude::ZeroCopySend;

/// Fixed number of joint slots in every message (the LWR4+ has 7; `n` says how many are used).
pub const MAX_JOINTS: usize = 7;

/// Length of [`CellStatus::text`] in bytes.
pub const STATUS_TEXT_LEN: usize = 96;

/// The compile-time facts about a message type that its layout hash is made of.
pub trait Layout: Sized {
    /// The type name given to iceoryx2 (`#[type_name(..)]`), shared by every program of the cell.
    const TYPE_NAME: &'static str;
    /// Bumped by hand when the meaning of a field changes without its name or size changing.
    const VERSION: u32;
    /// Field names, `;`-separated, in declaration order.
    const FIELDS: &'static str;
    /// Byte offset of each field, in declaration order.
    const OFFSETS: &'static [usize];
    /// Size in bytes of each field, in declaration order.
    const SIZES: &'static [usize];
}

/// A message as bytes off the host (the Zenoh gateway's native view, `crates/remote`): the
/// fields in declaration order, each little-endian, no padding. On a little-endian host (the
/// cell runs on x86_64 and aarch64) these are exactly the bytes of the message in shared memory
/// (the `wire_bytes_are_the_memory_bytes` test), without reading memory as bytes.
pub trait Wire: Sized {
    /// The message's bytes ([`size_of::<Self>()`](core::mem::size_of) of them).
    fn to_bytes(&self) -> Vec<u8>;
    /// The message from its bytes; `None` unless `bytes` is exactly one message long.
    fn from_bytes(bytes: &[u8]) -> Option<Self>;
}

/// A field of a message: zero value and finiteness (private helper of `message!`).
pub(crate) trait Field: Copy {
    /// The all-zero value.
    fn zero() -> Self;
    /// True iff every `f64` inside is finite.
    fn finite(&self) -> bool;
    /// Appends the value's bytes as they lie in memory on a little-endian host (the cell's
    /// wire form off the host: [`Wire`]).
    fn put(&self, out: &mut Vec<u8>);
    /// Reads a value back from the front of `bytes`, advancing it; `None` when too short.
    fn take(bytes: &mut &[u8]) -> Option<Self>;
}

/// Splits the first `N` bytes off `bytes`.
fn take_array<const N: usize>(bytes: &mut &[u8]) -> Option<[u8; N]> {
    let (head, rest) = bytes.split_first_chunk::<N>()?;
    *bytes = rest;
    Some(*head)
}

impl Field for u8 {
    fn zero() -> Self {
        0
    }
    fn finite(&self) -> bool {
        true
    }
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(bytes: &mut &[u8]) -> Option<Self> {
        take_array(bytes).map(u8::from_le_bytes)
    }
}

impl Field for u32 {
    fn zero() -> Self {
        0
    }
    fn finite(&self) -> bool {
        true
    }
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(bytes: &mut &[u8]) -> Option<Self> {
        take_array(bytes).map(u32::from_le_bytes)
    }
}

impl Field for u64 {
    fn zero() -> Self {
        0
    }
    fn finite(&self) -> bool {
        true
    }
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(bytes: &mut &[u8]) -> Option<Self> {
        take_array(bytes).map(u64::from_le_bytes)
    }
}

impl Field for f64 {
    fn zero() -> Self {
        0.0
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(bytes: &mut &[u8]) -> Option<Self> {
        take_array(bytes).map(f64::from_le_bytes)
    }
}

impl<T: Field, const N: usize> Field for [T; N] {
    fn zero() -> Self {
        [T::zero(); N]
    }
    fn finite(&self) -> bool {
        self.iter().all(Field::finite)
    }
    fn put(&self, out: &mut Vec<u8>) {
        for v in self {
            v.put(out);
        }
    }
    fn take(bytes: &mut &[u8]) -> Option<Self> {
        let mut a = [T::zero(); N];
        for v in &mut a {
            *v = T::take(bytes)?;
        }
        Some(a)
    }
}

/// Declares a message type; see the module documentation.
macro_rules! message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident : type_name $type_name:tt, version $version:literal {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        // No implicit padding: the fields' sizes add up to the struct's size.
        const _: () = assert!(
            core::mem::size_of::<$name>() == 0 $(+ core::mem::size_of::<$ty>())*,
            concat!(stringify!($name), " has padding: add an explicit `reserved` field")
        );

        impl Layout for $name {
            const TYPE_NAME: &'static str = $type_name;
            const VERSION: u32 = $version;
            const FIELDS: &'static str = concat!($(stringify!($field), ";",)*);
            const OFFSETS: &'static [usize] = &[$(core::mem::offset_of!($name, $field),)*];
            const SIZES: &'static [usize] = &[$(core::mem::size_of::<$ty>(),)*];
        }

        impl Field for $name {
            fn zero() -> Self {
                Self { $($field: Field::zero(),)* }
            }
            fn finite(&self) -> bool {
                true $(&& Field::finite(&self.$field))*
            }
            fn put(&self, out: &mut Vec<u8>) {
                $( Field::put(&self.$field, out); )*
            }
            fn take(bytes: &mut &[u8]) -> Option<Self> {
                Some(Self { $($field: Field::take(bytes)?,)* })
            }
        }

        impl Wire for $name {
            fn to_bytes(&self) -> Vec<u8> {
                let mut out = Vec::with_capacity(core::mem::size_of::<Self>());
                Field::put(self, &mut out);
                out
            }
            fn from_bytes(bytes: &[u8]) -> Option<Self> {
                if bytes.len() != core::mem::size_of::<Self>() {
                    return None;
                }
                let mut rest = bytes;
                <Self as Field>::take(&mut rest)
            }
        }

        impl Default for $name {
            /// All zeros (for the header: sequence 0, timestamp 0, not valid).
            fn default() -> Self {
                <Self as Field>::zero()
            }
        }

        impl $name {
            /// True iff every `f64` field is finite.
            #[must_use]
            pub fn all_finite(&self) -> bool {
                <Self as Field>::finite(self)
            }
        }
    };
}

message! {
    /// Every message starts with this.
    pub struct Header : type_name "dqcell::Header/v1", version 1 {
        /// Per publisher, incremented by one for every message; a gap means lost samples.
        pub sequence: u64,
        /// `CLOCK_MONOTONIC` in nanoseconds ([`crate::monotonic_ns`]), comparable across the
        /// processes of one host.
        pub timestamp_ns: u64,
        /// 1 valid, 0 not. A reader ignores the payload of an invalid message.
        pub valid: u32,
        /// Zero.
        pub reserved: u32,
    }
}

impl Header {
    /// A header with the given sequence number, timestamp and validity.
    #[must_use]
    pub const fn new(sequence: u64, timestamp_ns: u64, valid: bool) -> Self {
        Self {
            sequence,
            timestamp_ns,
            valid: valid as u32,
            reserved: 0,
        }
    }

    /// A header stamped now ([`crate::monotonic_ns`]).
    #[must_use]
    pub fn now(sequence: u64, valid: bool) -> Self {
        Self::new(sequence, crate::monotonic_ns(), valid)
    }

    /// True iff `valid == 1`.
    #[must_use]
    pub const fn is_valid(&self) -> bool {
        self.valid == 1
    }

    /// Nanoseconds from this header's timestamp to `now_ns` (0 if `now_ns` is earlier).
    #[must_use]
    pub const fn age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.timestamp_ns)
    }
}

message! {
    /// Cycle statistics of a periodic loop since it started.
    pub struct CycleStats : type_name "dqcell::CycleStats/v1", version 1 {
        /// Cycles run.
        pub cycles: u64,
        /// Cycles whose compute time ran past the next deadline.
        pub overruns: u64,
        /// Wake-up lateness (actual wake-up minus deadline), median, ns.
        pub lateness_p50_ns: u64,
        /// Wake-up lateness, 99th percentile, ns.
        pub lateness_p99_ns: u64,
        /// Wake-up lateness, maximum, ns.
        pub lateness_max_ns: u64,
        /// Compute time per cycle, median, ns.
        pub compute_p50_ns: u64,
        /// Compute time per cycle, 99th percentile, ns.
        pub compute_p99_ns: u64,
        /// Compute time per cycle, maximum, ns.
        pub compute_max_ns: u64,
    }
}

message! {
    /// Servo -> robot link (simulator or hardware bridge): the command of one cycle.
    pub struct JointCommand : type_name "dqcell::JointCommand/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// Joints used (at most [`MAX_JOINTS`]).
        pub n: u32,
        /// [`JointCommand::MODE_POSITION`] or [`JointCommand::MODE_TORQUE`].
        pub mode: u32,
        /// Commanded joint positions, rad (position mode).
        pub q: [f64; MAX_JOINTS],
        /// Commanded joint velocities, rad/s (feed-forward, position mode).
        pub qd: [f64; MAX_JOINTS],
        /// Commanded joint torques, N m (torque mode).
        pub tau: [f64; MAX_JOINTS],
        /// The timestamp of the compliant reference this command followed (0: none, it
        /// holds): links a command to the reference, and so to the wrench, it used.
        pub reference_stamp_ns: u64,
    }
}

impl JointCommand {
    /// `mode`: joint positions are commanded.
    pub const MODE_POSITION: u32 = 0;
    /// `mode`: joint torques are commanded.
    pub const MODE_TORQUE: u32 = 1;
}

message! {
    /// Robot link -> servo: the joints measured in answer to a command.
    pub struct JointMeasurement : type_name "dqcell::JointMeasurement/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// Joints used (at most [`MAX_JOINTS`]).
        pub n: u32,
        /// Zero.
        pub reserved: u32,
        /// Measured joint positions, rad.
        pub q: [f64; MAX_JOINTS],
        /// Measured joint torques, N m.
        pub tau: [f64; MAX_JOINTS],
        /// `header.sequence` of the [`JointCommand`] this measurement answers (lockstep).
        pub command_sequence: u64,
    }
}

message! {
    /// F/T sensor (simulated or the Net F/T driver) -> admittance: one raw sample.
    pub struct FtSample : type_name "dqcell::FtSample/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// The sensor's own sample counter (RDT sequence for a Net F/T).
        pub sensor_sequence: u64,
        /// Wrench in the sensor frame, `[f; m]`, N and N m.
        pub wrench: [f64; 6],
    }
}

message! {
    /// Servo -> all: the robot's state once per servo cycle.
    pub struct RobotState : type_name "dqcell::RobotState/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// Joints used (at most [`MAX_JOINTS`]).
        pub n: u32,
        /// The servo's mode: [`RobotState::STARTING`], [`RobotState::TRACKING`] (following the
        /// compliant reference) or [`RobotState::HOLDING`].
        pub mode: u32,
        /// Measured joint positions, rad.
        pub q: [f64; MAX_JOINTS],
        /// Filtered joint velocities, rad/s.
        pub qd: [f64; MAX_JOINTS],
        /// Measured joint torques, N m.
        pub tau: [f64; MAX_JOINTS],
        /// End-effector pose x, vec8 of a unit dual quaternion.
        pub pose: [f64; 8],
        /// The servo loop's statistics.
        pub cycle: CycleStats,
    }
}

impl RobotState {
    /// `mode`: no measurement yet.
    pub const STARTING: u32 = 0;
    /// `mode`: following the compliant reference.
    pub const TRACKING: u32 = 1;
    /// `mode`: holding (decelerating, or at rest), for a stale or invalid reference or a
    /// supervisor hold.
    pub const HOLDING: u32 = 2;
}

message! {
    /// Admittance -> all: the wrench pipeline's input and output.
    pub struct WrenchState : type_name "dqcell::WrenchState/v1", version 2 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// The raw sensor wrench, sensor frame, `[f; m]`.
        pub raw: [f64; 6],
        /// The compensated wrench at the control frame, `[f; m]` (what the admittance uses).
        pub compensated: [f64; 6],
        /// What the pipeline removed (bias and tool weight), `[f; m]`.
        pub removed: [f64; 6],
        /// Samples refused by validation since start.
        pub invalid_samples: u64,
        /// Cause of the last refused sample (0: none).
        pub last_error: u32,
        /// Of the refused samples, those not finite (NaN, infinity), since start (saturating).
        pub not_finite_samples: u32,
    }
}

message! {
    /// Admittance -> servo: the compliant reference x_c with its derivatives.
    pub struct CompliantReference : type_name "dqcell::CompliantReference/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// Compliant pose x_c, vec8.
        pub x: [f64; 8],
        /// Its first derivative, vec8.
        pub dx: [f64; 8],
        /// Its second derivative, vec8.
        pub ddx: [f64; 8],
        /// The reference may be used until `header.timestamp_ns + valid_for_ns`; after that the
        /// servo holds.
        pub valid_for_ns: u64,
        /// The desired pose x_d it was bent from, vec8 (for observers).
        pub goal: [f64; 8],
        /// The sensor sequence number of the newest F/T sample it used (0: none): links a
        /// reference to the wrench that shaped it (the pipeline's latency is measured by it).
        pub wrench_sequence: u64,
    }
}

message! {
    /// Clients -> admittance: the desired pose.
    pub struct Goal : type_name "dqcell::Goal/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// [`Goal::KIND_TRAJECTORY`] or [`Goal::KIND_TARGET`].
        pub kind: u32,
        /// Zero.
        pub reserved: u32,
        /// x_d, vec8.
        pub x: [f64; 8],
        /// dx_d, vec8 (trajectory samples).
        pub dx: [f64; 8],
        /// ddx_d, vec8 (trajectory samples).
        pub ddx: [f64; 8],
        /// Time to reach a target pose, s (targets).
        pub duration_s: f64,
    }
}

impl Goal {
    /// `kind`: a trajectory sample (x, dx, ddx).
    pub const KIND_TRAJECTORY: u32 = 0;
    /// `kind`: a target pose reached over `duration_s`.
    pub const KIND_TARGET: u32 = 1;
}

message! {
    /// Supervisor -> all: what the cell shall do.
    pub struct SupervisorCommand : type_name "dqcell::SupervisorCommand/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// [`SupervisorCommand::RUN`], [`SupervisorCommand::HOLD`] or [`SupervisorCommand::STOP`].
        pub command: u32,
        /// Zero.
        pub reserved: u32,
    }
}

impl SupervisorCommand {
    /// `command`: run.
    pub const RUN: u32 = 0;
    /// `command`: hold position.
    pub const HOLD: u32 = 1;
    /// `command`: stop.
    pub const STOP: u32 = 2;
}

message! {
    /// Supervisor -> clients: the cell's state and why.
    pub struct CellStatus : type_name "dqcell::CellStatus/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// [`CellStatus::STARTING`], [`CellStatus::RUNNING`], [`CellStatus::HOLDING`] or
        /// [`CellStatus::STOPPED`].
        pub state: u32,
        /// Why the cell is in this state (0: no fault).
        pub cause: u32,
        /// The limit that was crossed, if any.
        pub limit: f64,
        /// The value that crossed it.
        pub value: f64,
        /// UTF-8, NUL-padded ([`CellStatus::set_text`], [`CellStatus::text`]).
        pub text: [u8; STATUS_TEXT_LEN],
        /// Bit `1 << (Process as u32)` set for every process seen alive.
        pub alive: u32,
        /// Zero.
        pub reserved: u32,
    }
}

impl CellStatus {
    /// `state`: starting.
    pub const STARTING: u32 = 0;
    /// `state`: running.
    pub const RUNNING: u32 = 1;
    /// `state`: holding.
    pub const HOLDING: u32 = 2;
    /// `state`: stopped.
    pub const STOPPED: u32 = 3;

    /// Sets `text`: `s` cut to at most [`STATUS_TEXT_LEN`] bytes at a character boundary,
    /// NUL-padded. Returns true iff `s` fitted whole.
    pub fn set_text(&mut self, s: &str) -> bool {
        let mut end = s.len().min(STATUS_TEXT_LEN);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let bytes = &s.as_bytes()[..end];
        self.text = [0; STATUS_TEXT_LEN];
        self.text[..end].copy_from_slice(bytes);
        end == s.len()
    }

    /// `text` up to its first NUL; if a peer wrote invalid UTF-8, its longest valid prefix.
    #[must_use]
    pub fn text(&self) -> &str {
        let len = self
            .text
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(STATUS_TEXT_LEN);
        let bytes = &self.text[..len];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

message! {
    /// Every process -> supervisor (one service, many publishers).
    pub struct Heartbeat : type_name "dqcell::Heartbeat/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// The sender: `Process as u32`.
        pub process: u32,
        /// [`Heartbeat::STARTING`], [`Heartbeat::READY`], [`Heartbeat::RUNNING`],
        /// [`Heartbeat::HOLDING`] or [`Heartbeat::STOPPING`].
        pub state: u32,
        /// The sender's loop statistics (zeros for a process without a periodic loop).
        pub cycle: CycleStats,
    }
}

impl Heartbeat {
    /// `state`: starting.
    pub const STARTING: u32 = 0;
    /// `state`: ready.
    pub const READY: u32 = 1;
    /// `state`: running.
    pub const RUNNING: u32 = 2;
    /// `state`: holding.
    pub const HOLDING: u32 = 3;
    /// `state`: stopping.
    pub const STOPPING: u32 = 4;

    /// The sender, if `process` names one.
    #[must_use]
    pub const fn sender(&self) -> Option<Process> {
        Process::from_u32(self.process)
    }
}

message! {
    /// Client tools -> simulator: push the simulated arm.
    pub struct SimPush : type_name "dqcell::SimPush/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// Wrench in the reference frame at the end-effector, `[f; m]`, N and N m.
        pub wrench: [f64; 6],
        /// How long to apply it, s.
        pub duration_s: f64,
    }
}

message! {
    /// Client tools -> supervisor and admittance: an operator's command. The supervisor takes
    /// [`OperatorCommand::HOLD`], [`OperatorCommand::RESUME`] and [`OperatorCommand::RESET`];
    /// the admittance [`OperatorCommand::TARE`] and [`OperatorCommand::TOOL`].
    pub struct OperatorCommand : type_name "dqcell::OperatorCommand/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// What to do.
        pub command: u32,
        /// Zero.
        pub reserved: u32,
        /// Arguments: [`OperatorCommand::TOOL`]: mass (kg), centre of mass x, y, z in the
        /// sensor frame (m); zero otherwise.
        pub values: [f64; 8],
    }
}

impl OperatorCommand {
    /// Hold the cell until [`OperatorCommand::RESUME`].
    pub const HOLD: u32 = 1;
    /// Release an operator's hold.
    pub const RESUME: u32 = 2;
    /// Clear the latched stops (the cell runs again once no limit is crossed).
    pub const RESET: u32 = 3;
    /// Tare the wrench pipeline (the tool's weight accounted for).
    pub const TARE: u32 = 4;
    /// A tool change: `values[0]` mass, `values[1..4]` centre of mass.
    pub const TOOL: u32 = 5;
}

message! {
    /// Admittance -> supervisor: the law's energy account for the passivity monitor
    /// (Theorem 4.1): `dE/dt = P - zeta^T B_d zeta <= P`.
    pub struct AdmittanceEnergy : type_name "dqcell::AdmittanceEnergy/v1", version 1 {
        /// Sequence (the servo cycle answered), timestamp, validity.
        pub header: Header,
        /// The stored energy `E = K + U` now, J.
        pub energy: f64,
        /// The power the wrench puts in through the port, `-zeta^T I# varsigma^c`, W.
        pub port_power: f64,
        /// The work put in through the port since the process started, J.
        pub port_work: f64,
        /// The energy the law itself generated since the process started: the sum over its
        /// steps of `dE - port work` (resets of the law, which restart its state, not counted),
        /// J. A passive law keeps it from rising.
        pub generated: f64,
        /// When the admittance process started (monotonic ns): a new value is a new account.
        pub started_ns: u64,
    }
}

message! {
    /// Client tools -> admittance: a new gain set for the running law (validated; a refused
    /// set leaves the running one).
    pub struct AdmittanceGains : type_name "dqcell::AdmittanceGains/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// [`AdmittanceGains::ACLOG`], [`AdmittanceGains::ACLOG_ONLY`] or
        /// [`AdmittanceGains::ACIM`]; must be the running law.
        pub law: u32,
        /// Zero.
        pub reserved: u32,
        /// The inertia's diagonal, rotation first.
        pub inertia: [f64; 6],
        /// The damping's diagonal, rotation first.
        pub damping: [f64; 6],
        /// The stiffness's diagonal, rotation first (ACLog, ACIm: `K_phi` then `K_p`).
        pub stiffness: [f64; 6],
    }
}

impl AdmittanceGains {
    /// `law`: ACLog (4.20).
    pub const ACLOG: u32 = 0;
    /// `law`: ACLogOnly (4.2).
    pub const ACLOG_ONLY: u32 = 1;
    /// `law`: ACIm (D.1).
    pub const ACIM: u32 = 2;
}

message! {
    /// Client tools and tests -> simulator: a fault of the simulated wrist sensor (or of the
    /// simulated robot: [`SimFault::DRIVES_OFF`]).
    pub struct SimFault : type_name "dqcell::SimFault/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// [`SimFault::NAN`], [`SimFault::INFINITE`], [`SimFault::SPIKE`],
        /// [`SimFault::FREEZE`], [`SimFault::BIAS_STEP`] or [`SimFault::DRIVES_OFF`].
        pub kind: u32,
        /// Zero.
        pub reserved: u32,
        /// The spike or the bias step, `[f; m]`, sensor frame, N and N m.
        pub value: [f64; 6],
        /// How long (NaN, infinity, freeze, drives off), s.
        pub duration_s: f64,
    }
}

impl SimFault {
    /// Every channel NaN for `duration_s` (the simulator's topic; RDT carries integers).
    pub const NAN: u32 = 1;
    /// Every channel +infinity for `duration_s` (RDT: saturated counts instead).
    pub const INFINITE: u32 = 2;
    /// `value` added to one sample.
    pub const SPIKE: u32 = 3;
    /// No new sample for `duration_s` (the sensor's sequence does not advance).
    pub const FREEZE: u32 = 4;
    /// `value` added to every sample from now on.
    pub const BIAS_STEP: u32 = 5;
    /// Not the sensor's: the simulated robot does not take commands for `duration_s` (its
    /// drives off, the brakes on: the arm stands, the sensor goes on sampling). Over FRI the
    /// simulated cabinet powers its drives off (it leaves command mode, and enters it again
    /// when they are back on); over shared memory the simulator marks its measurements invalid.
    pub const DRIVES_OFF: u32 = 6;
}

message! {
    /// Servo -> all: why the servo holds and how its robot link is doing, every
    /// [`ServoStatus::PERIOD_MS`] and at each change of either; the servo's receive-to-answer
    /// time (from a measurement received to its answer sent), a histogram like its cycle
    /// statistics.
    pub struct ServoStatus : type_name "dqcell::ServoStatus/v1", version 1 {
        /// Sequence, timestamp, validity.
        pub header: Header,
        /// The servo's mode, as [`RobotState::mode`].
        pub mode: u32,
        /// Why it holds: [`ServoStatus::TRACKING`] (it does not) or a `HOLD_*` reason.
        pub hold: u32,
        /// The robot link's state: a `LINK_*` value.
        pub link_state: u32,
        /// FRI's connection quality over its window: 0 UNACCEPTABLE, 1 BAD, 2 OK, 3 PERFECT
        /// (shared memory: 3).
        pub link_quality: u32,
        /// Receive-to-answer time, median, ns.
        pub answer_p50_ns: u64,
        /// Receive-to-answer time, 99th percentile, ns.
        pub answer_p99_ns: u64,
        /// Receive-to-answer time, maximum, ns.
        pub answer_max_ns: u64,
        /// Measurements answered.
        pub answered: u64,
        /// Drops of the link from commanding to not commanding (FRI: CMD to MON).
        pub drops: u64,
        /// Times the servo asked for command mode again after a drop (FRI's re-arms).
        pub rearms: u64,
        /// Measurements missing (FRI: gaps in the cabinet's sequence).
        pub missing: u64,
        /// Measurements that came late (FRI: past `fri.late_factor` cycles).
        pub late: u64,
        /// Measurements refused (not finite, the wrong size, not decodable).
        pub refused: u64,
    }
}

impl ServoStatus {
    /// How often it is published at the least (ms).
    pub const PERIOD_MS: u64 = 10;
    /// `hold`: the servo follows the reference.
    pub const TRACKING: u32 = 0;
    /// `hold`: no reference received yet.
    pub const HOLD_NO_REFERENCE: u32 = 1;
    /// `hold`: the newest reference is older than its horizon.
    pub const HOLD_STALE_REFERENCE: u32 = 2;
    /// `hold`: the newest reference is marked invalid or is not finite (or not a pose).
    pub const HOLD_INVALID_REFERENCE: u32 = 3;
    /// `hold`: no fresh `run` from the supervisor (it says hold or stop, or is silent).
    pub const HOLD_SUPERVISOR: u32 = 4;
    /// `hold`: the inner loop refused the step (singular, not finite).
    pub const HOLD_INNER_LOOP: u32 = 5;
    /// `hold`: the robot link does not take commands now (see `link_state`, `link_quality`).
    pub const HOLD_LINK: u32 = 6;
    /// `hold`: no measurement from the robot within the link's wait.
    pub const HOLD_NO_MEASUREMENT: u32 = 7;
    /// `hold`: the robot's measurement was refused (not finite, the wrong size).
    pub const HOLD_MEASUREMENT_REFUSED: u32 = 8;
    /// `hold`: the servo is starting (no measurement yet).
    pub const HOLD_STARTING: u32 = 9;

    /// `link_state`: commands are carried out.
    pub const LINK_COMMANDING: u32 = 0;
    /// `link_state`: FRI in monitor mode (or the simulator not taking commands).
    pub const LINK_MONITOR: u32 = 1;
    /// `link_state`: FRI in command mode, but the quality is below OK or the drives are off.
    pub const LINK_NOT_READY: u32 = 2;
    /// `link_state`: the link has not heard from the robot (starting, or gone).
    pub const LINK_SILENT: u32 = 3;
}

message! {
    /// Admittance -> all: the gain set in force, at start, in answer to each
    /// [`AdmittanceGains`] request (applied or refused, and why), and once a second (so a late
    /// reader, `cellctl record`, has it). With the admittance's period, for a replay of its law.
    pub struct AdmittanceGainsInForce : type_name "dqcell::AdmittanceGainsInForce/v1", version 1 {
        /// Sequence (per publication), timestamp, validity.
        pub header: Header,
        /// The request answered: its header's `sequence` (0 with [`AdmittanceGainsInForce::START`]
        /// and [`AdmittanceGainsInForce::PERIODIC`]).
        pub request_sequence: u64,
        /// The request answered: its header's `timestamp_ns` (with `request_sequence`, what a
        /// client matches its own request by; 0 when none).
        pub request_stamp_ns: u64,
        /// [`AdmittanceGainsInForce::START`], [`AdmittanceGainsInForce::APPLIED`],
        /// [`AdmittanceGainsInForce::REFUSED`] or [`AdmittanceGainsInForce::PERIODIC`].
        pub outcome: u32,
        /// Why a request was refused: a [`crate::cause::GainRefusal`] code (0: not refused).
        pub cause: u32,
        /// The law running: an [`AdmittanceGains`] `law` value.
        pub law: u32,
        /// Zero.
        pub reserved: u32,
        /// The inertia's diagonal in force, rotation first.
        pub inertia: [f64; 6],
        /// The damping's diagonal in force, rotation first.
        pub damping: [f64; 6],
        /// The stiffness's diagonal in force, rotation first (ACLog, ACIm: `K_phi` then `K_p`).
        pub stiffness: [f64; 6],
        /// The admittance law's step `dt` (its period), ns.
        pub period_ns: u64,
        /// The servo cycle of the first admittance cycle run with these gains (the
        /// [`AdmittanceEnergy`] sequence from which its account carries the energy jump).
        pub cycle: u64,
        /// When the admittance process started ([`AdmittanceEnergy::started_ns`]: its account).
        pub started_ns: u64,
        /// The law's stored energy just before the change, J (= `energy_after` unless applied).
        pub energy_before: f64,
        /// The law's stored energy just after it, J: the jump is a change of the storage
        /// function, not work of the law, and is not counted in
        /// [`AdmittanceEnergy::generated`].
        pub energy_after: f64,
        /// Why, in words (the refused key and value), UTF-8, NUL-padded.
        pub text: [u8; STATUS_TEXT_LEN],
    }
}

impl AdmittanceGainsInForce {
    /// `outcome`: the gains the admittance started with (`[admittance.law]`).
    pub const START: u32 = 0;
    /// `outcome`: the request was applied; these are its gains.
    pub const APPLIED: u32 = 1;
    /// `outcome`: the request was refused; the running gains (these) are kept.
    pub const REFUSED: u32 = 2;
    /// `outcome`: the gains in force, said again (once a second).
    pub const PERIODIC: u32 = 3;

    /// Sets `text` as [`CellStatus::set_text`] does. Returns true iff `s` fitted whole.
    pub fn set_text(&mut self, s: &str) -> bool {
        let mut end = s.len().min(STATUS_TEXT_LEN);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.text = [0; STATUS_TEXT_LEN];
        self.text[..end].copy_from_slice(&s.as_bytes()[..end]);
        end == s.len()
    }

    /// `text` up to its first NUL (its longest valid UTF-8 prefix).
    #[must_use]
    pub fn text(&self) -> &str {
        let len = self
            .text
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(STATUS_TEXT_LEN);
        let bytes = &self.text[..len];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

message! {
    /// Servo -> all, about ten times a second, after the cycle's answer: the inner loop's
    /// conditioning at the measured joints `q`: cond(M) against cond(M + D) (Theorem 4.3,
    /// Fig. 5.15), or the manipulability of the arm in position mode.
    pub struct InnerLoopConditioning : type_name "dqcell::InnerLoopConditioning/v1", version 1 {
        /// Sequence (the servo cycle measured), timestamp, validity.
        pub header: Header,
        /// Joints used (at most [`MAX_JOINTS`]).
        pub n: u32,
        /// [`JointCommand::MODE_POSITION`] or [`JointCommand::MODE_TORQUE`].
        pub mode: u32,
        /// The joints it was computed at, rad.
        pub q: [f64; MAX_JOINTS],
        /// Torque mode: `cond(M(q))` (2-norm, nominal `M` without motor inertia); 0 in
        /// position mode.
        pub cond_mass: f64,
        /// Torque mode: the condition number of the inertia the law models: TAC (ACD)
        /// `cond(M(q) + D)`, `D = U diag(a_hat) U^T` (Theorem 4.3); TPID and TIDFL `cond(M(q))`;
        /// 0 in position mode.
        pub cond_model: f64,
        /// Position mode: the manipulability `sqrt(det(J_g J_g^T))` of the 6 x n geometric
        /// Jacobian (angular then linear velocity); 0 in torque mode.
        pub manipulability: f64,
    }
}

/// The processes of a cell.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Process {
    /// The servo (inner loop, talks to the robot).
    Servo = 0,
    /// The admittance (outer loop).
    Admittance = 1,
    /// The supervisor.
    Supervisor = 2,
    /// The simulated robot and sensor.
    Sim = 3,
    /// A client tool (`cellctl`, tests).
    Client = 4,
    /// The Zenoh gateway (`dqcell gateway`): the cell's view beyond the host. It attaches as a
    /// subscriber, as a client does, and no one needs it to run the cell.
    Gateway = 5,
}

impl Process {
    /// Every process, in `u32` order.
    pub const ALL: [Process; 6] = [
        Process::Servo,
        Process::Admittance,
        Process::Supervisor,
        Process::Sim,
        Process::Client,
        Process::Gateway,
    ];

    /// Lower-case name, as used in node names (`<cell>/<name>`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Process::Servo => "servo",
            Process::Admittance => "admittance",
            Process::Supervisor => "supervisor",
            Process::Sim => "sim",
            Process::Client => "client",
            Process::Gateway => "gateway",
        }
    }

    /// The process with this number, if any.
    #[must_use]
    pub const fn from_u32(value: u32) -> Option<Process> {
        match value {
            0 => Some(Process::Servo),
            1 => Some(Process::Admittance),
            2 => Some(Process::Supervisor),
            3 => Some(Process::Sim),
            4 => Some(Process::Client),
            5 => Some(Process::Gateway),
            _ => None,
        }
    }

    /// The process with this name, if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Process> {
        Process::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Its bit in [`CellStatus::alive`]: `1 << (self as u32)`.
    #[must_use]
    pub const fn bit(self) -> u32 {
        1 << (self as u32)
    }
}

impl core::fmt::Display for Process {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}
