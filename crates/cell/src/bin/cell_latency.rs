//! `cell_latency`: the cell's latencies in real time, measured on the running cell against the
//! simulator, beside a UDP loopback socket pair carrying a message of the same size in the same
//! run.
//!
//! - the pipeline: from an F/T sample published by the simulator to the first servo command
//!   that followed a reference computed from it (`CompliantReference::wrench_sequence`,
//!   `JointCommand::reference_stamp_ns`);
//! - one hop of `ft/raw`, `reference` and `robot/command`: from the publisher's stamp to this
//!   client's receipt (the client yields between polls, so this is an upper bound);
//! - UDP loopback: a 296-byte datagram a millisecond between two threads of this process,
//!   blocking receive.
//!
//! Usage: `cell_latency [--config config/cell.toml] [--samples 100000] [--log FILTER]`
//! (samples of `ft/raw`; the cell runs for about that many milliseconds; the log filter as
//! `dqcell --log`, passed on to the cell's processes).
//!
//! Exit status: 0 measured, 1 the cell or the measurement failed, 2 bad input (an unknown
//! argument, a count that is not one, a configuration or log filter that is refused).

use std::collections::HashMap;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Cell, CompliantReference, FtSample, JointCommand, Process};
use cell::config::CellConfig;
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
    let (config_path, samples, log) = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!("usage: cell_latency [--config FILE] [--samples N] [--log FILTER]");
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
    match run(&config_path, config, samples, log) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            cell::logging::report_failure(&e);
            std::process::ExitCode::from(1)
        }
    }
}

/// `(--config, --samples, --log)`; an unknown argument, a missing value or a count that is
/// not one is refused.
fn parse_args() -> Result<(String, usize, Option<String>), String> {
    let mut config = "config/cell.toml".to_string();
    let mut samples = 100_000usize;
    let mut log = None;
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
            "--log" => log = Some(value()?),
            _ => return Err(format!("{a}: not an argument of cell_latency")),
        }
    }
    Ok((config, samples, log))
}

fn run(
    config_path: &str,
    mut config: CellConfig,
    samples: usize,
    log: Option<String>,
) -> Result<(), String> {
    bus::iceoryx2::prelude::set_log_level_from_env_or(bus::iceoryx2::prelude::LogLevel::Error);
    config.cell.lockstep = false;
    let name = format!("latency-{}", std::process::id());
    config.cell.name = name.clone();
    let stop = Arc::new(AtomicBool::new(false));
    {
        let s = stop.clone();
        ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| e.to_string())?;
    }
    let mut extra = vec!["--cell".to_string(), name.clone()];
    if let Some(filter) = log {
        extra.extend(["--log".to_string(), filter]);
    }
    let mut children = Children::start(config_path, &name, config.cell.simulated, &extra)
        .map_err(|e| e.to_string())?;
    let cell = Cell::open(&name, Process::Client).map_err(|e| e.to_string())?;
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
        let _ = cmds.for_each(|c| tracking |= c.reference_stamp_ns != 0);
        let _ = ft.for_each(|_| {});
        let _ = refs.for_each(|_| {});
        std::thread::sleep(Duration::from_millis(5));
    }
    tracing::info!("cell_latency: the cell is tracking; measuring {samples} F/T samples ...");
    let udp_stop = Arc::new(AtomicBool::new(false));
    let udp = {
        let s = udp_stop.clone();
        std::thread::spawn(move || udp_reference(s))
    };
    let (mut hop_ft, mut hop_ref, mut hop_cmd, mut pipeline) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut ft_stamp: HashMap<u64, u64> = HashMap::new();
    let mut ref_wrench: HashMap<u64, u64> = HashMap::new();
    let mut used: HashMap<u64, ()> = HashMap::new();
    let mut last_report = Instant::now();
    let mut newest_seq = 0u64;
    while hop_ft.len() < samples && !stop.load(Ordering::Relaxed) {
        let _ = ft.for_each(|s| {
            hop_ft.push(bus::monotonic_ns().saturating_sub(s.header.timestamp_ns));
            ft_stamp.insert(s.sensor_sequence, s.header.timestamp_ns);
            newest_seq = newest_seq.max(s.sensor_sequence);
        });
        let _ = refs.for_each(|r| {
            hop_ref.push(bus::monotonic_ns().saturating_sub(r.header.timestamp_ns));
            ref_wrench.insert(r.header.timestamp_ns, r.wrench_sequence);
        });
        let _ = cmds.for_each(|c| {
            hop_cmd.push(bus::monotonic_ns().saturating_sub(c.header.timestamp_ns));
            let stamp = c.reference_stamp_ns;
            if stamp != 0
                && used.insert(stamp, ()).is_none()
                && let Some(seq) = ref_wrench.get(&stamp)
                && let Some(t) = ft_stamp.get(seq)
            {
                pipeline.push(c.header.timestamp_ns.saturating_sub(*t));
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
            tracing::info!("cell_latency: {} of {samples}", hop_ft.len());
        }
        if let Some((role, status)) = children.exited().first() {
            return Err(format!("the {role} process ended ({status})"));
        }
        std::thread::yield_now();
    }
    udp_stop.store(true, Ordering::Relaxed);
    let mut udp = udp
        .join()
        .map_err(|_| "the UDP thread failed".to_string())?
        .map_err(|e| e.to_string())?;
    children.stop();
    println!("latency (us)                      samples       p50       p99     p99.9       max");
    println!(
        "pipeline: F/T sample -> command  {}",
        percentiles(&mut pipeline)
    );
    println!(
        "one hop ft/raw (sim -> client)   {}",
        percentiles(&mut hop_ft)
    );
    println!(
        "one hop reference                {}",
        percentiles(&mut hop_ref)
    );
    println!(
        "one hop robot/command            {}",
        percentiles(&mut hop_cmd)
    );
    println!("UDP loopback, blocking, 296 B    {}", percentiles(&mut udp));
    Ok(())
}
