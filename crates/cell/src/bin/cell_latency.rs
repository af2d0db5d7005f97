//! `cell_latency`: the cell's latencies in real time, measured on the running cell against the
//! simulator, beside a UDP loopback socket pair carrying a message of the same size in the same
//! run.
//!
//! - the pipeline: from an F/T sample published by the simulator to the first servo command
//!   that followed a reference computed from it (`CompliantReference::wrench_sequence`,
//!   `JointCommand::reference_stamp_ns`), in microseconds and in servo cycles (the commands
//!   the servo sent after the sample up to and including that one: 1 is the next command);
//!   measured on two cells one after the other in the same run, one with each
//!   `admittance.trigger` (`"timer"` first, then `"sensor"`; `--rounds N` alternates them N
//!   times), printed side by side, with each cell's figures (the timer's depend on the phase
//!   its loop started at against the servo's); and beside it every F/T sample to the first
//!   command whose reference had taken it in (the samples an admittance cycle did not run on
//!   included: they wait for the next);
//! - one hop of `ft/raw`, `reference` and `robot/command`: from the publisher's stamp to this
//!   client's receipt (the client yields between polls, so this is an upper bound);
//! - UDP loopback: a 296-byte datagram a millisecond between two threads of this process,
//!   blocking receive.
//!
//! Usage: `cell_latency [--config config/cell.toml] [--samples 100000] [--rounds 1] [--log
//! FILTER]` (samples of `ft/raw` per trigger, split over the rounds; each trigger's cells run
//! for about that many milliseconds; the log filter as `dqcell --log`, passed on to the cell's
//! processes). The first block of lines (the pipeline, the hops, UDP) is of the cells with the
//! configuration's own trigger; each cell runs from a copy of the configuration with its
//! trigger set (its paths made absolute, its FRI and Net F/T ports free ones) in the temporary
//! folder.
//!
//! Exit status: 0 measured, 1 the cell or the measurement failed, 2 bad input (an unknown
//! argument, a count that is not one, a configuration or log filter that is refused).

use std::collections::{HashMap, VecDeque};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, CompliantReference, FtSample, JointCommand, Process};
use cell::config::{AdmittanceTrigger, CellConfig};
use cell::launcher::Children;

fn percentiles(v: &mut [u64]) -> String {
    if v.is_empty() {
        return "no samples".into();
    }
    v.sort_unstable();
    let at = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize] as f64 * 1e-3;
    format!(
        "{:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
        v.len(),
        at(0.5),
        at(0.99),
        at(0.999),
        v[v.len() - 1] as f64 * 1e-3
    )
}

/// `p50 p99 p99.9 max` of whole numbers (cycles), or `-` when there are none.
fn cycle_percentiles(v: &mut [u64]) -> String {
    if v.is_empty() {
        return format!("{:>8} {:>9} {:>9} {:>9} {:>9}", 0, "-", "-", "-", "-");
    }
    v.sort_unstable();
    let at = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize];
    format!(
        "{:>8} {:>9} {:>9} {:>9} {:>9}",
        v.len(),
        at(0.5),
        at(0.99),
        at(0.999),
        v[v.len() - 1]
    )
}

fn udp_reference(stop: Arc<AtomicBool>) -> std::io::Result<Vec<u64>> {
    let rx = UdpSocket::bind("127.0.0.1:0")?;
    let tx = UdpSocket::bind("127.0.0.1:0")?;
    tx.connect(rx.local_addr()?)?;
    rx.set_read_timeout(Some(Duration::from_millis(100)))?;
    let sender_stop = stop.clone();
    let sender = std::thread::spawn(move || {
        let mut buf = [0u8; 296];
        while !sender_stop.load(Ordering::Relaxed) {
            buf[..8].copy_from_slice(&bus::monotonic_ns().to_le_bytes());
            let _ = tx.send(&buf);
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    let mut out = Vec::new();
    let mut buf = [0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        if let Ok(n) = rx.recv(&mut buf)
            && n >= 8
        {
            let mut t = [0u8; 8];
            t.copy_from_slice(&buf[..8]);
            out.push(bus::monotonic_ns().saturating_sub(u64::from_le_bytes(t)));
        }
    }
    let _ = sender.join();
    Ok(out)
}

fn main() -> std::process::ExitCode {
    let (config_path, samples, log, rounds) = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!(
                "usage: cell_latency [--config FILE] [--samples N] [--rounds N] [--log FILTER]"
            );
            return std::process::ExitCode::from(2);
        }
    };
    let config = match CellConfig::load(&config_path) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    if let Err(e) = cell::logging::init(log.as_deref(), config.cell.log.as_deref()) {
        eprintln!("error: {e}");
        return std::process::ExitCode::from(2);
    }
    match run(&config_path, config, samples, log, rounds) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            cell::logging::report_failure(&e);
            std::process::ExitCode::from(1)
        }
    }
}

/// `(--config, --samples, --log, --rounds)`; an unknown argument, a missing value or a count
/// that is not one is refused.
fn parse_args() -> Result<(String, usize, Option<String>, usize), String> {
    let mut config = "config/cell.toml".to_string();
    let mut samples = 100_000usize;
    let mut log = None;
    let mut rounds = 1usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| format!("{a}: a value is missing"))
        };
        match a.as_str() {
            "--config" => config = value()?,
            "--samples" => {
                let s = value()?;
                samples = s
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| format!("--samples {s}: not a count > 0"))?;
            }
            "--rounds" => {
                let s = value()?;
                rounds = s
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| format!("--rounds {s}: not a count > 0"))?;
            }
            "--log" => log = Some(value()?),
            _ => return Err(format!("{a}: not an argument of cell_latency")),
        }
    }
    Ok((config, samples, log, rounds))
}

/// What one cell showed.
#[derive(Default)]
struct Measured {
    /// F/T sample -> the first command that used it (ns).
    pipeline: Vec<u64>,
    /// ... in servo cycles.
    cycles: Vec<u64>,
    /// Every F/T sample -> the first command whose reference had taken it in (ns), the
    /// samples a cycle did not run on included.
    every: Vec<u64>,
    /// ... in servo cycles.
    every_cycles: Vec<u64>,
    hop_ft: Vec<u64>,
    hop_ref: Vec<u64>,
    hop_cmd: Vec<u64>,
}

impl Measured {
    fn extend(&mut self, m: Measured) {
        self.pipeline.extend(m.pipeline);
        self.cycles.extend(m.cycles);
        self.every.extend(m.every);
        self.every_cycles.extend(m.every_cycles);
        self.hop_ft.extend(m.hop_ft);
        self.hop_ref.extend(m.hop_ref);
        self.hop_cmd.extend(m.hop_cmd);
    }
}

fn trigger_name(t: AdmittanceTrigger) -> &'static str {
    match t {
        AdmittanceTrigger::Sensor => "sensor",
        AdmittanceTrigger::Timer => "timer",
    }
}

/// A copy of the configuration `path` with `admittance.trigger = trigger`, in real time, its
/// relative paths made absolute and its loopback ports free ones, in the temporary folder.
fn config_with(path: &str, trigger: AdmittanceTrigger) -> Result<PathBuf, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut t: toml::Table = text.parse().map_err(|e| format!("{path}: {e}"))?;
    for (table, key) in [("cell", "robot"), ("admittance", "wrench")] {
        if let Some(toml::Value::String(p)) = t.get_mut(table).and_then(|v| v.get_mut(key)) {
            let resolved = CellConfig::resolve(path, p);
            *p = std::fs::canonicalize(&resolved)
                .map_or(resolved, |a| a.to_string_lossy().into_owned());
        }
    }
    let set = |t: &mut toml::Table, table: &str, key: &str, v: toml::Value| {
        if let Some(toml::Value::Table(tab)) = t.get_mut(table) {
            tab.insert(key.to_string(), v);
        }
    };
    set(
        &mut t,
        "admittance",
        "trigger",
        toml::Value::String(trigger_name(trigger).into()),
    );
    set(&mut t, "cell", "lockstep", toml::Value::Boolean(false));
    // the wire protocols' loopback addresses on free ports, so that another cell on this host
    // (a test, a demo) does not meet this one
    let mut keep = Vec::new();
    for (table, key) in [
        ("fri", "local"),
        ("fri", "cabinet"),
        ("netft", "local"),
        ("netft", "sensor"),
    ] {
        if let Some(toml::Value::String(a)) = t.get_mut(table).and_then(|v| v.get_mut(key))
            && let Ok(addr) = a.parse::<std::net::SocketAddr>()
            && let Ok(sock) = UdpSocket::bind((addr.ip(), 0))
            && let Ok(free) = sock.local_addr()
        {
            *a = free.to_string();
            keep.push(sock);
        }
    }
    drop(keep);
    let out = std::env::temp_dir().join(format!(
        "cell_latency-{}-{}.toml",
        std::process::id(),
        trigger_name(trigger)
    ));
    let text = toml::to_string(&t).map_err(|e| e.to_string())?;
    std::fs::write(&out, text).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(out)
}

fn run(
    config_path: &str,
    config: CellConfig,
    samples: usize,
    log: Option<String>,
    rounds: usize,
) -> Result<(), String> {
    bus::iceoryx2::prelude::set_log_level_from_env_or(bus::iceoryx2::prelude::LogLevel::Error);
    let stop = Arc::new(AtomicBool::new(false));
    {
        let s = stop.clone();
        ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| e.to_string())?;
    }
    let udp_stop = Arc::new(AtomicBool::new(false));
    let udp = {
        let s = udp_stop.clone();
        std::thread::spawn(move || udp_reference(s))
    };
    let own = config.admittance.trigger;
    let (mut timer, mut sensor) = (Measured::default(), Measured::default());
    let per_cell = samples.div_ceil(rounds);
    let mut cells = Vec::new();
    let mut result = Ok(());
    'rounds: for round in 0..rounds {
        for trigger in [AdmittanceTrigger::Timer, AdmittanceTrigger::Sensor] {
            if stop.load(Ordering::Relaxed) {
                break 'rounds;
            }
            let path = match config_with(config_path, trigger) {
                Ok(p) => p,
                Err(e) => {
                    result = Err(e);
                    break 'rounds;
                }
            };
            tracing::info!(
                "cell_latency: round {} of {rounds}, admittance.trigger = \"{}\"",
                round + 1,
                trigger_name(trigger)
            );
            let name = format!("latency-{}-{}", std::process::id(), trigger_name(trigger));
            let m = measure(
                &path.to_string_lossy(),
                &name,
                config.cell.simulated,
                per_cell,
                log.as_deref(),
                &stop,
            );
            let _ = std::fs::remove_file(&path);
            if let Ok(m) = &m {
                let (mut us, mut cyc) = (m.pipeline.clone(), m.cycles.clone());
                cells.push(format!(
                    "round {:<2} {:<7}  {}  {}",
                    round + 1,
                    trigger_name(trigger),
                    percentiles(&mut us),
                    cycle_percentiles(&mut cyc)
                ));
            }
            match (m, trigger) {
                (Ok(m), AdmittanceTrigger::Timer) => timer.extend(m),
                (Ok(m), AdmittanceTrigger::Sensor) => sensor.extend(m),
                (Err(e), _) => {
                    result = Err(e);
                    break 'rounds;
                }
            }
        }
    }
    udp_stop.store(true, Ordering::Relaxed);
    let mut udp = udp
        .join()
        .map_err(|_| "the UDP thread failed".to_string())?
        .map_err(|e| e.to_string())?;
    result?;
    let period_us = 1e6 / config.servo.rate_hz;
    let mine = match own {
        AdmittanceTrigger::Timer => &mut timer,
        AdmittanceTrigger::Sensor => &mut sensor,
    };
    println!("latency (us)                      samples       p50       p99     p99.9       max");
    println!(
        "pipeline: F/T sample -> command  {}",
        percentiles(&mut mine.pipeline)
    );
    println!(
        "one hop ft/raw (sim -> client)   {}",
        percentiles(&mut mine.hop_ft)
    );
    println!(
        "one hop reference                {}",
        percentiles(&mut mine.hop_ref)
    );
    println!(
        "one hop robot/command            {}",
        percentiles(&mut mine.hop_cmd)
    );
    println!("UDP loopback, blocking, 296 B    {}", percentiles(&mut udp));
    println!(
        "(the lines above: the cells with the configuration's admittance.trigger = \"{}\")",
        trigger_name(own)
    );
    println!();
    println!(
        "pipeline: F/T sample -> the first command that used it, both triggers in this run \
         ({rounds} round(s) of a timer cell then a sensor cell; servo period {period_us:.0} us)"
    );
    println!("trigger  unit           samples       p50       p99     p99.9       max");
    for (label, m) in [("timer", &mut timer), ("sensor", &mut sensor)] {
        println!("{label:<8} us            {}", percentiles(&mut m.pipeline));
        println!(
            "{label:<8} servo cycles  {}",
            cycle_percentiles(&mut m.cycles)
        );
    }
    println!(
        "every F/T sample -> the first command whose reference had taken it in (the samples no \
         cycle ran on included)"
    );
    for (label, m) in [("timer", &mut timer), ("sensor", &mut sensor)] {
        println!("{label:<8} us            {}", percentiles(&mut m.every));
        println!(
            "{label:<8} servo cycles  {}",
            cycle_percentiles(&mut m.every_cycles)
        );
    }
    println!(
        "each cell: pipeline  samples  p50 p99 p99.9 max (us)  samples  p50 p99 p99.9 max (cycles)"
    );
    for c in &cells {
        println!("{c}");
    }
    Ok(())
}

/// One cell of `config_path` named `name`, started, measured over `samples` F/T samples once
/// it tracks, and stopped.
fn measure(
    config_path: &str,
    name: &str,
    simulated: bool,
    samples: usize,
    log: Option<&str>,
    stop: &AtomicBool,
) -> Result<Measured, String> {
    let mut extra = vec!["--cell".to_string(), name.to_string()];
    if let Some(filter) = log {
        extra.extend(["--log".to_string(), filter.to_string()]);
    }
    let mut children =
        Children::start(config_path, name, simulated, &extra).map_err(|e| e.to_string())?;
    let cell = Cell::open(name, Process::Client).map_err(|e| e.to_string())?;
    let mut ft = cell.subscriber::<FtSample>().map_err(|e| e.to_string())?;
    let mut refs = cell
        .subscriber::<CompliantReference>()
        .map_err(|e| e.to_string())?;
    let mut cmds = cell
        .subscriber::<JointCommand>()
        .map_err(|e| e.to_string())?;
    // wait until the servo follows references
    let t0 = Instant::now();
    let mut tracking = false;
    while !tracking {
        if t0.elapsed() > Duration::from_secs(30) {
            return Err("the cell did not start tracking within 30 s".into());
        }
        if let Some((role, status)) = children.exited().first() {
            return Err(format!("the {role} process ended ({status})"));
        }
        let _ = cmds.for_each(|c| tracking |= c.reference_stamp_ns != 0);
        let _ = ft.for_each(|_| {});
        let _ = refs.for_each(|_| {});
        std::thread::sleep(Duration::from_millis(5));
    }
    tracing::info!("cell_latency: the cell is tracking; measuring {samples} F/T samples ...");
    let mut m = Measured::default();
    let mut ft_stamp: HashMap<u64, u64> = HashMap::new();
    let mut ref_wrench: HashMap<u64, u64> = HashMap::new();
    let mut used: HashMap<u64, ()> = HashMap::new();
    // the newest commands' (stamp, servo cycle), to count the cycles a sample waited
    let mut recent: VecDeque<(u64, u64)> = VecDeque::with_capacity(4096);
    let mut last_report = Instant::now();
    let mut newest_seq = 0u64;
    // the newest sample a command's reference had taken in so far
    let mut taken: Option<u64> = None;
    while m.hop_ft.len() < samples && !stop.load(Ordering::Relaxed) {
        let _ = ft.for_each(|s| {
            m.hop_ft
                .push(bus::monotonic_ns().saturating_sub(s.header.timestamp_ns));
            ft_stamp.insert(s.sensor_sequence, s.header.timestamp_ns);
            newest_seq = newest_seq.max(s.sensor_sequence);
        });
        let _ = refs.for_each(|r| {
            m.hop_ref
                .push(bus::monotonic_ns().saturating_sub(r.header.timestamp_ns));
            ref_wrench.insert(r.header.timestamp_ns, r.wrench_sequence);
        });
        let _ = cmds.for_each(|c| {
            m.hop_cmd
                .push(bus::monotonic_ns().saturating_sub(c.header.timestamp_ns));
            if recent.len() == recent.capacity() {
                recent.pop_front();
            }
            recent.push_back((c.header.timestamp_ns, c.header.sequence));
            let stamp = c.reference_stamp_ns;
            // every sample this command is the first to follow
            if let Some(&w) = ref_wrench.get(&stamp) {
                let from = taken.map_or(w, |t| t.saturating_add(1));
                if taken.is_none_or(|t| w > t) {
                    for seq in from.max(w.saturating_sub(64))..=w {
                        if let Some(t) = ft_stamp.get(&seq) {
                            m.every.push(c.header.timestamp_ns.saturating_sub(*t));
                            if let Some(&(_, before)) =
                                recent.iter().rev().find(|(ts, _)| *ts <= *t)
                            {
                                m.every_cycles
                                    .push(c.header.sequence.saturating_sub(before));
                            }
                        }
                    }
                    taken = Some(w);
                }
            }
            if stamp != 0
                && used.insert(stamp, ()).is_none()
                && let Some(seq) = ref_wrench.get(&stamp)
                && let Some(t) = ft_stamp.get(seq)
            {
                m.pipeline.push(c.header.timestamp_ns.saturating_sub(*t));
                // the cycles: from the last command sent before the sample to this one
                if let Some(&(_, before)) = recent.iter().rev().find(|(ts, _)| *ts <= *t) {
                    m.cycles.push(c.header.sequence.saturating_sub(before));
                }
            }
        });
        if ft_stamp.len() > 20_000 {
            ft_stamp.retain(|k, _| *k + 10_000 > newest_seq);
        }
        if used.len() > 20_000 {
            used.clear();
            ref_wrench.clear();
        }
        if last_report.elapsed() > Duration::from_secs(10) {
            last_report = Instant::now();
            tracing::info!("cell_latency: {} of {samples}", m.hop_ft.len());
        }
        if let Some((role, status)) = children.exited().first() {
            return Err(format!("the {role} process ended ({status})"));
        }
        std::thread::yield_now();
    }
    children.stop();
    Ok(m)
}
