//! The simulated robot process: the simulated LWR4+ and its wrist sensor ([`crate::sim_robot`])
//! behind the mirror side of the cell's robot link ([`crate::link::mirror`]), stepped as the
//! link paces, with the pushes and sensor faults clients ask for.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::{Cell, CycleStats, Heartbeat, Process, RobotState};
use sim::Environment;

use super::ProcessError;
use crate::link::mirror::{self, SensorFaults, SensorOut, SimIo};
use crate::plan::{Plan, SimPlan};
use crate::shell::{Beat, OnBus};
use crate::sim_robot::SimRobot;

/// How long a starting simulator looks for the cell's last robot state to resume from.
pub const RESUME_WAIT: Duration = Duration::from_millis(300);

/// Where a restarted simulator resumes: the cell's last robot state (the topic's history), if
/// one comes within [`RESUME_WAIT`].
fn last_state(cell: &Cell, n: usize) -> Result<Option<RobotState>, ProcessError> {
    let mut states = cell.subscriber::<RobotState>().on_bus(Process::Sim)?;
    let until = std::time::Instant::now() + RESUME_WAIT;
    while std::time::Instant::now() < until {
        if let Ok(Some(st)) = states.latest()
            && st.all_finite()
            && st.n as usize == n
            && st.mode != RobotState::STARTING
        {
            return Ok(Some(st));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(None)
}

/// The simulated robot process of `plan` (its simulator `sim`), until `stop`.
pub fn run_sim(plan: &Plan, sim: &SimPlan, stop: &AtomicBool) -> Result<(), ProcessError> {
    let chain = &plan.chain;
    let n = chain.dof();
    let torque = plan.servo.inner.is_torque();
    let cell = Cell::open(&plan.name, Process::Sim).on_bus(Process::Sim)?;
    // a restarted simulator resumes the arm where the cell last measured it (a robot does not
    // jump because its simulator restarted): the robot state's history holds it
    let resumed = last_state(&cell, n)?;
    let q0: Vec<f64> = match &resumed {
        Some(st) => {
            tracing::info!(
                "sim: resuming the arm at the last measured joints (servo cycle {})",
                st.header.sequence
            );
            st.q[..n].to_vec()
        }
        None => sim.q0.clone(),
    };
    let robot = SimRobot::new(
        chain,
        &q0,
        torque,
        sim.lag_s,
        sim.sensor.clone(),
        Environment::Free,
    )?;
    let mut io = SimIo {
        ft: SensorOut::open(&plan.sensor, &cell)?,
        pushes: cell.subscriber().on_bus(Process::Sim)?,
        fault_topic: cell.subscriber().on_bus(Process::Sim)?,
        faults: SensorFaults::default(),
    };
    let mut beat = Beat::new(&cell, Process::Sim)?;
    let mut mirror = mirror::open(
        plan,
        robot,
        &cell,
        resumed.map_or(0, |st| st.header.sequence),
    )?;
    beat.send(Heartbeat::READY, CycleStats::default(), true);
    tracing::info!(
        "sim: the simulated {} at its start joints, {} mode, {}",
        chain.name(),
        if torque { "torque" } else { "position" },
        if plan.robot.is_lockstep() {
            "lockstep"
        } else {
            "real time"
        }
    );
    while !stop.load(Ordering::Relaxed) {
        mirror.cycle(&mut io).map_err(ProcessError::Mirror)?;
        beat.send(Heartbeat::RUNNING, mirror.cycle_stats(), false);
    }
    mirror.finish();
    beat.send(Heartbeat::STOPPING, CycleStats::default(), true);
    Ok(())
}
