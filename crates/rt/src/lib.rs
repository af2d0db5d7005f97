//! The cell's periodic real-time loop (`docs/realtime.md`): the servo's 1 kHz and the
//! admittance's 500 Hz cycles.
//!
//! - [`prepare`] sets the loop thread's SCHED_FIFO priority, CPU affinity and the process's
//!   `mlockall` from a [`LoopConfig`], refusing ([`Strictness::Required`]) or downgrading
//!   ([`Strictness::BestEffort`]) what the kernel does not permit, and says in [`Applied`] what
//!   really took effect.
//! - [`PeriodicLoop`] sleeps to absolute deadlines (`clock_nanosleep(CLOCK_MONOTONIC,
//!   TIMER_ABSTIME)`, `next += period`, no drift); a wake a whole period late or more is an
//!   overrun: counted, the deadlines it passed skipped, never caught up in a burst
//!   ([`Deadlines`]). [`Mode::Lockstep`] runs the same body without sleeping, for tests and the
//!   simulator's lockstep mode.
//! - [`CycleStatistics`] keeps wake-up lateness and compute time in fixed-memory log-linear
//!   histograms (1 us to 134 ms, 32 buckets per octave: percentiles within 1/64 of the value),
//!   with the counts of cycles, overruns and missed cycles; [`CycleStatistics::snapshot`] gives
//!   the plain [`CycleStatsSnapshot`] the processes publish (the bus's `CycleStats` fields).
//!   Nothing is logged per cycle.
//! - [`WakeTrace`] keeps every wake (deadline, lateness) in memory reserved up front, for a
//!   benchmark that compares parts of one run (`DQCELL_SERVO_TRACE`, docs/performance.md).
//!
//! ```no_run
//! use core::ops::ControlFlow;
//! use rt::{LoopConfig, PeriodicLoop, Strictness, prepare};
//!
//! let config = LoopConfig {
//!     period_ns: 1_000_000,
//!     priority: Some(80),
//!     cpu: Some(1),
//!     lock_memory: true,
//!     policy: Strictness::Required,
//! };
//! config.validate()?;                 // at configuration load
//! let applied = prepare(&config)?;    // on the loop's thread
//! println!("servo loop: {applied}");  // SCHED_FIFO 80, CPU 1, memory locked
//! let mut lp = PeriodicLoop::new(config.period_ns)?;
//! lp.run(|wake| {
//!     // ... one servo cycle ...
//!     if wake.cycle == 60_000 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
//! });
//! let published = lp.stats().snapshot();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! All `unsafe` code (the libc calls) is in one private module, each block with its `SAFETY`
//! argument.

mod cpu;
mod periodic;
mod setup;
mod stats;
#[allow(unsafe_code)]
mod sys;
mod trace;

pub use cpu::CpuMask;
pub use periodic::{Deadlines, Mode, PeriodicLoop, PeriodicLoopNewError, Wake};
pub use setup::{
    Applied, Downgraded, FIFO_PRIORITIES, LoopConfig, LoopConfigError, MAX_PERIOD_NS,
    MIN_PERIOD_NS, RtSetupError, Scheduling, Strictness, allowed_cpus, current_scheduling, prepare,
};
pub use stats::{CycleStatistics, CycleStatsSnapshot, Histogram, Percentiles};
pub use trace::{TracedWake, WakeTrace};
