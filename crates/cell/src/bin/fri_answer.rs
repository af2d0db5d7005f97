//! `fri_answer`: the servo's answer latency over FRI against a cabinet in another process,
//! beside a bare UDP echo between the same two sides in the same run (issue 16, point 1).
//!
//! This program plays the KUKA cabinet and the Net F/T box, as `dqcell sim` does (the project's
//! simulated LWR4+ behind `fri::CabinetSim`, the RDT stream, the simulator's heartbeat), with its
//! own cabinet loop so that it can time each exchange: from just before a measurement datagram
//! (916 bytes) is sent to the moment its answer (376 bytes) is received. It starts a real cell
//! around it (`dqcell supervisor`, `dqcell servo`, `dqcell admittance` from the same build, on
//! the given configuration), waits until the servo commands (tracking the admittance's
//! reference, FRI in CMD), and then measures in alternating blocks of whole cycles:
//!
//! - servo blocks: each cycle's measurement to the servo's answer;
//! - echo blocks: at the cabinet's tick, before the measurement, a datagram of the
//!   measurement's size goes to the echo child, which sends back one of the answer's size; the
//!   cabinet's cycle then goes on as always (a cabinet cannot pause), the measurement going out
//!   when the echo's answer came. The echo takes the measurement's place in time, so the servo
//!   side's CPU has been idle as long before either wake-up (a VM's idle vCPU is slower to
//!   wake). The echo child is this program started again as `fri_answer echo`, with the
//!   servo's `[servo.rt]` settings (SCHED_FIFO priority, CPU, memory lock) and the same CPU
//!   pinning, its socket used as the servo's (`recv_from`, sender checked, `send_to`): the servo
//!   process itself cannot echo without a mode in the daemon that the daemon does not need, so
//!   the servo side of the echo is a second process set up exactly like the servo. The cabinet
//!   side is the same thread and the same loop for both.
//!
//! The servo's answers in the echo blocks (right after the echo, its CPU just awake) are
//! reported too. At the end the servo's own receive-to-answer histogram, from `servo/status`,
//! and the echo child's own receive-to-send show the wire's share (send, loopback, the
//! wake-ups on both sides). The servo's probe build (`tools/bench/servo_probes.patch`) puts its
//! receive and send times into its answers: the exchange is then split into out (sent to
//! `recv` returned), the servo's work, and back, for the servo and the echo alike.
//!
//! Usage:
//!
//! ```text
//! fri_answer [--config FILE] [--cycles N] [--block N] [--servo-cpu C] [--cabinet-cpu C]
//!            [--others-cpu C] [--cabinet-priority P] [--track-timeout S] [--log FILTER]
//!            [--keep-ports]
//! ```
//!
//! `--cycles`: samples per condition (default 30 000, 60 s at 1 kHz); `--block`: cycles per
//! block (default 500); `--servo-cpu`: the CPU of the servo and the echo child (both inherit it
//! from the thread that starts them), `--others-cpu` the supervisor's and the admittance's,
//! `--cabinet-cpu` the cabinet loop's; `--cabinet-priority`: the cabinet loop's SCHED_FIFO
//! priority (default 85, as the KRC stand-in of issue 16); `--track-timeout`: how long the cell
//! may take to start commanding (default 30 s). The cell runs on a copy of the configuration,
//! written beside it (`.fri_answer-PID.toml`, removed at the end), with the FRI and Net F/T ports
//! moved to free ones, so that another cell on the machine cannot take them; `--keep-ports`
//! runs on the configuration as it is. The configuration must use FRI (`cell.link =
//! "fri"`) and have a `[sim]` table (the simulated arm); the shipped `config/cell.toml` does.
//! Build both binaries first: `cargo build --release -p cell --bin dqcell --bin fri_answer`.
//!
//! Progress goes to stderr, the results to stdout. Exit status: 0 measured, 1 the cell or the
//! measurement failed, 2 bad arguments or configuration.

use std::net::{SocketAddr, UdpSocket};
use std::os::unix::process::CommandExt as _;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, Heartbeat, Process, ServoStatus};
use cell::link::mirror::{SensorFaults, SensorOut, SimCabinetArm, SimIo};
use cell::plan::{FriPlan, Overrides, Plan, RobotLinkPlan, SimPlan};
use cell::shell::{Beat, cycle_stats};
use cell::sim_robot::SimRobot;
use fri::{COMMAND_SIZE, MEASUREMENT_SIZE};

/// How the program was asked to run.
enum Mode {
    Bench(BenchArgs),
    Echo(EchoArgs),
}

struct BenchArgs {
    config: String,
    cycles: usize,
    block: usize,
    servo_cpu: Option<usize>,
    cabinet_cpu: Option<usize>,
    others_cpu: Option<usize>,
    cabinet_priority: u8,
    track_timeout: Duration,
    log: Option<String>,
    keep_ports: bool,
}

struct EchoArgs {
    peer: SocketAddr,
    priority: Option<u8>,
    cpu: Option<usize>,
    lock_memory: bool,
    best_effort: bool,
}

enum Failure {
    Input(String),
    Runtime(String),
}

const USAGE: &str = "usage: fri_answer [--config FILE] [--cycles N] [--block N] [--servo-cpu C] \
                     [--cabinet-cpu C] [--others-cpu C] [--cabinet-priority P] \
                     [--track-timeout S] [--log FILTER] [--keep-ports]";

const HELP: &str = "The servo's FRI answer latency against this program as the cabinet, beside a \
bare UDP echo from a child set up like the servo, in alternating blocks of one run.

  --config FILE          the cell (default config/cell.toml): cell.link = \"fri\", a [sim] table
  --cycles N             exchanges per condition (default 30000)
  --block N              cycles per block (default 500)
  --servo-cpu C          the CPU of the servo and of the echo child
  --others-cpu C         the CPU of the supervisor and the admittance
  --cabinet-cpu C        the CPU of the cabinet loop
  --cabinet-priority P   the cabinet loop's SCHED_FIFO priority (default 85)
  --track-timeout S      how long the cell may take to command (default 30 s)
  --log FILTER           the cell's log filter (as dqcell --log)
  --keep-ports           the configuration's FRI and Net F/T ports (default: a copy of the
                         configuration beside it with free ports, so that other cells on the
                         machine cannot collide with the benchmark's)

Build first: cargo build --release -p cell --bin dqcell --bin fri_answer.
Exit status: 0 measured, 1 the cell or the measurement failed, 2 bad arguments or configuration.";

fn main() -> ExitCode {
    let mode = match parse_args(std::env::args().skip(1).collect()) {
        Ok(m) => m,
        Err(e) if e == "help" => {
            println!("{USAGE}\n\n{HELP}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("fri_answer: {e}");
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let result = match mode {
        Mode::Echo(e) => run_echo(&e).map_err(Failure::Runtime),
        Mode::Bench(b) => run_bench(&b),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            eprintln!("fri_answer: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("fri_answer: {m}");
            ExitCode::from(1)
        }
    }
}

fn parse_count(flag: &str, v: &str, min: usize) -> Result<usize, String> {
    v.parse::<usize>()
        .ok()
        .filter(|&n| n >= min)
        .ok_or_else(|| format!("{flag} {v}: not a whole number >= {min}"))
}

fn parse_cpu(flag: &str, v: &str) -> Result<usize, String> {
    v.parse::<usize>()
        .ok()
        .filter(|&c| c < 1024)
        .ok_or_else(|| format!("{flag} {v}: not a CPU number (0..1023)"))
}

fn parse_priority(flag: &str, v: &str) -> Result<u8, String> {
    v.parse::<u8>()
        .ok()
        .filter(|p| rt::FIFO_PRIORITIES.contains(p))
        .ok_or_else(|| format!("{flag} {v}: not a SCHED_FIFO priority (1..=99)"))
}

fn parse_args(args: Vec<String>) -> Result<Mode, String> {
    let mut it = args.into_iter().peekable();
    if it.peek().is_some_and(|a| a == "echo") {
        it.next();
        let mut peer = None;
        let mut e = EchoArgs {
            peer: SocketAddr::from(([127, 0, 0, 1], 0)),
            priority: None,
            cpu: None,
            lock_memory: false,
            best_effort: false,
        };
        while let Some(a) = it.next() {
            let mut value = || it.next().ok_or_else(|| format!("{a}: a value is missing"));
            match a.as_str() {
                "--peer" => {
                    let v = value()?;
                    peer = Some(
                        v.parse()
                            .map_err(|_| format!("--peer {v}: not an address (IP:port)"))?,
                    );
                }
                "--priority" => e.priority = Some(parse_priority("--priority", &value()?)?),
                "--cpu" => e.cpu = Some(parse_cpu("--cpu", &value()?)?),
                "--lock-memory" => e.lock_memory = true,
                "--best-effort" => e.best_effort = true,
                _ => return Err(format!("echo: {a}: not an argument of the echo child")),
            }
        }
        e.peer = peer.ok_or("echo: --peer is required")?;
        return Ok(Mode::Echo(e));
    }
    let mut b = BenchArgs {
        config: "config/cell.toml".into(),
        cycles: 30_000,
        block: 500,
        servo_cpu: None,
        cabinet_cpu: None,
        others_cpu: None,
        cabinet_priority: 85,
        track_timeout: Duration::from_secs(30),
        log: None,
        keep_ports: false,
    };
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a}: a value is missing"));
        match a.as_str() {
            "--config" => b.config = value()?,
            "--cycles" => b.cycles = parse_count("--cycles", &value()?, 100)?,
            "--block" => b.block = parse_count("--block", &value()?, 1)?,
            "--servo-cpu" => b.servo_cpu = Some(parse_cpu("--servo-cpu", &value()?)?),
            "--cabinet-cpu" => b.cabinet_cpu = Some(parse_cpu("--cabinet-cpu", &value()?)?),
            "--others-cpu" => b.others_cpu = Some(parse_cpu("--others-cpu", &value()?)?),
            "--cabinet-priority" => {
                b.cabinet_priority = parse_priority("--cabinet-priority", &value()?)?;
            }
            "--track-timeout" => {
                let v = value()?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0 && *s <= 3600.0)
                    .ok_or_else(|| format!("--track-timeout {v}: seconds in (0, 3600]"))?;
                b.track_timeout = Duration::from_secs_f64(s);
            }
            "--log" => b.log = Some(value()?),
            "--keep-ports" => b.keep_ports = true,
            "-h" | "--help" => return Err("help".into()),
            _ => return Err(format!("{a}: not an argument of fri_answer")),
        }
    }
    Ok(Mode::Bench(b))
}

// ---------------------------------------------------------------------------------------------
// The echo child: the servo's side of the bare echo.

/// How long the echo child waits for a datagram before it concludes its parent is gone.
const ECHO_IDLE: Duration = Duration::from_secs(5);

fn run_echo(e: &EchoArgs) -> Result<(), String> {
    let config = rt::LoopConfig {
        period_ns: 1_000_000,
        priority: e.priority,
        cpu: e.cpu,
        lock_memory: e.lock_memory,
        policy: if e.best_effort {
            rt::Strictness::BestEffort
        } else {
            rt::Strictness::Required
        },
    };
    let applied = rt::prepare(&config).map_err(|err| format!("echo: {err}"))?;
    // as the servo's FRI socket (`fri::RemoteSocket`): unconnected, `recv_from` with the
    // sender checked, `send_to` the peer
    let socket = UdpSocket::bind("127.0.0.1:0").map_err(|err| format!("echo: bind: {err}"))?;
    socket
        .set_read_timeout(Some(ECHO_IDLE))
        .map_err(|err| format!("echo: {err}"))?;
    eprintln!(
        "fri_answer: echo child {} on {}: {applied}",
        std::process::id(),
        socket
            .local_addr()
            .map_or_else(|_| "?".into(), |a| a.to_string())
    );
    socket
        .send_to(b"hello", e.peer)
        .map_err(|err| format!("echo: {}: {err}", e.peer))?;
    let mut rx = [0u8; 2048];
    let mut tx = [0u8; COMMAND_SIZE];
    // the answer carries the sequence number, the previous exchange's receive-to-send-returned
    // time (the echo's own figure, as the servo's receive-to-answer in `servo/status`), and
    // when this datagram's `recv` returned and its `send` began (CLOCK_MONOTONIC, ns)
    let mut own_ns = 0u64;
    loop {
        match socket.recv_from(&mut rx) {
            Ok((n, from)) if from == e.peer && n == MEASUREMENT_SIZE => {
                let received = bus::monotonic_ns();
                tx[..8].copy_from_slice(&rx[..8]);
                tx[8..16].copy_from_slice(&own_ns.to_le_bytes());
                tx[16..24].copy_from_slice(&received.to_le_bytes());
                tx[24..32].copy_from_slice(&bus::monotonic_ns().to_le_bytes());
                let _ = socket.send_to(&tx, e.peer);
                own_ns = bus::monotonic_ns().saturating_sub(received);
            }
            Ok((_, from)) if from != e.peer => {}
            // "stop", or anything else from the bench: done
            Ok(_) => return Ok(()),
            Err(err)
                if matches!(
                    err.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Err("echo: no datagram for 5 s; the bench is gone".into());
            }
            Err(err) if err.kind() == std::io::ErrorKind::Interrupted => {}
            Err(err) => return Err(format!("echo: {err}")),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The cell's processes.

/// The cell's processes and the echo child, stopped in order when dropped.
struct Kids {
    kids: Vec<(&'static str, Child)>,
    cell: String,
}

impl Kids {
    /// Starts `cmd` from a thread pinned to `cpu` (the child inherits the thread's CPU mask).
    fn spawn(
        &mut self,
        role: &'static str,
        mut cmd: Command,
        cpu: Option<usize>,
    ) -> Result<u32, Failure> {
        cmd.process_group(0).stdin(Stdio::null());
        let child = std::thread::scope(|s| {
            s.spawn(move || {
                if let Some(c) = cpu {
                    let pin = rt::LoopConfig {
                        cpu: Some(c),
                        ..rt::LoopConfig::new(1_000_000)
                    };
                    rt::prepare(&pin).map_err(|e| Failure::Input(format!("CPU {c}: {e}")))?;
                }
                cmd.spawn()
                    .map_err(|e| Failure::Runtime(format!("cannot start the {role}: {e}")))
            })
            .join()
            .map_err(|_| Failure::Runtime(format!("starting the {role} failed")))?
        })?;
        let pid = child.id();
        self.kids.push((role, child));
        Ok(pid)
    }

    fn exited(&mut self) -> Option<(&'static str, String)> {
        self.kids.iter_mut().find_map(|(r, c)| match c.try_wait() {
            Ok(Some(status)) => Some((*r, status.to_string())),
            _ => None,
        })
    }

    /// SIGINT to `role` and a wait of up to 3 s, then SIGKILL.
    fn stop(&mut self, role: &str) {
        let Some((_, c)) = self.kids.iter_mut().find(|(r, _)| *r == role) else {
            return;
        };
        if matches!(c.try_wait(), Ok(Some(_))) {
            return;
        }
        if let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32) {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
        }
        let until = Instant::now() + Duration::from_secs(3);
        while Instant::now() < until {
            if matches!(c.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = c.kill();
        let _ = c.wait();
    }

    fn stop_all(&mut self) {
        for role in ["admittance", "servo", "echo", "supervisor"] {
            self.stop(role);
        }
        let _ = Cell::remove_stale(&self.cell);
    }
}

impl Drop for Kids {
    fn drop(&mut self) {
        self.stop_all();
    }
}

/// `SCHED_FIFO 80, CPUs 1` of a process's main thread, from `/proc`.
fn scheduling_of(pid: u32) -> String {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // the fields after the command's closing parenthesis; rt_priority and policy are the 40th
    // and 41st of the line, the 38th and 39th after it
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or(Vec::new(), |(_, rest)| rest.split_whitespace().collect());
    let prio = fields.get(37).copied().unwrap_or("?");
    let policy = match fields.get(38).copied() {
        Some("0") => "SCHED_OTHER".to_string(),
        Some("1") => format!("SCHED_FIFO {prio}"),
        Some("2") => format!("SCHED_RR {prio}"),
        Some(p) => format!("policy {p}"),
        None => "policy ?".into(),
    };
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let cpus = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map_or("?", str::trim);
    format!("{policy}, CPUs {cpus}")
}

// ---------------------------------------------------------------------------------------------
// The cabinet loop.

/// What the main thread and the cabinet thread share.
#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    measure: AtomicBool,
    done: AtomicBool,
    servo_n: AtomicU64,
    echo_n: AtomicU64,
    /// FRI state (0 OFF, 1 MON, 2 CMD) and quality (0..3), for the progress lines.
    fri: AtomicU64,
}

/// Samples of one condition: exchanges answered (ns), and those not answered within the wait.
#[derive(Default)]
struct Samples {
    ns: Vec<u64>,
    censored: u64,
    limit_ns: u64,
}

impl Samples {
    fn with_capacity(n: usize, limit_ns: u64) -> Samples {
        Samples {
            ns: Vec::with_capacity(n),
            censored: 0,
            limit_ns,
        }
    }

    fn len(&self) -> usize {
        self.ns.len() + self.censored as usize
    }

    fn push(&mut self, got: Option<u64>) {
        match got {
            Some(v) if self.ns.len() < self.ns.capacity() => self.ns.push(v),
            Some(_) => {}
            None => self.censored += 1,
        }
    }

    /// Sorts the answers (before the percentiles).
    fn sort(&mut self) {
        self.ns.sort_unstable();
    }

    /// The nearest-rank percentile (ns) of the sorted answers, the unanswered counting as
    /// beyond every answer: `None` when the rank falls among them.
    fn percentile(&self, p: f64) -> Option<u64> {
        let total = self.len();
        if total == 0 {
            return None;
        }
        let rank = ((total as f64 * p).ceil() as usize).clamp(1, total) - 1;
        self.ns.get(rank).copied()
    }

    fn max(&self) -> Option<u64> {
        if self.censored > 0 {
            None
        } else {
            self.percentile(1.0)
        }
    }
}

/// What the cabinet thread measured.
struct Measured {
    servo: Samples,
    servo_in_echo: Samples,
    echo: Samples,
    /// The echo child's own receive-to-send-returned times (ns).
    echo_own: rt::Histogram,
    /// The exchanges in three parts: the echo's, and the servo's (its probe build only).
    echo_split: Split,
    servo_split: Split,
    /// The cabinet loop's wake lateness in the FRI slots (ns).
    lateness: rt::Histogram,
    /// The cabinet's counters when the measurement started and ended.
    stats: (fri::CabinetStats, fri::CabinetStats),
    /// FRI's state and quality at the end of the measurement.
    end_state: (fri::FriState, fri::Quality),
    applied: String,
}

struct CabinetSetup {
    plan: Plan,
    fri: FriPlan,
    sim: SimPlan,
    echo: UdpSocket,
    priority: u8,
    cpu: Option<usize>,
    cycles: usize,
    block: usize,
}

fn io_err(what: &str) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{what}: {e}")
}

/// A blocking receive of the datagram `accept` takes, up to `limit_ns` after `t0`; the time
/// from `t0` to its arrival (ns). Datagrams it does not take (a late answer to an earlier
/// exchange) are skipped.
fn receive_answer(
    socket: &UdpSocket,
    rx: &mut [u8],
    t0: u64,
    limit_ns: u64,
    mut accept: impl FnMut(&[u8], u64) -> bool,
) -> Option<u64> {
    loop {
        match socket.recv(rx) {
            Ok(n) => {
                let t1 = bus::monotonic_ns();
                if accept(rx.get(..n).unwrap_or(&[]), t1) {
                    return Some(t1.saturating_sub(t0));
                }
                if t1.saturating_sub(t0) >= limit_ns {
                    return None;
                }
            }
            // timed out, or the peer's port is not bound (yet): no answer
            Err(_) => return None,
        }
    }
}

/// The servo's probe build (`tools/bench/servo_probes.patch`) puts, in each answer's KRL
/// integers 12..15, when its `recv` returned and when its answer's encoding and `send` began
/// (CLOCK_MONOTONIC ns, two little-endian u64); the daemon sends zeros there.
fn probe_marks(answer: &[u8]) -> (u64, u64) {
    let Ok(c) = fri::CommandDatagram::decode(answer) else {
        return (0, 0);
    };
    let v = |i: usize| {
        let lo = u64::from(c.krl.ints[i] as u32);
        let hi = u64::from(c.krl.ints[i + 1] as u32);
        lo | hi << 32
    };
    (v(12), v(14))
}

/// An exchange in three: out (sent -> the peer's `recv` returned), the peer's work until its
/// `send` began, back (its `send` began -> the answer received), each as a histogram.
#[derive(Default)]
struct Split {
    out: rt::Histogram,
    work: rt::Histogram,
    back: rt::Histogram,
}

impl Split {
    /// The exchange sent at `t0` and answered after `rtt`, the peer's `recv` returning at
    /// `rx` and its `send` beginning at `tx` (ns; unordered marks are ignored).
    fn record(&mut self, t0: u64, rtt: u64, rx: u64, tx: u64) {
        let t1 = t0 + rtt;
        if !(t0 <= rx && rx <= tx && tx <= t1) {
            return;
        }
        self.out.record(rx - t0);
        self.work.record(tx - rx);
        self.back.record(t1 - tx);
    }

    fn line(&self, name: &str) -> Option<String> {
        if self.out.count() == 0 {
            return None;
        }
        let f = |h: &rt::Histogram| {
            let p = h.percentiles();
            format!(
                "{:>7.1} / {:>7.1}",
                p.p50_ns as f64 * 1e-3,
                p.p99_ns as f64 * 1e-3
            )
        };
        Some(format!(
            "{name:<12} {:>7}   {}   {}   {}",
            self.out.count(),
            f(&self.out),
            f(&self.work),
            f(&self.back)
        ))
    }
}

fn run_cabinet(setup: CabinetSetup, shared: &Shared) -> Result<Measured, String> {
    let CabinetSetup {
        plan,
        fri,
        sim,
        echo,
        priority,
        cpu,
        cycles,
        block,
    } = setup;
    let period_ns = plan.servo.period_ns;
    let applied = rt::prepare(&rt::LoopConfig {
        period_ns,
        priority: Some(priority),
        cpu,
        lock_memory: true,
        policy: rt::Strictness::BestEffort,
    })
    .map_err(|e| format!("cabinet: {e}"))?;
    let cell = Cell::open(&plan.name, Process::Sim).map_err(|e| format!("cabinet: {e}"))?;
    let torque = plan.servo.inner.is_torque();
    let robot = SimRobot::new(
        &plan.chain,
        &sim.q0,
        torque,
        sim.lag_s,
        sim.sensor.clone(),
        sim::Environment::Free,
    )
    .map_err(|e| format!("cabinet: the simulated arm: {e}"))?;
    let arm = SimCabinetArm::new(robot, &plan.chain).map_err(|e| format!("cabinet: {e}"))?;
    let mut cab = fri::CabinetSim::new(
        fri::CabinetConfig {
            cycle_s: 1.0 / plan.servo.rate_hz,
            control: if torque {
                fri::ControlMode::JointImpedance
            } else {
                fri::ControlMode::Position
            },
            ..fri::CabinetConfig::default()
        },
        arm,
    )
    .map_err(|e| format!("cabinet: {e:?}"))?;
    let socket = UdpSocket::bind(fri.cabinet).map_err(io_err("cabinet: binding fri.cabinet"))?;
    socket
        .connect(fri.local)
        .map_err(io_err("cabinet: fri.local"))?;
    let mut io = SimIo {
        ft: SensorOut::open(&plan.sensor, &cell).map_err(|e| format!("cabinet: {e}"))?,
        pushes: cell.subscriber().map_err(|e| format!("cabinet: {e}"))?,
        fault_topic: cell.subscriber().map_err(|e| format!("cabinet: {e}"))?,
        faults: SensorFaults::default(),
    };
    let mut beat = Beat::new(&cell, Process::Sim).map_err(|e| format!("cabinet: {e}"))?;
    beat.send(Heartbeat::READY, bus::CycleStats::default(), true);
    // the waits: the echo up to 40 % of the cycle; the answer until shortly before the next
    // tick (a tenth of the cycle before it, half of it when the echo went first)
    let echo_limit_ns = period_ns * 4 / 10;
    let fri_limit_ns = period_ns * 9 / 10;
    let fri_limit_echo_ns = period_ns / 2;
    echo.set_read_timeout(Some(Duration::from_nanos(echo_limit_ns)))
        .map_err(io_err("cabinet: echo socket"))?;
    let mut fri_timeout = 0u64;
    let mut m = Measured {
        servo: Samples::with_capacity(cycles, fri_limit_ns),
        servo_in_echo: Samples::with_capacity(cycles, fri_limit_echo_ns),
        echo: Samples::with_capacity(cycles, echo_limit_ns),
        echo_own: rt::Histogram::new(),
        echo_split: Split::default(),
        servo_split: Split::default(),
        lateness: rt::Histogram::new(),
        stats: (fri::CabinetStats::default(), fri::CabinetStats::default()),
        end_state: (fri::FriState::Mon, fri::Quality::Unacceptable),
        applied: applied.to_string(),
    };
    let mut lp = rt::PeriodicLoop::new(period_ns).map_err(|e| format!("cabinet: {e:?}"))?;
    let mut tx = [0u8; MEASUREMENT_SIZE];
    let mut rx = [0u8; 2048];
    let mut echo_tx = [0u8; MEASUREMENT_SIZE];
    let mut k = 0u64;
    let mut drain = false;
    let mut measuring: Option<u64> = None;
    let mut last_state = None;
    while !shared.stop.load(Ordering::Relaxed) {
        let wake = lp.wait();
        if drain {
            // an answer that came after the last wait is still in time for this tick
            let now = bus::monotonic_ns();
            if socket.set_nonblocking(true).is_ok() {
                while let Ok(n) = socket.recv(&mut rx) {
                    let _ = cab.on_command(rx.get(..n).unwrap_or(&[]), now);
                }
                let _ = socket.set_nonblocking(false);
            }
        }
        if !shared.measure.load(Ordering::Relaxed) {
            measuring = None;
        } else if measuring.is_none() {
            measuring = Some(k);
            m.stats.0 = *cab.stats();
        }
        let recording = measuring.is_some() && !shared.done.load(Ordering::Relaxed);
        let echo_block =
            recording && measuring.is_some_and(|k0| ((k - k0) / block as u64) % 2 == 1);
        if echo_block {
            // the echo first, at the tick, where the measurement goes in the servo blocks: the
            // servo side's CPU has been as long without work as it is before a measurement
            let seq = k.to_le_bytes();
            echo_tx[..8].copy_from_slice(&seq);
            let mut marks = [0u64; 3];
            let t0 = bus::monotonic_ns();
            let got = match echo.send(&echo_tx) {
                Ok(_) => receive_answer(&echo, &mut rx, t0, echo_limit_ns, |b, _| {
                    let ours = b.len() == COMMAND_SIZE && b[..8] == seq;
                    if ours {
                        for (i, v) in marks.iter_mut().enumerate() {
                            let mut w = [0u8; 8];
                            w.copy_from_slice(&b[8 + 8 * i..16 + 8 * i]);
                            *v = u64::from_le_bytes(w);
                        }
                    }
                    ours
                }),
                Err(_) => None,
            };
            m.echo.push(got);
            if marks[0] > 0 {
                m.echo_own.record(marks[0]);
            }
            if let Some(rtt) = got {
                m.echo_split.record(t0, rtt, marks[1], marks[2]);
            }
            shared.echo_n.store(m.echo.len() as u64, Ordering::Relaxed);
        }
        // the cabinet's cycle
        let limit_ns = if echo_block {
            fri_limit_echo_ns
        } else {
            fri_limit_ns
        };
        if fri_timeout != limit_ns {
            socket
                .set_read_timeout(Some(Duration::from_nanos(limit_ns)))
                .map_err(io_err("cabinet: FRI socket"))?;
            fri_timeout = limit_ns;
        }
        io.apply_pushes(&mut cab.arm_mut().robot);
        let tick = match cab.tick(bus::monotonic_ns(), &mut tx) {
            Ok(t) => t,
            Err(e) => return Err(format!("cabinet: the measurement: {e:?}")),
        };
        let t0 = bus::monotonic_ns();
        let mut marks = (0u64, 0u64);
        let got = match socket.send(&tx) {
            Ok(_) => receive_answer(&socket, &mut rx, t0, limit_ns, |b, t1| {
                let ok = cab.on_command(b, t1).is_ok();
                if ok && recording && !echo_block {
                    marks = probe_marks(b);
                }
                ok
            }),
            Err(_) => None,
        };
        drain = got.is_none();
        if let Some(rtt) = got
            && marks.0 > 0
        {
            m.servo_split.record(t0, rtt, marks.0, marks.1);
        }
        if recording {
            m.lateness.record(wake.lateness_ns);
            if echo_block {
                m.servo_in_echo.push(got);
            } else {
                m.servo.push(got);
                shared
                    .servo_n
                    .store(m.servo.len() as u64, Ordering::Relaxed);
            }
            if m.servo.len() >= cycles && m.echo.len() >= cycles {
                m.stats.1 = *cab.stats();
                m.end_state = (cab.state(), cab.quality());
                shared.done.store(true, Ordering::Relaxed);
            }
        }
        if last_state != Some((tick.state, tick.quality)) {
            eprintln!(
                "fri_answer: cabinet: FRI {:?}, quality {:?}",
                tick.state, tick.quality
            );
            last_state = Some((tick.state, tick.quality));
        }
        shared.fri.store(
            (tick.state as u64) << 8 | tick.quality as u64,
            Ordering::Relaxed,
        );
        // after the answer: the sensor's record, the simulator's heartbeat
        k += 1;
        let arm = cab.arm();
        let (t, wrench, seq) = (arm.robot.time(), arm.wrench, arm.sensor_sequence);
        io.emit(t, k, wrench, seq)
            .map_err(|e| format!("cabinet: {e}"))?;
        beat.send(
            Heartbeat::RUNNING,
            cycle_stats(&lp.stats().snapshot()),
            false,
        );
        lp.cycle_done();
    }
    beat.send(Heartbeat::STOPPING, bus::CycleStats::default(), true);
    let _ = echo.send(b"stop");
    if !shared.done.load(Ordering::Relaxed) {
        m.stats.1 = *cab.stats();
        m.end_state = (cab.state(), cab.quality());
    }
    Ok(m)
}

// ---------------------------------------------------------------------------------------------
// The bench.

fn us(ns: Option<u64>) -> String {
    ns.map_or_else(
        || "    > lim".into(),
        |v| format!("{:>9.1}", v as f64 * 1e-3),
    )
}

fn row(name: &str, s: &Samples) -> String {
    format!(
        "{name:<44} {:>7} {:>6} {} {} {} {}",
        s.len(),
        s.censored,
        us(s.percentile(0.5)),
        us(s.percentile(0.99)),
        us(s.percentile(0.999)),
        us(s.max())
    )
}

fn ratio(a: Option<u64>, b: Option<u64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0 => format!("{:>9.2}", a as f64 / b as f64),
        _ => "        -".into(),
    }
}

fn hold_name(h: u32) -> &'static str {
    match h {
        ServoStatus::TRACKING => "tracking",
        ServoStatus::HOLD_NO_REFERENCE => "holding: no reference",
        ServoStatus::HOLD_STALE_REFERENCE => "holding: stale reference",
        ServoStatus::HOLD_INVALID_REFERENCE => "holding: invalid reference",
        ServoStatus::HOLD_SUPERVISOR => "holding: supervisor",
        ServoStatus::HOLD_INNER_LOOP => "holding: inner loop",
        ServoStatus::HOLD_LINK => "holding: link not taking commands",
        ServoStatus::HOLD_NO_MEASUREMENT => "holding: no measurement",
        ServoStatus::HOLD_MEASUREMENT_REFUSED => "holding: measurement refused",
        ServoStatus::HOLD_STARTING => "starting",
        _ => "unknown",
    }
}

fn describe(s: Option<&ServoStatus>, c: Option<&CellStatus>) -> String {
    let servo = s.map_or_else(
        || "no servo/status yet".to_string(),
        |s| {
            format!(
                "servo {}, link state {} quality {}",
                hold_name(s.hold),
                s.link_state,
                s.link_quality
            )
        },
    );
    let cell = c.map_or_else(
        || "no cell status yet".to_string(),
        |c| format!("cell state {} cause {} \"{}\"", c.state, c.cause, c.text()),
    );
    format!("{servo}; {cell}")
}

/// The configuration with fresh ports: a copy beside the original (its relative paths stay
/// valid), removed when dropped.
struct TempConfig {
    path: String,
}

impl Drop for TempConfig {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// A free UDP port on `addr`'s address (bound and released: another program could take it
/// before the cell binds it, which the cell then reports).
fn free_port(addr: SocketAddr) -> Result<SocketAddr, String> {
    let s = UdpSocket::bind(SocketAddr::new(addr.ip(), 0))
        .map_err(|e| format!("no free port on {}: {e}", addr.ip()))?;
    s.local_addr().map_err(|e| e.to_string())
}

/// `config`'s text with `[fri]` `local`, `cabinet` and `[netft]` `local`, `sensor` moved to
/// free ports on the same addresses, written beside `config`: other cells on this machine
/// (the shipped configuration's ports are fixed) cannot collide with the benchmark's.
fn with_fresh_ports(config: &str, plan: &Plan) -> Result<TempConfig, Failure> {
    let text =
        std::fs::read_to_string(config).map_err(|e| Failure::Input(format!("{config}: {e}")))?;
    let mut table: toml::Table = text
        .parse()
        .map_err(|e| Failure::Input(format!("{config}: {e}")))?;
    let mut set = |t: &str, key: &str, addr: SocketAddr| -> Result<(), Failure> {
        let fresh = free_port(addr).map_err(Failure::Runtime)?;
        if let Some(toml::Value::Table(tab)) = table.get_mut(t) {
            tab.insert(key.into(), toml::Value::String(fresh.to_string()));
        }
        Ok(())
    };
    if let RobotLinkPlan::Fri(f) = plan.robot {
        set("fri", "local", f.local)?;
        set("fri", "cabinet", f.cabinet)?;
    }
    if let cell::plan::SensorPlan::Netft(n) = plan.sensor {
        set("netft", "local", n.local)?;
        set("netft", "sensor", n.sensor)?;
    }
    let out = toml::to_string(&table).map_err(|e| Failure::Runtime(e.to_string()))?;
    let dir = std::path::Path::new(config)
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let path = dir
        .join(format!(".fri_answer-{}.toml", std::process::id()))
        .to_string_lossy()
        .into_owned();
    std::fs::write(&path, out).map_err(|e| {
        Failure::Runtime(format!(
            "{path}: {e} (the benchmark writes its copy of the configuration, with fresh ports, \
             beside it; --keep-ports uses the configuration's own)"
        ))
    })?;
    Ok(TempConfig { path })
}

fn run_bench(args: &BenchArgs) -> Result<(), Failure> {
    let name = format!("friansw-{}", std::process::id());
    let overrides = Overrides {
        cell: Some(name.clone()),
        ..Overrides::default()
    };
    let plan = Plan::load(&args.config, &overrides).map_err(|e| Failure::Input(e.to_string()))?;
    let temp = if args.keep_ports {
        None
    } else {
        Some(with_fresh_ports(&args.config, &plan)?)
    };
    let config = temp
        .as_ref()
        .map_or(args.config.as_str(), |t| t.path.as_str());
    let plan = Plan::load(config, &overrides).map_err(|e| Failure::Input(e.to_string()))?;
    let RobotLinkPlan::Fri(fri_plan) = plan.robot else {
        return Err(Failure::Input(format!(
            "{}: cell.link is not \"fri\": the benchmark plays the FRI cabinet",
            args.config
        )));
    };
    let Some(sim) = plan.sim.clone() else {
        return Err(Failure::Input(format!(
            "{}: no simulated robot (cell.simulated = false or no [sim]): the benchmark's cabinet \
             drives the simulated arm",
            args.config
        )));
    };
    let servo_rt = plan.servo.rt;
    if let (Some(a), Some(b)) = (servo_rt.cpu, args.servo_cpu)
        && a != b
    {
        return Err(Failure::Input(format!(
            "--servo-cpu {b}: {} pins the servo to CPU {a} ([servo.rt] cpu)",
            args.config
        )));
    }
    let servo_cpu = args.servo_cpu.or(servo_rt.cpu);
    let allowed = rt::allowed_cpus();
    for (flag, cpu) in [
        ("--servo-cpu", servo_cpu),
        ("--cabinet-cpu", args.cabinet_cpu),
        ("--others-cpu", args.others_cpu),
    ] {
        if let Some(c) = cpu
            && !allowed.contains(c)
        {
            let list: Vec<String> = allowed.iter().map(|c| c.to_string()).collect();
            return Err(Failure::Input(format!(
                "{flag} {c}: not a CPU this process may use ({})",
                list.join(", ")
            )));
        }
    }
    let exe = cell::launcher::dqcell_executable().map_err(|e| Failure::Input(e.to_string()))?;
    let me = std::env::current_exe().map_err(|e| Failure::Runtime(e.to_string()))?;
    bus::iceoryx2::prelude::set_log_level_from_env_or(bus::iceoryx2::prelude::LogLevel::Error);
    let stop_asked = Arc::new(AtomicBool::new(false));
    {
        let s = stop_asked.clone();
        ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
            .map_err(|e| Failure::Runtime(format!("the Ctrl-C handler: {e}")))?;
    }
    let _ = Cell::remove_stale(&name);
    let mut kids = Kids {
        kids: Vec::new(),
        cell: name.clone(),
    };
    let role = |r: &str| {
        let mut c = Command::new(&exe);
        c.arg(r).arg("--config").arg(config);
        c.args(["--cell", &name]);
        if let Some(l) = &args.log {
            c.args(["--log", l]);
        }
        c
    };
    // the supervisor first, then the echo child, the cabinet, the servo and the admittance
    let sup_pid = kids.spawn("supervisor", role("supervisor"), args.others_cpu)?;
    let echo = UdpSocket::bind("127.0.0.1:0").map_err(|e| Failure::Runtime(e.to_string()))?;
    let echo_addr = echo
        .local_addr()
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut echo_cmd = Command::new(&me);
    echo_cmd.args(["echo", "--peer", &echo_addr.to_string()]);
    if let Some(p) = servo_rt.priority {
        echo_cmd.args(["--priority", &p.to_string()]);
    }
    if let Some(c) = servo_rt.cpu {
        echo_cmd.args(["--cpu", &c.to_string()]);
    }
    if servo_rt.lock_memory {
        echo_cmd.arg("--lock-memory");
    }
    if servo_rt.policy == rt::Strictness::BestEffort {
        echo_cmd.arg("--best-effort");
    }
    let echo_pid = kids.spawn("echo", echo_cmd, servo_cpu)?;
    echo.set_read_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut hello = [0u8; 16];
    let child_addr = match echo.recv_from(&mut hello) {
        Ok((5, a)) if &hello[..5] == b"hello" => a,
        _ => {
            return Err(Failure::Runtime(
                "the echo child did not say hello within 5 s".into(),
            ));
        }
    };
    echo.connect(child_addr)
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let shared = Arc::new(Shared::default());
    let setup = CabinetSetup {
        plan: plan.clone(),
        fri: fri_plan,
        sim,
        echo,
        priority: args.cabinet_priority,
        cpu: args.cabinet_cpu,
        cycles: args.cycles,
        block: args.block,
    };
    let cabinet = {
        let shared = shared.clone();
        std::thread::Builder::new()
            .name("cabinet".into())
            .spawn(move || run_cabinet(setup, &shared))
            .map_err(|e| Failure::Runtime(format!("the cabinet thread: {e}")))?
    };
    let servo_pid = kids.spawn("servo", role("servo"), servo_cpu)?;
    let adm_pid = kids.spawn("admittance", role("admittance"), args.others_cpu)?;
    let client = Cell::open(&name, Process::Client).map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut statuses = client
        .subscriber::<ServoStatus>()
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut cell_status = client
        .subscriber::<CellStatus>()
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut last: Option<ServoStatus> = None;
    let mut last_cell: Option<CellStatus> = None;
    let started = Instant::now();
    let mut tracking_since: Option<Instant> = None;
    let mut at_start: Option<ServoStatus> = None;
    let mut last_progress = Instant::now();
    // status messages not tracking during the measurement, by reason (`ServoStatus::hold`)
    let mut holds_seen = [0u64; 16];
    let mut scheduling_shown = false;
    let fail = |kids: &mut Kids, shared: &Shared, m: String| {
        shared.stop.store(true, Ordering::Relaxed);
        kids.stop_all();
        Failure::Runtime(m)
    };
    eprintln!(
        "fri_answer: cell \"{name}\" from {} (FRI: servo {}, cabinet {}); waiting for the servo \
         to command ...",
        args.config, fri_plan.local, fri_plan.cabinet
    );
    loop {
        std::thread::sleep(Duration::from_millis(20));
        if stop_asked.load(Ordering::Relaxed) {
            return Err(fail(&mut kids, &shared, "interrupted".into()));
        }
        if let Some((r, status)) = kids.exited() {
            let m = format!("the {r} process ended ({status})");
            return Err(fail(&mut kids, &shared, m));
        }
        if cabinet.is_finished() {
            let m = match cabinet.join() {
                Ok(Err(e)) => e,
                _ => "the cabinet thread ended".into(),
            };
            return Err(fail(&mut kids, &shared, m));
        }
        if let Ok(Some(c)) = cell_status.latest() {
            last_cell = Some(c);
        }
        let _ = statuses.for_each(|s| {
            if at_start.is_some() && s.hold != ServoStatus::TRACKING {
                holds_seen[(s.hold as usize).min(15)] += 1;
            }
            last = Some(*s);
        });
        let tracking = last.is_some_and(|s| {
            s.hold == ServoStatus::TRACKING && s.link_state == ServoStatus::LINK_COMMANDING
        });
        if !scheduling_shown && last.is_some() {
            scheduling_shown = true;
            for (r, pid) in [
                ("supervisor", sup_pid),
                ("servo", servo_pid),
                ("echo child", echo_pid),
                ("admittance", adm_pid),
            ] {
                eprintln!("fri_answer: {r:<10} pid {pid}: {}", scheduling_of(pid));
            }
        }
        if at_start.is_none() {
            if tracking {
                let since = *tracking_since.get_or_insert_with(Instant::now);
                // a second of commanding before the first sample
                if since.elapsed() >= Duration::from_secs(1) {
                    at_start = last;
                    shared.measure.store(true, Ordering::Relaxed);
                    eprintln!(
                        "fri_answer: the servo commands (after {:.1} s); measuring {} exchanges \
                         per condition in blocks of {} cycles ...",
                        started.elapsed().as_secs_f64(),
                        args.cycles,
                        args.block
                    );
                }
            } else {
                tracking_since = None;
                if started.elapsed() > args.track_timeout {
                    let m = format!(
                        "the servo did not command within {:.0} s: {}",
                        args.track_timeout.as_secs_f64(),
                        describe(last.as_ref(), last_cell.as_ref())
                    );
                    return Err(fail(&mut kids, &shared, m));
                }
            }
            continue;
        }
        if last_progress.elapsed() >= Duration::from_secs(5) {
            last_progress = Instant::now();
            let f = shared.fri.load(Ordering::Relaxed);
            eprintln!(
                "fri_answer: servo {} / {}, echo {} / {}; FRI state {} quality {}; {}",
                shared.servo_n.load(Ordering::Relaxed),
                args.cycles,
                shared.echo_n.load(Ordering::Relaxed),
                args.cycles,
                f >> 8,
                f & 0xff,
                describe(last.as_ref(), last_cell.as_ref())
            );
        }
        if shared.done.load(Ordering::Relaxed) {
            break;
        }
    }
    // the servo's own figures at the end of the measurement: a fresh status
    let end_wait = Instant::now();
    let mut at_end = None;
    while at_end.is_none() && end_wait.elapsed() < Duration::from_millis(500) {
        std::thread::sleep(Duration::from_millis(5));
        let _ = statuses.for_each(|s| at_end = Some(*s));
    }
    let at_end = at_end.or(last);
    let servo_sched = scheduling_of(servo_pid);
    let echo_sched = scheduling_of(echo_pid);
    // the servo and the admittance stop while the cabinet still serves them, then the cabinet
    kids.stop("admittance");
    kids.stop("servo");
    shared.stop.store(true, Ordering::Relaxed);
    let measured = cabinet
        .join()
        .map_err(|_| Failure::Runtime("the cabinet thread failed".into()))?
        .map_err(Failure::Runtime)?;
    kids.stop_all();
    report(
        args,
        measured,
        at_start,
        at_end,
        holds_seen,
        &servo_sched,
        &echo_sched,
    );
    Ok(())
}

fn report(
    args: &BenchArgs,
    mut m: Measured,
    at_start: Option<ServoStatus>,
    at_end: Option<ServoStatus>,
    holds_seen: [u64; 16],
    servo_sched: &str,
    echo_sched: &str,
) {
    for s in [&mut m.servo, &mut m.echo, &mut m.servo_in_echo] {
        s.sort();
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "fri_answer: {} exchanges per condition, alternating blocks of {} cycles; load average {}",
        args.cycles,
        args.block,
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("  servo      : {servo_sched}");
    println!("  echo child : {echo_sched}");
    println!("  cabinet    : {}", m.applied);
    println!(
        "latency (us), sent -> answer received         samples >limit       p50       p99     \
         p99.9       max"
    );
    println!("{}", row("servo's answer (FRI, 916 B -> 376 B)", &m.servo));
    println!("{}", row("bare UDP echo (916 B -> 376 B)", &m.echo));
    println!(
        "{}",
        row("servo's answer right after the echo", &m.servo_in_echo)
    );
    let pick = |s: &Samples| {
        [
            s.percentile(0.5),
            s.percentile(0.99),
            s.percentile(0.999),
            s.max(),
        ]
    };
    let (a, b) = (pick(&m.servo), pick(&m.echo));
    println!(
        "{:<44} {:>7} {:>6} {} {} {} {}",
        "ratio servo / echo",
        "",
        "",
        ratio(a[0], b[0]),
        ratio(a[1], b[1]),
        ratio(a[2], b[2]),
        ratio(a[3], b[3])
    );
    let c = pick(&m.servo_in_echo);
    println!(
        "{:<44} {:>7} {:>6} {} {} {} {}",
        "ratio servo right after the echo / echo",
        "",
        "",
        ratio(c[0], b[0]),
        ratio(c[1], b[1]),
        ratio(c[2], b[2]),
        ratio(c[3], b[3])
    );
    let goal = match (a[0], b[0]) {
        (Some(x), Some(y)) if y > 0 => {
            if x as f64 <= 1.5 * y as f64 {
                "met"
            } else {
                "NOT met"
            }
        }
        _ => "not measured",
    };
    println!("goal: the servo's p50 within 1.5x of the echo's: {goal}");
    println!(
        "waits (\">limit\": no answer within): servo {:.0} us, right after the echo {:.0} us, \
         echo {:.0} us",
        m.servo.limit_ns as f64 * 1e-3,
        m.servo_in_echo.limit_ns as f64 * 1e-3,
        m.echo.limit_ns as f64 * 1e-3
    );
    if let Some(s) = at_end {
        let answered = at_start.map_or(s.answered, |a| s.answered.saturating_sub(a.answered));
        println!(
            "the servo's own receive-to-answer (servo/status, since it started, {} answers): p50 \
             {:.1} us, p99 {:.1} us, max {:.1} us",
            s.answered,
            s.answer_p50_ns as f64 * 1e-3,
            s.answer_p99_ns as f64 * 1e-3,
            s.answer_max_ns as f64 * 1e-3
        );
        if let Some(p50) = a[0] {
            println!(
                "the wire's share at the median (answer p50 - the servo's own p50): {:.1} us",
                (p50 as f64 - s.answer_p50_ns as f64) * 1e-3
            );
        }
        let d =
            |f: fn(&ServoStatus) -> u64| at_start.map_or(f(&s), |a| f(&s).saturating_sub(f(&a)));
        let held: Vec<String> = holds_seen
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(h, n)| format!("{n} {}", hold_name(h as u32)))
            .collect();
        println!(
            "servo during the measurement: {answered} answered, {} drops to MON, {} re-arms, {} \
             missing, {} late, {} refused; status messages not tracking: {}",
            d(|s| s.drops),
            d(|s| s.rearms),
            d(|s| s.missing),
            d(|s| s.late),
            d(|s| s.refused),
            if held.is_empty() {
                "none".to_string()
            } else {
                held.join(", ")
            }
        );
    }
    let e = m.echo_own.percentiles();
    println!(
        "the echo child's own receive-to-send (its recv returned -> its send returned, {} \
         exchanges): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        m.echo_own.count(),
        e.p50_ns as f64 * 1e-3,
        e.p99_ns as f64 * 1e-3,
        m.echo_own.max_ns() as f64 * 1e-3
    );
    if let Some(p50) = b[0] {
        println!(
            "the echo's wire share at the median (echo p50 - the echo child's own p50): {:.1} us",
            (p50 as f64 - e.p50_ns as f64) * 1e-3
        );
    }
    let lines: Vec<String> = [m.servo_split.line("servo"), m.echo_split.line("echo")]
        .into_iter()
        .flatten()
        .collect();
    if lines.len() == 2 {
        println!(
            "in three (us, p50 / p99): samples   out (sent -> peer's recv returned)   peer's \
             work until its send   back (its send began -> received)"
        );
        for l in lines {
            println!("  {l}");
        }
    } else {
        println!(
            "(the servo's answer in three parts needs its probe build: tools/bench/servo_probes.patch)"
        );
    }
    let (s0, s1) = m.stats;
    println!(
        "cabinet during the measurement: {} sent, {} answered in time, {} missed, {} late, {} \
         drops to MON; at the end FRI {:?}, quality {:?}",
        s1.sent - s0.sent,
        s1.timely - s0.timely,
        s1.missed - s0.missed,
        s1.late - s0.late,
        s1.drops - s0.drops,
        m.end_state.0,
        m.end_state.1
    );
    let p = m.lateness.percentiles();
    println!(
        "cabinet loop wake lateness (its FRI ticks): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        p.p50_ns as f64 * 1e-3,
        p.p99_ns as f64 * 1e-3,
        m.lateness.max_ns() as f64 * 1e-3
    );
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use super::*;

    fn args(a: &[&str]) -> Result<Mode, String> {
        parse_args(a.iter().map(|s| s.to_string()).collect())
    }

    #[test]
    fn arguments_are_checked() {
        let Ok(Mode::Bench(b)) = args(&[]) else {
            panic!("the defaults")
        };
        assert_eq!((b.cycles, b.block, b.cabinet_priority), (30_000, 500, 85));
        assert!(!b.keep_ports && b.servo_cpu.is_none());
        let Ok(Mode::Bench(b)) = args(&["--cycles", "1000", "--servo-cpu", "1", "--keep-ports"])
        else {
            panic!("valid arguments")
        };
        assert_eq!((b.cycles, b.servo_cpu, b.keep_ports), (1000, Some(1), true));
        for bad in [
            &["--cycles", "10"][..],
            &["--cycles", "many"],
            &["--block", "0"],
            &["--cabinet-priority", "100"],
            &["--servo-cpu", "-1"],
            &["--track-timeout", "0"],
            &["--cycles"],
            &["--what"],
            &["echo"],
            &["echo", "--peer", "nowhere"],
        ] {
            assert!(args(bad).is_err(), "{bad:?} accepted");
        }
        let Ok(Mode::Echo(e)) = args(&["echo", "--peer", "127.0.0.1:9", "--priority", "80"]) else {
            panic!("the echo child's arguments")
        };
        assert_eq!((e.peer.port(), e.priority), (9, Some(80)));
    }

    #[test]
    fn percentiles_rank_the_unanswered_last() {
        let mut s = Samples::with_capacity(100, 900_000);
        for v in 1..=98u64 {
            s.push(Some(v * 1000));
        }
        s.push(None);
        s.push(None);
        s.sort();
        assert_eq!(s.len(), 100);
        assert_eq!(s.percentile(0.5), Some(50_000));
        assert_eq!(s.percentile(0.98), Some(98_000));
        // the 99th percentile falls among the two that never came
        assert_eq!(s.percentile(0.99), None);
        assert_eq!(s.max(), None);
        let mut all = Samples::with_capacity(4, 1);
        for v in [4, 1, 3, 2] {
            all.push(Some(v));
        }
        all.sort();
        assert_eq!((all.percentile(0.5), all.max()), (Some(2), Some(4)));
    }

    #[test]
    fn an_exchange_splits_in_three_when_its_marks_are_in_order() {
        let mut s = Split::default();
        s.record(1000, 100, 1030, 1060);
        assert_eq!(
            (s.out.max_ns(), s.work.max_ns(), s.back.max_ns()),
            (30, 30, 40)
        );
        // marks outside the exchange (another clock, the daemon's zeros) are left out
        s.record(1000, 100, 0, 0);
        s.record(1000, 100, 1090, 1200);
        assert_eq!(s.out.count(), 1);
    }

    #[test]
    fn the_probe_marks_come_from_the_answers_krl_integers() {
        let mut c = fri::CommandDatagram::default();
        let (rx, tx) = (0x0000_0012_3456_789a_u64, 0x0000_0012_3456_9999_u64);
        c.krl.ints[12] = rx as u32 as i32;
        c.krl.ints[13] = (rx >> 32) as u32 as i32;
        c.krl.ints[14] = tx as u32 as i32;
        c.krl.ints[15] = (tx >> 32) as u32 as i32;
        let mut buf = [0u8; COMMAND_SIZE];
        c.encode(&mut buf).unwrap();
        assert_eq!(probe_marks(&buf), (rx, tx));
        // where the probe build writes them: bytes 120..136
        assert_eq!(&buf[120..128], &rx.to_le_bytes());
        assert_eq!(&buf[128..136], &tx.to_le_bytes());
        assert_eq!(probe_marks(&buf[..10]), (0, 0));
    }
}
