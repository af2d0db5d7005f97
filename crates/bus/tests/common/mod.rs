//! Helpers shared by the bus tests.
#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};

use bus::{
    CellStatus, CompliantReference, CycleStats, FtSample, Goal, Header, Heartbeat, JointCommand,
    JointMeasurement, RobotState, SimPush, SupervisorCommand, WrenchState,
};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A cell name no other test (thread or process) uses: `t<pid>-<n>`.
pub fn unique_cell(tag: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = format!("t{}-{n}-{tag}", std::process::id());
    name.chars().take(bus::MAX_CELL_NAME_LEN).collect()
}

/// Distinct non-zero values.
pub struct Values(f64);

impl Values {
    pub fn new() -> Self {
        Values(0.125)
    }
    pub fn next(&mut self) -> f64 {
        self.0 += 1.0;
        self.0
    }
    pub fn array<const N: usize>(&mut self) -> [f64; N] {
        std::array::from_fn(|_| self.next())
    }
}

pub fn header(sequence: u64) -> Header {
    Header::new(sequence, 1_000 + sequence, true)
}

pub fn cycle(v: &mut Values) -> CycleStats {
    let mut u = || v.next() as u64;
    CycleStats {
        cycles: u(),
        overruns: u(),
        lateness_p50_ns: u(),
        lateness_p99_ns: u(),
        lateness_max_ns: u(),
        compute_p50_ns: u(),
        compute_p99_ns: u(),
        compute_max_ns: u(),
    }
}

pub fn joint_command(v: &mut Values) -> JointCommand {
    JointCommand {
        header: header(3),
        n: 7,
        mode: JointCommand::MODE_TORQUE,
        q: v.array(),
        qd: v.array(),
        tau: v.array(),
        reference_stamp_ns: 123_456_789,
    }
}

pub fn joint_measurement(v: &mut Values) -> JointMeasurement {
    JointMeasurement {
        header: header(4),
        n: 6,
        reserved: 0,
        q: v.array(),
        tau: v.array(),
        command_sequence: 3,
    }
}

pub fn ft_sample(v: &mut Values) -> FtSample {
    FtSample {
        header: header(5),
        sensor_sequence: 77,
        wrench: v.array(),
    }
}

pub fn robot_state(v: &mut Values) -> RobotState {
    RobotState {
        header: header(6),
        n: 7,
        mode: JointCommand::MODE_POSITION,
        q: v.array(),
        qd: v.array(),
        tau: v.array(),
        pose: v.array(),
        cycle: cycle(v),
    }
}

pub fn wrench_state(v: &mut Values) -> WrenchState {
    WrenchState {
        header: header(7),
        raw: v.array(),
        compensated: v.array(),
        removed: v.array(),
        invalid_samples: 2,
        last_error: 5,
        not_finite_samples: 1,
    }
}

pub fn compliant_reference(v: &mut Values) -> CompliantReference {
    CompliantReference {
        header: header(8),
        x: v.array(),
        dx: v.array(),
        ddx: v.array(),
        valid_for_ns: 5_000_000,
        goal: v.array(),
        wrench_sequence: 987_654,
    }
}

pub fn goal(v: &mut Values) -> Goal {
    Goal {
        header: header(9),
        kind: Goal::KIND_TARGET,
        reserved: 0,
        x: v.array(),
        dx: v.array(),
        ddx: v.array(),
        duration_s: v.next(),
    }
}

pub fn supervisor_command(_v: &mut Values) -> SupervisorCommand {
    SupervisorCommand {
        header: header(10),
        command: SupervisorCommand::HOLD,
        reserved: 0,
    }
}

pub fn cell_status(v: &mut Values) -> CellStatus {
    let mut s = CellStatus {
        header: header(11),
        state: CellStatus::HOLDING,
        cause: 3,
        limit: v.next(),
        value: v.next(),
        alive: 0b1011,
        ..CellStatus::default()
    };
    s.set_text("holding: admittance heartbeat missing");
    s
}

pub fn heartbeat(v: &mut Values) -> Heartbeat {
    Heartbeat {
        header: header(12),
        process: bus::Process::Admittance as u32,
        state: Heartbeat::RUNNING,
        cycle: cycle(v),
    }
}

pub fn sim_push(v: &mut Values) -> SimPush {
    SimPush {
        header: header(13),
        wrench: v.array(),
        duration_s: 3.0,
    }
}
