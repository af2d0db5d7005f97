//! `dqcell up` and `dqcell demo`: the whole cell as child processes of one launcher, and a
//! client that watches it (and, for the demo, interacts with it).

use std::os::unix::process::CommandExt as _;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, CompliantReference, Goal, Process, RobotState, SimPush};
use dq::UnitDualQuat;

use crate::plan::Plan;
use crate::shell::BusError;

/// The roles, in the order they start; they stop in the order of [`STOP_ORDER`]. The
/// simulator only for a simulated cell, the gateway only when `[gateway] enabled` (and only
/// under `up`).
pub const START_ORDER: [&str; 5] = ["supervisor", "sim", "servo", "admittance", "gateway"];
/// The order they stop: the gateway first (nothing of the cell needs it), then the admittance
/// (the servo then holds), the supervisor last.
pub const STOP_ORDER: [&str; 5] = ["gateway", "admittance", "servo", "sim", "supervisor"];

/// The role a cell runs without: when it ends, `up` says so and the cell goes on.
pub const OPTIONAL: &str = "gateway";

/// Why `up`, `demo` or `soak` (or a tool starting the cell) could not go on.
#[derive(Debug)]
pub enum LaunchError {
    /// This executable's path is unknown.
    CurrentExe(std::io::Error),
    /// The `dqcell` executable is not beside this one: build it.
    NoExecutable(std::path::PathBuf),
    /// A process could not be started.
    Spawn {
        /// Its role.
        role: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// The launcher could not attach to the cell as a client (`what`: `client`, `demo`, `soak`).
    Client {
        /// Who attached.
        what: &'static str,
        /// Why.
        source: BusError,
    },
    /// Ctrl-C before the cell ran.
    Interrupted,
    /// A process of the cell ended.
    Ended {
        /// Who says it (`""`, `"soak: "`).
        context: &'static str,
        /// The role.
        role: &'static str,
        /// Its exit status.
        status: String,
        /// After how long (s), if it had run.
        after_s: Option<f64>,
    },
    /// `up`: a process ended and the cell was stopped.
    CellStopped,
    /// The cell did not reach the state the launcher waits for within its time.
    NotStarted(&'static str),
    /// The demo has no pose to start from.
    NoPose,
}

impl core::fmt::Display for LaunchError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LaunchError::CurrentExe(e) => write!(f, "cannot find the dqcell executable: {e}"),
            LaunchError::NoExecutable(p) => write!(
                f,
                "{} not found: build it (cargo build --release --bin dqcell)",
                p.display()
            ),
            LaunchError::Spawn { role, source } => {
                write!(f, "cannot start the {role} process: {source}")
            }
            LaunchError::Client { what, source } => write!(f, "{what}: {source}"),
            LaunchError::Interrupted => f.write_str("interrupted"),
            LaunchError::Ended {
                context,
                role,
                status,
                after_s,
            } => {
                write!(f, "{context}the {role} process ended ({status})")?;
                if let Some(t) = after_s {
                    write!(f, " after {t:.0} s")?;
                }
                Ok(())
            }
            LaunchError::CellStopped => {
                f.write_str("a process of the cell ended; the cell is stopped")
            }
            LaunchError::NotStarted(what) => f.write_str(what),
            LaunchError::NoPose => f.write_str("no pose yet"),
        }
    }
}

impl std::error::Error for LaunchError {}

/// A client's bus error as the launcher's.
fn client<E: Into<BusError>>(what: &'static str) -> impl Fn(E) -> LaunchError {
    move |e| LaunchError::Client {
        what,
        source: e.into(),
    }
}

/// The cell's children.
pub struct Children {
    children: Vec<(&'static str, Child)>,
    cell_name: String,
}

impl Children {
    /// Starts every process of the cell from `config_path`, with `extra` arguments: the
    /// simulator only when `simulated` (on the real robot the cabinet and the sensor box are
    /// the other ends of the links).
    pub fn start(
        config_path: &str,
        cell_name: &str,
        simulated: bool,
        extra: &[String],
    ) -> Result<Children, LaunchError> {
        Children::start_with(config_path, cell_name, simulated, false, extra)
    }

    /// [`Children::start`], and the gateway after the others when `gateway`.
    pub fn start_with(
        config_path: &str,
        cell_name: &str,
        simulated: bool,
        gateway: bool,
        extra: &[String],
    ) -> Result<Children, LaunchError> {
        let exe = dqcell_executable()?;
        // what a killed earlier run left behind
        if let Ok(c) = Cell::remove_stale(cell_name)
            && c.removed > 0
        {
            tracing::info!(
                "dqcell: removed {} stale node(s) of an earlier run",
                c.removed
            );
        }
        let mut children = Children {
            children: Vec::new(),
            cell_name: cell_name.to_string(),
        };
        for role in START_ORDER {
            if (role == "sim" && !simulated) || (role == "gateway" && !gateway) {
                continue;
            }
            // each child in its own process group: a Ctrl-C at the terminal reaches the launcher
            // only, which then stops the children in order
            let child = Command::new(&exe)
                .process_group(0)
                .arg(role)
                .arg("--config")
                .arg(config_path)
                .args(extra)
                .stdin(Stdio::null())
                .spawn()
                .map_err(|source| LaunchError::Spawn { role, source })?;
            children.children.push((role, child));
        }
        Ok(children)
    }

    /// Which children have exited, with their status.
    pub fn exited(&mut self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        for (role, c) in &mut self.children {
            if let Ok(Some(status)) = c.try_wait() {
                out.push((*role, status.to_string()));
            }
        }
        out
    }

    /// The process id of a role.
    #[must_use]
    pub fn pid(&self, role: &str) -> Option<u32> {
        self.children
            .iter()
            .find(|(r, _)| *r == role)
            .map(|(_, c)| c.id())
    }

    /// Stops every child in [`STOP_ORDER`] (SIGINT, then SIGKILL after a grace time), and
    /// removes what they left in shared memory.
    pub fn stop(&mut self) {
        for role in STOP_ORDER {
            if let Some((_, c)) = self.children.iter_mut().find(|(r, _)| *r == role) {
                if matches!(c.try_wait(), Ok(Some(_))) {
                    continue;
                }
                interrupt(c.id());
                let until = Instant::now() + Duration::from_secs(3);
                while Instant::now() < until {
                    if matches!(c.try_wait(), Ok(Some(_))) {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                if !matches!(c.try_wait(), Ok(Some(_))) {
                    let _ = c.kill();
                    let _ = c.wait();
                }
            }
        }
        let _ = Cell::remove_stale(&self.cell_name);
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The `dqcell` executable: this one if it is `dqcell`, else the `dqcell` beside it (a tool
/// such as `cell_latency` starts the cell's processes from the same build). Never this process
/// itself under another name: it would start itself again.
pub fn dqcell_executable() -> Result<std::path::PathBuf, LaunchError> {
    let me = std::env::current_exe().map_err(LaunchError::CurrentExe)?;
    if me.file_stem().is_some_and(|n| n == "dqcell") {
        return Ok(me);
    }
    let beside = me.with_file_name("dqcell");
    if beside.is_file() {
        Ok(beside)
    } else {
        Err(LaunchError::NoExecutable(beside))
    }
}

/// Sends SIGINT to a child (its ctrlc handler stops it cleanly).
fn interrupt(pid: u32) {
    if let Some(pid) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
    }
}

/// A client's view of the cell: the newest state, reference and status.
pub struct Watch {
    cell: Cell,
    state: bus::Subscriber<RobotState>,
    reference: bus::Subscriber<CompliantReference>,
    status: bus::Subscriber<CellStatus>,
    /// The newest of each.
    pub last_state: Option<RobotState>,
    /// The newest reference.
    pub last_reference: Option<CompliantReference>,
    /// The newest status.
    pub last_status: Option<CellStatus>,
}

impl Watch {
    /// Attaches to `cell_name` as a client.
    pub fn open(cell_name: &str) -> Result<Watch, LaunchError> {
        let cell = Cell::open(cell_name, Process::Client).map_err(client("client"))?;
        Ok(Watch {
            state: cell.subscriber::<RobotState>().map_err(client("client"))?,
            reference: cell
                .subscriber::<CompliantReference>()
                .map_err(client("client"))?,
            status: cell.subscriber::<CellStatus>().map_err(client("client"))?,
            cell,
            last_state: None,
            last_reference: None,
            last_status: None,
        })
    }

    /// Reads what is new.
    pub fn poll(&mut self) {
        if let Ok(Some(s)) = self.state.latest() {
            self.last_state = Some(s);
        }
        if let Ok(Some(r)) = self.reference.latest() {
            self.last_reference = Some(r);
        }
        if let Ok(Some(s)) = self.status.latest() {
            self.last_status = Some(s);
        }
    }

    /// The cell.
    #[must_use]
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// Whether the supervisor says running.
    #[must_use]
    pub fn running(&self) -> bool {
        self.last_status
            .is_some_and(|s| s.state == CellStatus::RUNNING)
    }

    /// `(x, x_c, x_d)` of the newest state and reference; none while one of them is not a
    /// pose ([`UnitDualQuat::try_from_array`]).
    #[must_use]
    pub fn poses(&self) -> Option<(UnitDualQuat, UnitDualQuat, UnitDualQuat)> {
        let (s, r) = (self.last_state?, self.last_reference?);
        let p = |v: &[f64; 8]| UnitDualQuat::try_from_array(v).ok();
        Some((p(&s.pose)?, p(&r.x)?, p(&r.goal)?))
    }
}

/// `dqcell up`: starts the cell, waits for it to run, prints a status line a second until
/// `stop`, then stops it in order.
pub fn up(plan: &Plan, extra: &[String], stop: &AtomicBool) -> Result<(), LaunchError> {
    let mut children = Children::start_with(
        &plan.file,
        &plan.name,
        plan.simulated(),
        plan.gateway.enabled,
        extra,
    )?;
    let mut watch = Watch::open(&plan.name)?;
    let started = Instant::now();
    let mut last_print = Instant::now();
    let mut last_cycles = 0u64;
    let mut announced = false;
    let mut optional_gone = false;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
        watch.poll();
        let (optional, gone): (Vec<_>, Vec<_>) = children
            .exited()
            .into_iter()
            .partition(|(role, _)| *role == OPTIONAL);
        if let Some((role, status)) = optional.first()
            && !optional_gone
            && !stop.load(Ordering::Relaxed)
        {
            // the cell runs without its gateway: nothing leaves the host any more
            tracing::error!(
                "dqcell: the {role} process ended ({status}); the cell runs on without it"
            );
            optional_gone = true;
        }
        if !gone.is_empty() && !stop.load(Ordering::Relaxed) {
            for (role, status) in &gone {
                tracing::error!("dqcell: the {role} process ended ({status})");
            }
            children.stop();
            return Err(LaunchError::CellStopped);
        }
        if !announced && watch.running() {
            tracing::info!(
                "dqcell: cell \"{}\" running after {:.1} s (Ctrl-C stops it)",
                plan.name,
                started.elapsed().as_secs_f64()
            );
            announced = true;
        }
        if !announced && started.elapsed() > Duration::from_secs(30) {
            children.stop();
            return Err(LaunchError::NotStarted(
                "the cell did not report running within 30 s; see the processes' messages above",
            ));
        }
        if last_print.elapsed() >= Duration::from_secs(1) {
            let dt = last_print.elapsed().as_secs_f64();
            last_print = Instant::now();
            println!("{}", status_line(&watch, &mut last_cycles, dt));
        }
    }
    tracing::info!("dqcell: stopping");
    children.stop();
    Ok(())
}

/// One status line: the supervisor's state, the servo's rate, its worst lateness, the
/// tracking error.
fn status_line(watch: &Watch, last_cycles: &mut u64, dt: f64) -> String {
    let status = watch
        .last_status
        .map_or("no status yet".to_string(), |s| s.text().to_string());
    let (rate, late) = watch.last_state.map_or((0.0, 0.0), |s| {
        // the state's sequence is the servo's cycle count in both modes (the loop statistics
        // are zero in lockstep)
        let c = s.header.sequence;
        let rate = c.saturating_sub(*last_cycles) as f64 / dt;
        *last_cycles = c;
        (rate, s.cycle.lateness_max_ns as f64 * 1e-3)
    });
    let track = watch.poses().map_or(f64::NAN, |(x, x_c, _)| {
        (x.translation() - x_c.translation()).norm()
    });
    format!(
        "{status:<40} servo {rate:7.1} Hz  worst lateness {late:8.1} us  |x - x_c| {:.2} mm",
        track * 1e3
    )
}

/// One recorded sample of the demo.
#[derive(Clone, Copy, Debug)]
pub struct DemoSample {
    /// Time since the interaction began (s).
    pub t: f64,
    /// The end-effector position.
    pub x: [f64; 3],
    /// The compliant position.
    pub x_c: [f64; 3],
    /// The desired position.
    pub x_d: [f64; 3],
    /// Angle between x and x_d (rad).
    pub angle: f64,
}

/// What the demo measured.
#[derive(Clone, Debug)]
pub struct DemoSummary {
    /// The largest deflection of x_c along the push (m), and what the stiffness predicts.
    pub peak_deflection: (f64, f64),
    /// The object's deflection of x_c downwards (m), and the prediction.
    pub object_deflection: (f64, f64),
    /// How far x is from x_d after returning (m, rad).
    pub return_error: (f64, f64),
    /// The largest |x - x_c| (m).
    pub tracking_error: f64,
    /// The servo's wake-up lateness p50 / p99 / max (us).
    pub lateness_us: [f64; 3],
    /// The recorded samples.
    pub samples: Vec<DemoSample>,
}

fn xyz(x: &UnitDualQuat) -> [f64; 3] {
    let p = x.translation();
    [p[0], p[1], p[2]]
}

/// The demo's script, in seconds from the start of the interaction: a push of `PUSH_N`
/// along x for 3 s, a 0.74 kg object for 5 s, a goal 5 cm along y over 2 s.
pub const PUSH_N: f64 = 10.0;
/// The object's mass (kg).
pub const OBJECT_KG: f64 = 0.74;

/// `dqcell demo`: starts the cell, runs the scripted interaction, stops it, and returns the
/// summary. Progress goes to standard error.
pub fn demo(
    plan: &Plan,
    extra: &[String],
    stop: &AtomicBool,
    deadband_offset: f64,
) -> Result<DemoSummary, LaunchError> {
    let mut children = Children::start(&plan.file, &plan.name, plan.simulated(), extra)?;
    let mut watch = Watch::open(&plan.name)?;
    let mut push = watch
        .cell()
        .publisher::<SimPush>()
        .map_err(client("demo"))?;
    let mut goal = watch.cell().publisher::<Goal>().map_err(client("demo"))?;
    let started = Instant::now();
    tracing::info!(
        "demo: starting the cell \"{}\" against the simulator",
        plan.name
    );
    // wait for running and the start-up tare
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(LaunchError::Interrupted);
        }
        std::thread::sleep(Duration::from_millis(20));
        watch.poll();
        let gone = children.exited();
        if let Some((role, status)) = gone.first() {
            return Err(LaunchError::Ended {
                context: "",
                role,
                status: status.clone(),
                after_s: None,
            });
        }
        let valid = watch.last_reference.is_some_and(|r| r.header.is_valid());
        if watch.running() && valid && watch.last_state.is_some_and(|s| s.mode == 1) {
            break;
        }
        if started.elapsed() > Duration::from_secs(30) {
            return Err(LaunchError::NotStarted(
                "the cell did not start tracking within 30 s; see the processes' messages",
            ));
        }
    }
    tracing::info!(
        "demo: cell running after {:.1} s; the tare is in",
        started.elapsed().as_secs_f64()
    );
    let Some((_, _, x_d0)) = watch.poses() else {
        return Err(LaunchError::NoPose);
    };
    let t0 = Instant::now();
    let mut samples = Vec::new();
    let mut step = 0;
    let script: [(f64, &str); 4] = [
        (0.5, "push: 10 N along x for 3 s"),
        (7.0, "object: 0.74 kg placed for 5 s"),
        (17.0, "goal: 5 cm along y over 2 s"),
        (24.0, "done"),
    ];
    let mut peak = 0.0_f64;
    let mut sag = 0.0_f64;
    let mut track = 0.0_f64;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5));
        watch.poll();
        if let Some((role, status)) = children.exited().first() {
            return Err(LaunchError::Ended {
                context: "",
                role,
                status: status.clone(),
                after_s: None,
            });
        }
        let t = t0.elapsed().as_secs_f64();
        if step < script.len() && t >= script[step].0 {
            tracing::info!("demo: t = {:5.1} s  {}", t, script[step].1);
            let mut send = |w: [f64; 6], d: f64| {
                let mut p = SimPush {
                    wrench: w,
                    duration_s: d,
                    ..SimPush::default()
                };
                push.publish_stamped(&mut p, true)
                    .map(|_| ())
                    .map_err(client("demo"))
            };
            match step {
                0 => send([PUSH_N, 0.0, 0.0, 0.0, 0.0, 0.0], 3.0)?,
                1 => send([0.0, 0.0, -OBJECT_KG * 9.81, 0.0, 0.0, 0.0], 5.0)?,
                2 => {
                    let target = UnitDualQuat::from_rotation_translation(
                        &x_d0.rotation(),
                        &(x_d0.translation() + dq::Vec3::new(0.0, 0.05, 0.0)),
                    );
                    let mut g = Goal {
                        kind: Goal::KIND_TARGET,
                        x: target.to_array(),
                        duration_s: 2.0,
                        ..Goal::default()
                    };
                    goal.publish_stamped(&mut g, true).map_err(client("demo"))?;
                }
                _ => break,
            }
            step += 1;
        }
        if let Some((x, x_c, x_d)) = watch.poses() {
            let d = x_c.translation() - x_d.translation();
            if (0.5..7.0).contains(&t) {
                peak = peak.max(d[0]);
            }
            if (7.0..17.0).contains(&t) {
                sag = sag.max(-d[2]);
            }
            track = track.max((x.translation() - x_c.translation()).norm());
            let rel = x.inverse() * x_d;
            samples.push(DemoSample {
                t,
                x: xyz(&x),
                x_c: xyz(&x_c),
                x_d: xyz(&x_d),
                angle: rel
                    .rotation()
                    .angle()
                    .min(2.0 * core::f64::consts::PI - rel.rotation().angle()),
            });
        }
    }
    let (return_p, return_a) = samples.last().map_or((f64::NAN, f64::NAN), |s| {
        let d: f64 = (0..3)
            .map(|k| (s.x[k] - s.x_d[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        (d, s.angle)
    });
    let lateness_us = watch.last_state.map_or([f64::NAN; 3], |s| {
        [
            s.cycle.lateness_p50_ns as f64 * 1e-3,
            s.cycle.lateness_p99_ns as f64 * 1e-3,
            s.cycle.lateness_max_ns as f64 * 1e-3,
        ]
    });
    children.stop();
    let law = &plan.admittance.law;
    Ok(DemoSummary {
        peak_deflection: (
            peak,
            law.static_deflection((PUSH_N - deadband_offset).max(0.0)),
        ),
        object_deflection: (
            sag,
            law.static_deflection((OBJECT_KG * 9.81 - deadband_offset).max(0.0)),
        ),
        return_error: (return_p, return_a),
        tracking_error: track,
        lateness_us,
        samples,
    })
}

/// A process's resident memory (kB), from `/proc/<pid>/status`.
fn resident_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// What a soak run measured.
#[derive(Clone, Debug, Default)]
pub struct SoakSummary {
    /// How long it ran (s).
    pub seconds: f64,
    /// Pushes applied.
    pub pushes: u64,
    /// The servo's cycles, overruns and wake-up lateness p50 / p99 / max (us), from its last
    /// state.
    pub cycles: u64,
    /// See `cycles`.
    pub overruns: u64,
    /// See `cycles`.
    pub lateness_us: [f64; 3],
    /// Resident memory (kB) of each process at the start and at the end.
    pub memory_kb: Vec<(&'static str, u64, u64)>,
    /// Seconds the supervisor did not say running after the start.
    pub not_running_s: f64,
    /// The largest |x - x_c| (m).
    pub tracking_error: f64,
}

/// `dqcell soak`: the cell for `duration` against the simulator with a random push (up to
/// `max_force` N in a random direction, 0.5 to 3 s) every 2 to 6 s, a progress line every
/// 10 s, and a summary: the servo's overruns and worst lateness, each process's resident
/// memory at the start and at the end.
pub fn soak(
    plan: &Plan,
    extra: &[String],
    stop: &AtomicBool,
    duration: Duration,
    max_force: f64,
) -> Result<SoakSummary, LaunchError> {
    let mut children = Children::start(&plan.file, &plan.name, plan.simulated(), extra)?;
    let mut watch = Watch::open(&plan.name)?;
    let mut push = watch
        .cell()
        .publisher::<SimPush>()
        .map_err(client("soak"))?;
    let started = Instant::now();
    while !watch.running() {
        if stop.load(Ordering::Relaxed) || started.elapsed() > Duration::from_secs(30) {
            return Err(LaunchError::NotStarted("soak: the cell did not start"));
        }
        if let Some((role, status)) = children.exited().first() {
            return Err(LaunchError::Ended {
                context: "soak: ",
                role,
                status: status.clone(),
                after_s: None,
            });
        }
        std::thread::sleep(Duration::from_millis(20));
        watch.poll();
    }
    let memory = |c: &Children| -> Vec<(&'static str, u64)> {
        START_ORDER
            .iter()
            .filter_map(|r| c.pid(r).and_then(resident_kb).map(|kb| (*r, kb)))
            .collect()
    };
    let at_start = memory(&children);
    let mut summary = SoakSummary::default();
    // a small deterministic generator (xorshift), seeded by the configuration's seed
    let mut rng: u64 = plan.sim.as_ref().map_or(1, |s| s.seed).max(1) ^ 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let t0 = Instant::now();
    let mut next_push = 2.0;
    let mut last_report = 0.0;
    let mut last_tick = Instant::now();
    while t0.elapsed() < duration && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
        watch.poll();
        if let Some((role, status)) = children.exited().first() {
            return Err(LaunchError::Ended {
                context: "soak: ",
                role,
                status: status.clone(),
                after_s: Some(t0.elapsed().as_secs_f64()),
            });
        }
        let dt = last_tick.elapsed().as_secs_f64();
        last_tick = Instant::now();
        if !watch.running() {
            summary.not_running_s += dt;
        }
        if let Some((x, x_c, _)) = watch.poses() {
            summary.tracking_error = summary
                .tracking_error
                .max((x.translation() - x_c.translation()).norm());
        }
        let t = t0.elapsed().as_secs_f64();
        if t >= next_push {
            // a random direction (uniform on the sphere), a random size and length
            let z = 2.0 * next() - 1.0;
            let phi = 2.0 * core::f64::consts::PI * next();
            let r = (1.0 - z * z).sqrt();
            let f = max_force * (0.2 + 0.8 * next());
            let mut p = SimPush {
                wrench: [f * r * phi.cos(), f * r * phi.sin(), f * z, 0.0, 0.0, 0.0],
                duration_s: 0.5 + 2.5 * next(),
                ..SimPush::default()
            };
            let _ = push.publish_stamped(&mut p, true);
            summary.pushes += 1;
            next_push = t + 2.0 + 4.0 * next();
        }
        if t - last_report >= 10.0 {
            last_report = t;
            let s = watch.last_state.map(|s| s.cycle).unwrap_or_default();
            tracing::info!(
                "soak: {:6.0} s of {:.0} s, {} pushes, servo {} cycles, {} overruns, worst \
                 lateness {:.0} us, {}",
                t,
                duration.as_secs_f64(),
                summary.pushes,
                s.cycles,
                s.overruns,
                s.lateness_max_ns as f64 * 1e-3,
                watch
                    .last_status
                    .map_or("no status".into(), |s| s.text().to_string())
            );
        }
    }
    let at_end = memory(&children);
    summary.seconds = t0.elapsed().as_secs_f64();
    if let Some(s) = watch.last_state {
        summary.cycles = s.cycle.cycles;
        summary.overruns = s.cycle.overruns;
        summary.lateness_us = [
            s.cycle.lateness_p50_ns as f64 * 1e-3,
            s.cycle.lateness_p99_ns as f64 * 1e-3,
            s.cycle.lateness_max_ns as f64 * 1e-3,
        ];
    }
    summary.memory_kb = at_start
        .iter()
        .map(|(r, kb)| {
            let end = at_end.iter().find(|(e, _)| e == r).map_or(0, |(_, k)| *k);
            (*r, *kb, end)
        })
        .collect();
    children.stop();
    Ok(summary)
}
