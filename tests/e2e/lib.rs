//! End-to-end tests of the cell (see `e2e/*.rs`): the shared harness that starts the cell's
//! real processes against the simulator in lockstep and watches them as a client.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, CompliantReference, Goal, Process, RobotState, SimPush};
use dq::UnitDualQuat;

/// `target/<profile>/dqcell`, beside this test's own executable (`target/<profile>/deps/`).
pub fn dqcell() -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let dir = me.parent().unwrap().parent().unwrap();
    let exe = dir.join("dqcell");
    assert!(
        exe.exists(),
        "{} not built (cargo test --workspace builds it)",
        exe.display()
    );
    exe
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Four free loopback UDP ports (bound, read, released).
pub fn free_ports() -> [u16; 4] {
    let socks: Vec<std::net::UdpSocket> = (0..4)
        .map(|_| std::net::UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    core::array::from_fn(|i| socks[i].local_addr().unwrap().port())
}

/// The shipped configuration's text with its four loopback addresses (FRI servo and cabinet,
/// Net F/T driver and sensor) moved to `ports`, so that tests running at once do not meet.
pub fn with_ports(text: &str, ports: [u16; 4]) -> String {
    text.replace("127.0.0.1:49938", &format!("127.0.0.1:{}", ports[0]))
        .replace("127.0.0.1:49939", &format!("127.0.0.1:{}", ports[1]))
        .replace("127.0.0.1:49151", &format!("127.0.0.1:{}", ports[2]))
        .replace("127.0.0.1:49152", &format!("127.0.0.1:{}", ports[3]))
}

/// Interrupts each child (as systemd or Ctrl-C does), waits up to `grace` for each to end,
/// then kills what is left.
pub fn interrupt_and_wait<'a>(children: impl IntoIterator<Item = &'a mut Child>, grace: Duration) {
    let mut children: Vec<&mut Child> = children.into_iter().collect();
    for c in &children {
        if let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32) {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
        }
    }
    for c in &mut children {
        let until = Instant::now() + grace;
        while Instant::now() < until && matches!(c.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
}

/// The shipped Mini45 wrench file with no deadband and no filter, written into this test's own
/// folder (`dqcell-e2e-<name>` in the temporary directory): `(folder, file)`.
pub fn quiet_wrench(name: &str) -> (PathBuf, PathBuf) {
    let cfg = repo().join("config");
    let wrench = std::fs::read_to_string(cfg.join("wrench/lwr4plus_mini45.toml"))
        .unwrap()
        .replace("force = 0.3", "force = 0.0")
        .replace("force_edge = 0.3", "force_edge = 0.0")
        .replace("moment = 0.02", "moment = 0.0")
        .replace("moment_edge = 0.02", "moment_edge = 0.0")
        .replace("kind = \"butterworth2\"", "kind = \"none\"")
        .replace("cutoff_hz = 30.0", "");
    let dir = std::env::temp_dir().join(format!("dqcell-e2e-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let wpath = dir.join("wrench.toml");
    std::fs::write(&wpath, wrench).unwrap();
    (dir, wpath)
}

/// The shipped configuration (FRI and RDT on loopback), under its own name and `ports`, with no
/// sensor noise, deadband or filter, so that the static deflection is f / K.
pub fn fri_config(name: &str, ports: [u16; 4]) -> PathBuf {
    let cfg = repo().join("config");
    let text = with_ports(
        &std::fs::read_to_string(cfg.join("cell.toml")).unwrap(),
        ports,
    )
    .replace("name = \"lwr\"", &format!("name = \"{name}\""))
    // a loaded test machine: topics count as stale after 0.5 s here (0.1 s shipped)
    .replace("[supervisor]\n", "[supervisor]\ntopic_deadline_s = 0.5\n")
    .replace(
        "robot = \"robots/lwr4plus.toml\"",
        &format!("robot = \"{}\"", cfg.join("robots/lwr4plus.toml").display()),
    )
    .replace("tool_mass = 0.3", "tool_mass = 0.0")
    .replace(
        "noise_std = [0.05, 0.05, 0.05, 0.002, 0.002, 0.002]",
        "noise_std = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    )
    .replace(
        "resolution = [0.0625, 0.0625, 0.0625, 0.00133, 0.00133, 0.00133]",
        "resolution = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    );
    assert!(text.contains("link = \"fri\"") && text.contains("sensor = \"netft\""));
    let (dir, wpath) = quiet_wrench(name);
    let text = text.replace(
        "wrench = \"wrench/lwr4plus_sim.toml\"",
        &format!("wrench = \"{}\"", wpath.display()),
    );
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// A configuration for this test: the shipped one, in lockstep over shared memory, under its own cell name, with
/// a short reference horizon and no deadband or noise, so that numbers are exact.
pub fn config(name: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("config/cell.toml")).unwrap();
    let cfg = repo().join("config");
    let text = text
        .replace("name = \"lwr\"", &format!("name = \"{name}\""))
        .replace("lockstep = false", "lockstep = true")
        // a loaded test machine may stall a lockstep cycle for a while: topics count as stale
        // after 0.5 s here (0.1 s in the shipped file)
        .replace("[supervisor]\n", "[supervisor]\ntopic_deadline_s = 0.5\n")
        // lockstep steps the simulator through the bus
        .replace("link = \"fri\"", "link = \"shm\"")
        .replace("sensor = \"netft\"", "sensor = \"shm\"")
        .replace("reference_horizon_s = 0.01", "reference_horizon_s = 0.0015")
        .replace(
            "robot = \"robots/lwr4plus.toml\"",
            &format!("robot = \"{}\"", cfg.join("robots/lwr4plus.toml").display()),
        )
        .replace(
            "wrench = \"wrench/lwr4plus_sim.toml\"",
            &format!(
                "wrench = \"{}\"",
                cfg.join("wrench/lwr4plus_mini45.toml").display()
            ),
        )
        .replace("tool_mass = 0.3", "tool_mass = 0.0")
        .replace(
            "noise_std = [0.05, 0.05, 0.05, 0.002, 0.002, 0.002]",
            "noise_std = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        )
        .replace(
            "resolution = [0.0625, 0.0625, 0.0625, 0.00133, 0.00133, 0.00133]",
            "resolution = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        );
    let (dir, wpath) = quiet_wrench(name);
    let text = text.replace(
        &format!(
            "wrench = \"{}\"",
            cfg.join("wrench/lwr4plus_mini45.toml").display()
        ),
        &format!("wrench = \"{}\"", wpath.display()),
    );
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

pub struct Processes(pub Vec<(&'static str, Child)>, pub String);

impl Processes {
    pub fn start(config: &PathBuf, name: &str) -> Processes {
        let mut v = Vec::new();
        for role in ["supervisor", "sim", "servo", "admittance"] {
            let c = Command::new(dqcell())
                .args([role, "--config"])
                .arg(config)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn()
                .unwrap();
            v.push((role, c));
        }
        Processes(v, name.to_string())
    }

    pub fn restart(&mut self, role: &'static str, config: &PathBuf) {
        self.0.retain(|(r, _)| *r != role);
        let c = Command::new(dqcell())
            .args([role, "--config"])
            .arg(config)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        self.0.push((role, c));
    }

    /// Sends `signal` to the process of `role` (SIGSTOP, SIGCONT, ...).
    pub fn signal(&self, role: &str, signal: rustix::process::Signal) {
        let (_, c) = self.0.iter().find(|(r, _)| *r == role).unwrap();
        let pid = rustix::process::Pid::from_raw(c.id() as i32).unwrap();
        rustix::process::kill_process(pid, signal).unwrap();
    }

    pub fn kill(&mut self, role: &str) {
        let (_, c) = self.0.iter_mut().find(|(r, _)| *r == role).unwrap();
        c.kill().unwrap();
        c.wait().unwrap();
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        interrupt_and_wait(self.0.iter_mut().map(|(_, c)| c), Duration::from_secs(3));
        let _ = Cell::remove_stale(&self.1);
    }
}

/// The pose of a message's `[f64; 8]`; a test fails on one the cell published that is none.
pub fn pose(v: &[f64; 8]) -> UnitDualQuat {
    UnitDualQuat::try_from_array(v)
        .unwrap_or_else(|e| panic!("not a pose off the bus ({e}): {v:?}"))
}

pub struct Client {
    pub states: bus::Subscriber<RobotState>,
    pub refs: bus::Subscriber<CompliantReference>,
    pub status: bus::Subscriber<CellStatus>,
    pub push: bus::Publisher<SimPush>,
    pub goal: bus::Publisher<Goal>,
    pub operator: bus::Publisher<bus::OperatorCommand>,
    pub state: Option<RobotState>,
    pub reference: Option<CompliantReference>,
    pub running: bool,
    pub last_status: Option<CellStatus>,
    pub _cell: Cell,
}

impl Client {
    pub fn open(name: &str) -> Client {
        let cell = Cell::open(name, Process::Client).unwrap();
        Client {
            states: cell.subscriber().unwrap(),
            refs: cell.subscriber().unwrap(),
            status: cell.subscriber().unwrap(),
            push: cell.publisher().unwrap(),
            goal: cell.publisher().unwrap(),
            operator: cell.publisher().unwrap(),
            state: None,
            reference: None,
            running: false,
            last_status: None,
            _cell: cell,
        }
    }

    pub fn poll(&mut self) {
        // a late subscriber (a restarted process) gets the goal's history when its publisher acts
        let _ = self.goal.update_connections();
        if let Some(s) = self.states.latest().unwrap() {
            self.state = Some(s);
        }
        if let Some(r) = self.refs.latest().unwrap() {
            self.reference = Some(r);
        }
        if let Some(s) = self.status.latest().unwrap() {
            self.running = s.state == CellStatus::RUNNING;
            self.last_status = Some(s);
        }
    }

    /// Polls until `f` holds, or panics after `timeout`.
    pub fn until(&mut self, what: &str, timeout: Duration, mut f: impl FnMut(&Client) -> bool) {
        let t = Instant::now();
        loop {
            self.poll();
            if f(self) {
                return;
            }
            assert!(t.elapsed() < timeout, "timed out waiting for: {what}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The servo cycle of the newest state.
    pub fn cycle(&self) -> u64 {
        self.state.map_or(0, |s| s.header.sequence)
    }
}

pub fn unique(tag: &str) -> String {
    format!("e2e-{tag}-{}", std::process::id())
}
