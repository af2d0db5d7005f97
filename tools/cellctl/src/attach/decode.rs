//! Every message type as one JSON object (every field, under its struct field name) and as one
//! human-readable line (the key fields).

use bus::{
    CellStatus, CompliantReference, CycleStats, FtSample, Goal, Header, Heartbeat, JointCommand,
    JointMeasurement, Process, RobotState, SimPush, SupervisorCommand, WrenchState,
};
use serde_json::{Value, json};

/// A message that `cellctl echo` prints.
pub trait Decode {
    /// Every field, keys = the struct's field names; `header` and `cycle` as objects, arrays
    /// as arrays, `CellStatus::text` as a string.
    fn json(&self) -> Value;
    /// One line with the key fields.
    fn human(&self) -> String;
}

fn header(h: &Header) -> Value {
    json!({
        "sequence": h.sequence,
        "timestamp_ns": h.timestamp_ns,
        "valid": h.valid,
        "reserved": h.reserved,
    })
}

/// A cycle-statistics block as JSON.
#[must_use]
pub fn cycle(c: &CycleStats) -> Value {
    json!({
        "cycles": c.cycles,
        "overruns": c.overruns,
        "lateness_p50_ns": c.lateness_p50_ns,
        "lateness_p99_ns": c.lateness_p99_ns,
        "lateness_max_ns": c.lateness_max_ns,
        "compute_p50_ns": c.compute_p50_ns,
        "compute_p99_ns": c.compute_p99_ns,
        "compute_max_ns": c.compute_max_ns,
    })
}

fn head(h: &Header) -> String {
    format!(
        "#{} t={:.6}s{}",
        h.sequence,
        h.timestamp_ns as f64 * 1e-9,
        if h.is_valid() { "" } else { " INVALID" }
    )
}

fn list(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("[{}]", parts.join(" "))
}

fn joints(v: &[f64], n: u32) -> &[f64] {
    &v[..(n as usize).min(v.len())]
}

/// `p=(x y z) r=[w x y z]` of a vec8 pose: the translation `2 d r^*` and the rotation; for
/// eight numbers that are no pose ([`dq::UnitDualQuat::try_from_array`]), `not a pose (why)`
/// and the numbers.
#[must_use]
pub fn pose(v: &[f64; 8]) -> String {
    match dq::UnitDualQuat::try_from_array(v) {
        Ok(x) => {
            let p = x.translation();
            format!(
                "p=({:.4} {:.4} {:.4}) r={}",
                p[0],
                p[1],
                p[2],
                list(&v[..4], 4)
            )
        }
        Err(e) => format!("not a pose ({e}) {}", list(v, 4)),
    }
}

fn mode(m: u32) -> &'static str {
    match m {
        JointCommand::MODE_POSITION => "position",
        JointCommand::MODE_TORQUE => "torque",
        _ => "?",
    }
}

/// `RobotState::mode` as the servo writes it today: its own mode (`cell::servo::ServoMode`:
/// 0 starting, 1 tracking, 2 holding), not the command mode its documentation names.
#[must_use]
pub fn servo_mode(m: u32) -> &'static str {
    match m {
        0 => "starting",
        1 => "tracking",
        2 => "holding",
        _ => "?",
    }
}

/// The supervisor's state as a word.
#[must_use]
pub fn cell_state(s: u32) -> &'static str {
    match s {
        CellStatus::STARTING => "starting",
        CellStatus::RUNNING => "running",
        CellStatus::HOLDING => "holding",
        CellStatus::STOPPED => "stopped",
        _ => "unknown",
    }
}

/// A heartbeat's state as a word.
#[must_use]
pub fn heartbeat_state(s: u32) -> &'static str {
    match s {
        Heartbeat::STARTING => "starting",
        Heartbeat::READY => "ready",
        Heartbeat::RUNNING => "running",
        Heartbeat::HOLDING => "holding",
        Heartbeat::STOPPING => "stopping",
        _ => "unknown",
    }
}

/// The names of the processes whose bit is set in `mask`.
#[must_use]
pub fn processes(mask: u32) -> Vec<&'static str> {
    Process::ALL
        .into_iter()
        .filter(|p| mask & p.bit() != 0)
        .map(Process::name)
        .collect()
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

/// `cycles overruns late p50/p99/max compute p50/p99/max` in microseconds.
#[must_use]
pub fn cycle_line(c: &CycleStats) -> String {
    format!(
        "cycles {} overruns {} late {:.1}/{:.1}/{:.1} us compute {:.1}/{:.1}/{:.1} us",
        c.cycles,
        c.overruns,
        us(c.lateness_p50_ns),
        us(c.lateness_p99_ns),
        us(c.lateness_max_ns),
        us(c.compute_p50_ns),
        us(c.compute_p99_ns),
        us(c.compute_max_ns)
    )
}

impl Decode for JointCommand {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "n": self.n,
            "mode": self.mode,
            "q": self.q,
            "qd": self.qd,
            "tau": self.tau,
            "reference_stamp_ns": self.reference_stamp_ns,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} {} q={} qd={}",
            head(&self.header),
            mode(self.mode),
            list(joints(&self.q, self.n), 4),
            list(joints(&self.qd, self.n), 4)
        )
    }
}

impl Decode for JointMeasurement {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "n": self.n,
            "reserved": self.reserved,
            "q": self.q,
            "tau": self.tau,
            "command_sequence": self.command_sequence,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} for command #{} q={} tau={}",
            head(&self.header),
            self.command_sequence,
            list(joints(&self.q, self.n), 4),
            list(joints(&self.tau, self.n), 2)
        )
    }
}

impl Decode for FtSample {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "sensor_sequence": self.sensor_sequence,
            "wrench": self.wrench,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} sensor #{} f={} N m={} Nm",
            head(&self.header),
            self.sensor_sequence,
            list(&self.wrench[..3], 3),
            list(&self.wrench[3..], 4)
        )
    }
}

impl Decode for RobotState {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "n": self.n,
            "mode": self.mode,
            "q": self.q,
            "qd": self.qd,
            "tau": self.tau,
            "pose": self.pose,
            "cycle": cycle(&self.cycle),
        })
    }
    fn human(&self) -> String {
        format!(
            "{} {} {} q={} cycles {}",
            head(&self.header),
            servo_mode(self.mode),
            pose(&self.pose),
            list(joints(&self.q, self.n), 4),
            self.cycle.cycles
        )
    }
}

impl Decode for WrenchState {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "raw": self.raw,
            "compensated": self.compensated,
            "removed": self.removed,
            "invalid_samples": self.invalid_samples,
            "last_error": self.last_error,
            "not_finite_samples": self.not_finite_samples,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} f={} N m={} Nm (raw f={} N) invalid {}",
            head(&self.header),
            list(&self.compensated[..3], 3),
            list(&self.compensated[3..], 4),
            list(&self.raw[..3], 3),
            self.invalid_samples
        )
    }
}

impl Decode for CompliantReference {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "x": self.x,
            "dx": self.dx,
            "ddx": self.ddx,
            "valid_for_ns": self.valid_for_ns,
            "goal": self.goal,
            "wrench_sequence": self.wrench_sequence,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} x_c {} x_d {} valid for {:.1} ms",
            head(&self.header),
            pose(&self.x),
            pose(&self.goal),
            self.valid_for_ns as f64 * 1e-6
        )
    }
}

impl Decode for Goal {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "kind": self.kind,
            "reserved": self.reserved,
            "x": self.x,
            "dx": self.dx,
            "ddx": self.ddx,
            "duration_s": self.duration_s,
        })
    }
    fn human(&self) -> String {
        let kind = match self.kind {
            Goal::KIND_TARGET => format!("target over {:.3} s", self.duration_s),
            Goal::KIND_TRAJECTORY => "trajectory sample".to_string(),
            k => format!("kind {k}"),
        };
        format!("{} {kind} {}", head(&self.header), pose(&self.x))
    }
}

impl Decode for SupervisorCommand {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "command": self.command,
            "reserved": self.reserved,
        })
    }
    fn human(&self) -> String {
        let c = match self.command {
            SupervisorCommand::RUN => "run",
            SupervisorCommand::HOLD => "hold",
            SupervisorCommand::STOP => "stop",
            _ => "unknown",
        };
        format!("{} {c}", head(&self.header))
    }
}

impl Decode for CellStatus {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "state": self.state,
            "cause": self.cause,
            "limit": self.limit,
            "value": self.value,
            "text": self.text(),
            "alive": self.alive,
            "reserved": self.reserved,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} {} cause {} \"{}\" alive [{}]",
            head(&self.header),
            cell_state(self.state),
            self.cause,
            self.text(),
            processes(self.alive).join(" ")
        )
    }
}

impl Decode for Heartbeat {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "process": self.process,
            "state": self.state,
            "cycle": cycle(&self.cycle),
        })
    }
    fn human(&self) -> String {
        let who = self.sender().map_or("?", Process::name);
        format!(
            "{} {who} {} {}",
            head(&self.header),
            heartbeat_state(self.state),
            cycle_line(&self.cycle)
        )
    }
}

impl Decode for SimPush {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "wrench": self.wrench,
            "duration_s": self.duration_s,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} f={} N m={} Nm for {:.3} s",
            head(&self.header),
            list(&self.wrench[..3], 3),
            list(&self.wrench[3..], 3),
            self.duration_s
        )
    }
}

impl Decode for bus::OperatorCommand {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "command": self.command,
            "reserved": self.reserved,
            "values": self.values,
        })
    }
    fn human(&self) -> String {
        let what = match self.command {
            bus::OperatorCommand::HOLD => "hold",
            bus::OperatorCommand::RESUME => "resume",
            bus::OperatorCommand::RESET => "reset",
            bus::OperatorCommand::TARE => "tare",
            bus::OperatorCommand::TOOL => "tool",
            _ => "?",
        };
        format!(
            "{} {what} {}",
            head(&self.header),
            list(&self.values[..4], 3)
        )
    }
}

impl Decode for bus::AdmittanceEnergy {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "energy": self.energy,
            "port_power": self.port_power,
            "port_work": self.port_work,
            "generated": self.generated,
            "started_ns": self.started_ns,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} E={:.4} J P={:.4} W work={:.4} J generated={:.3e} J",
            head(&self.header),
            self.energy,
            self.port_power,
            self.port_work,
            self.generated
        )
    }
}

impl Decode for bus::AdmittanceGains {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "law": self.law,
            "reserved": self.reserved,
            "inertia": self.inertia,
            "damping": self.damping,
            "stiffness": self.stiffness,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} law {} M={} B={} K={}",
            head(&self.header),
            self.law,
            list(&self.inertia, 2),
            list(&self.damping, 2),
            list(&self.stiffness, 2)
        )
    }
}

impl Decode for bus::SimFault {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "kind": self.kind,
            "reserved": self.reserved,
            "value": self.value,
            "duration_s": self.duration_s,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} kind {} value={} for {:.3} s",
            head(&self.header),
            self.kind,
            list(&self.value, 3),
            self.duration_s
        )
    }
}

/// The words of a servo's hold reason (`ServoStatus.hold`).
#[must_use]
pub fn servo_hold_name(hold: u32) -> &'static str {
    match hold {
        bus::ServoStatus::TRACKING => "tracking",
        bus::ServoStatus::HOLD_NO_REFERENCE => "no reference",
        bus::ServoStatus::HOLD_STALE_REFERENCE => "stale reference",
        bus::ServoStatus::HOLD_INVALID_REFERENCE => "invalid reference",
        bus::ServoStatus::HOLD_SUPERVISOR => "supervisor",
        bus::ServoStatus::HOLD_INNER_LOOP => "inner loop",
        bus::ServoStatus::HOLD_LINK => "link not taking commands",
        bus::ServoStatus::HOLD_NO_MEASUREMENT => "no measurement",
        bus::ServoStatus::HOLD_MEASUREMENT_REFUSED => "measurement refused",
        bus::ServoStatus::HOLD_STARTING => "starting",
        _ => "unknown",
    }
}

/// The words of a robot link's state (`ServoStatus.link_state`).
#[must_use]
pub fn link_state_name(state: u32) -> &'static str {
    match state {
        bus::ServoStatus::LINK_COMMANDING => "commanding",
        bus::ServoStatus::LINK_MONITOR => "monitor",
        bus::ServoStatus::LINK_NOT_READY => "not ready",
        bus::ServoStatus::LINK_SILENT => "silent",
        _ => "unknown",
    }
}

impl Decode for bus::ServoStatus {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "mode": self.mode,
            "hold": self.hold,
            "link_state": self.link_state,
            "link_quality": self.link_quality,
            "answer_p50_ns": self.answer_p50_ns,
            "answer_p99_ns": self.answer_p99_ns,
            "answer_max_ns": self.answer_max_ns,
            "answered": self.answered,
            "drops": self.drops,
            "rearms": self.rearms,
            "missing": self.missing,
            "late": self.late,
            "refused": self.refused,
        })
    }
    fn human(&self) -> String {
        format!(
            "{} {} link {} quality {} answer p50 {:.0} us p99 {:.0} us max {:.0} us ({} answered) \
             drops {} rearms {} missing {} late {} refused {}",
            head(&self.header),
            servo_hold_name(self.hold),
            link_state_name(self.link_state),
            self.link_quality,
            self.answer_p50_ns as f64 * 1e-3,
            self.answer_p99_ns as f64 * 1e-3,
            self.answer_max_ns as f64 * 1e-3,
            self.answered,
            self.drops,
            self.rearms,
            self.missing,
            self.late,
            self.refused
        )
    }
}

/// The words of a gain set's outcome (`AdmittanceGainsInForce.outcome`).
#[must_use]
pub fn gains_outcome_name(outcome: u32) -> &'static str {
    match outcome {
        bus::AdmittanceGainsInForce::START => "in force at start",
        bus::AdmittanceGainsInForce::APPLIED => "applied",
        bus::AdmittanceGainsInForce::REFUSED => "refused",
        bus::AdmittanceGainsInForce::PERIODIC => "in force",
        _ => "unknown outcome",
    }
}

impl Decode for bus::AdmittanceGainsInForce {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "request_sequence": self.request_sequence,
            "request_stamp_ns": self.request_stamp_ns,
            "outcome": self.outcome,
            "cause": self.cause,
            "law": self.law,
            "reserved": self.reserved,
            "inertia": self.inertia,
            "damping": self.damping,
            "stiffness": self.stiffness,
            "period_ns": self.period_ns,
            "cycle": self.cycle,
            "started_ns": self.started_ns,
            "energy_before": self.energy_before,
            "energy_after": self.energy_after,
            "text": self.text(),
        })
    }
    fn human(&self) -> String {
        let why = if self.outcome == bus::AdmittanceGainsInForce::REFUSED {
            format!(
                " ({}: {})",
                bus::cause::gain_refusal_text(self.cause),
                self.text()
            )
        } else {
            String::new()
        };
        format!(
            "{} {}{why} request #{} law {} M={} B={} K={} dt={:.6}s E {:.4} -> {:.4} J",
            head(&self.header),
            gains_outcome_name(self.outcome),
            self.request_sequence,
            self.law,
            list(&self.inertia, 2),
            list(&self.damping, 2),
            list(&self.stiffness, 2),
            self.period_ns as f64 * 1e-9,
            self.energy_before,
            self.energy_after
        )
    }
}

impl Decode for bus::InnerLoopConditioning {
    fn json(&self) -> Value {
        json!({
            "header": header(&self.header),
            "n": self.n,
            "mode": self.mode,
            "q": self.q,
            "cond_mass": self.cond_mass,
            "cond_model": self.cond_model,
            "manipulability": self.manipulability,
        })
    }
    fn human(&self) -> String {
        if self.mode == bus::JointCommand::MODE_TORQUE {
            format!(
                "{} torque cond(M)={:.1} cond(model)={:.1} q={}",
                head(&self.header),
                self.cond_mass,
                self.cond_model,
                list(joints(&self.q, self.n), 3)
            )
        } else {
            format!(
                "{} position manipulability={:.5} q={}",
                head(&self.header),
                self.manipulability,
                list(joints(&self.q, self.n), 3)
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{Layout, Topic};

    fn keys_of<T: Topic + Decode>() {
        let v = T::default().json();
        let obj = v.as_object().unwrap();
        let fields: Vec<&str> = T::FIELDS.split(';').filter(|f| !f.is_empty()).collect();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort_unstable();
        let mut sorted = fields.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted, "{}", T::NAME);
        let h = obj["header"].as_object().unwrap();
        let mut hf: Vec<&str> = Header::FIELDS
            .split(';')
            .filter(|f| !f.is_empty())
            .collect();
        hf.sort_unstable();
        let mut hk: Vec<&str> = h.keys().map(String::as_str).collect();
        hk.sort_unstable();
        assert_eq!(hk, hf);
        assert!(!T::default().human().is_empty());
    }

    #[test]
    fn json_keys_are_the_field_names() {
        for t in bus::TOPICS {
            crate::with_topic!(t.name, T => keys_of::<T>(), _ => panic!("{}", t.name));
        }
        let c = cycle(&CycleStats::default());
        let mut f: Vec<&str> = CycleStats::FIELDS
            .split(';')
            .filter(|f| !f.is_empty())
            .collect();
        f.sort_unstable();
        let mut k: Vec<&str> = c.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort_unstable();
        assert_eq!(k, f);
    }

    #[test]
    fn arrays_are_arrays() {
        let s = RobotState {
            pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0],
            ..RobotState::default()
        };
        let v = s.json();
        assert_eq!(v["pose"].as_array().unwrap().len(), 8);
        assert_eq!(v["q"].as_array().unwrap().len(), bus::MAX_JOINTS);
        assert!(
            s.human().contains("p=(0.2000 0.0000 0.0000)"),
            "{}",
            s.human()
        );
    }

    #[test]
    fn what_is_no_pose_is_said_so_with_its_numbers() {
        // a state never written (all zeros), and a rotation of norm 2
        let zero = pose(&[0.0; 8]);
        assert!(
            zero.starts_with("not a pose (the primary part has norm 0"),
            "{zero}"
        );
        let twice = pose(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(
            twice.contains("norm 2")
                && twice.ends_with("[2.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000]"),
            "{twice}"
        );
        let nan = pose(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(nan.contains("not finite"), "{nan}");
        assert!(!RobotState::default().human().contains("p=("));
    }
}
