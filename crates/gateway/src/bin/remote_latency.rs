//! `remote_latency`: the latency of the cell's `state` topic through the gateway (bus ->
//! `dqcell gateway` -> Zenoh TCP -> this client) beside the local one (bus -> this client), in
//! one process and one run (docs/performance.md, "The gateway beside the cell").
//!
//! One process takes both paths at once: local iceoryx2 subscribers of `state` (one thread per
//! `--local-poll-us` value, each polling the bus at that interval, as `cellctl` does every
//! [`bus::CLIENT_POLL_MS`] ms) and a Zenoh subscriber of `dqcell/<cell>/state` connected to
//! `--remote` (a callback on Zenoh's receiving thread). A sample's latency is its receive time
//! (`CLOCK_MONOTONIC`, [`bus::monotonic_ns`]) minus its header's timestamp, the same clock on
//! the same host. It prints, per path, p50 / p99 / p99.9 / max in microseconds, and, per sample
//! received both ways, the remote latency minus the fastest local poller's (what the gateway's
//! poll and Zenoh add to a sample).
//!
//! With `--forward-reference`, the fastest local poller also puts every sample it reads on a
//! Zenoh session of this process (a peer listening on a free loopback port; another session of
//! this process, a client, subscribes to it over TCP): the same Zenoh TCP hop without the
//! gateway's 4 ms poll, measured in the same run.
//!
//! Usage: `remote_latency --cell NAME [--remote tcp/127.0.0.1:7447] [--seconds 20]
//! [--local-poll-us 4000,200] [--forward-reference] [--json FILE]`
//!
//! Exit status: 0 measured, 1 the cell, the bus or Zenoh failed or nothing was received, 2 bad
//! arguments.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use bus::{Cell, Process, RobotState, Topic, Wire as _};
use zenoh::Wait as _;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

/// One received sample: its sequence, its header's timestamp and its receive time (ns).
#[derive(Clone, Copy)]
struct Seen {
    sequence: u64,
    stamp_ns: u64,
    received_ns: u64,
}

impl Seen {
    fn latency_ns(&self) -> u64 {
        self.received_ns.saturating_sub(self.stamp_ns)
    }
}

type Log = Arc<Mutex<Vec<Seen>>>;

struct Args {
    cell: String,
    remote: String,
    seconds: f64,
    polls_us: Vec<u64>,
    forward: bool,
    json: Option<PathBuf>,
}

const USAGE: &str = "usage: remote_latency --cell NAME [--remote tcp/127.0.0.1:7447] \
                     [--seconds 20] [--local-poll-us 4000,200] [--forward-reference] \
                     [--json FILE]";

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        cell: String::new(),
        remote: "tcp/127.0.0.1:7447".into(),
        seconds: 20.0,
        polls_us: vec![bus::CLIENT_POLL_MS * 1000, 200],
        forward: false,
        json: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value\n{USAGE}"));
        match flag.as_str() {
            "--cell" => a.cell = value()?,
            "--remote" => a.remote = value()?,
            "--seconds" => {
                let v = value()?;
                a.seconds = v
                    .parse::<f64>()
                    .ok()
                    .filter(|s| s.is_finite() && *s > 0.0 && *s <= 86_400.0)
                    .ok_or(format!(
                        "--seconds \"{v}\": not a number of seconds in (0, 86400]"
                    ))?;
            }
            "--local-poll-us" => {
                let v = value()?;
                let polls: Result<Vec<u64>, _> =
                    v.split(',').map(|p| p.trim().parse::<u64>()).collect();
                a.polls_us = polls
                    .ok()
                    .filter(|p| !p.is_empty() && p.iter().all(|&x| (1..=1_000_000).contains(&x)))
                    .ok_or(format!(
                        "--local-poll-us \"{v}\": not a comma-separated list of intervals in \
                         microseconds, 1 to 1000000"
                    ))?;
            }
            "--forward-reference" => a.forward = true,
            "--json" => a.json = Some(PathBuf::from(value()?)),
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument \"{other}\"\n{USAGE}")),
        }
    }
    if a.cell.is_empty() {
        return Err(format!("--cell NAME is required\n{USAGE}"));
    }
    if !remote::is_endpoint(&a.remote) {
        return Err(format!(
            "--remote \"{}\": not an endpoint such as tcp/127.0.0.1:7447",
            a.remote
        ));
    }
    Ok(a)
}

/// `(count, p50, p99, p99.9, max)` in microseconds, nearest rank; `None` when empty.
fn percentiles(mut v: Vec<u64>) -> Option<(usize, f64, f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let n = v.len();
    let at = |p: f64| v[((n as f64 - 1.0) * p).round() as usize] as f64 * 1e-3;
    Some((n, at(0.5), at(0.99), at(0.999), v[n - 1] as f64 * 1e-3))
}

fn lock(log: &Log) -> std::sync::MutexGuard<'_, Vec<Seen>> {
    log.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A Zenoh subscriber logging every `state` sample of `key` it receives.
fn zenoh_logger(
    session: &zenoh::Session,
    key: &str,
    log: &Log,
) -> Result<zenoh::pubsub::Subscriber<()>, String> {
    let log = log.clone();
    session
        .declare_subscriber(key.to_owned())
        .callback(move |s: Sample| {
            let received_ns = bus::monotonic_ns();
            let payload = s.payload().to_bytes();
            let attachment = s.attachment().map(|a| a.to_bytes().into_owned());
            if let Ok(m) = remote::decode::<RobotState>(&payload, attachment.as_deref()) {
                let h = m.header();
                lock(&log).push(Seen {
                    sequence: h.sequence,
                    stamp_ns: h.timestamp_ns,
                    received_ns,
                });
            }
        })
        .wait()
        .map_err(|e| format!("cannot subscribe to {key} on Zenoh: {e}"))
}

/// The forward reference's two sessions: a peer listening on a free loopback port, and a
/// client connected to it.
fn forward_sessions() -> Result<(zenoh::Session, zenoh::Session), String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("no free loopback port: {e}"))?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut peer = zenoh::Config::default();
    peer.insert_json5("mode", "\"peer\"")
        .and_then(|()| peer.insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]")))
        .and_then(|()| peer.insert_json5("scouting/multicast/enabled", "false"))
        .map_err(|e| format!("forward reference: {e}"))?;
    let peer = remote::open(peer).map_err(|e| format!("forward reference: {e}"))?;
    let client = remote::client_config(&endpoint)
        .and_then(remote::open)
        .map_err(|e| format!("forward reference: {e}"))?;
    Ok((peer, client))
}

fn run(a: &Args) -> Result<String, String> {
    let stop = Arc::new(AtomicBool::new(false));
    let remote_log: Log = Arc::default();
    let forward_log: Log = Arc::default();
    let key = remote::topic_key(&a.cell, RobotState::NAME);
    let session = remote::client_config(&a.remote)
        .and_then(remote::open)
        .map_err(|e| e.to_string())?;
    let _remote_sub = zenoh_logger(&session, &key, &remote_log)?;
    let forward = if a.forward {
        let (peer, client) = forward_sessions()?;
        let fkey = format!("dqcell-bench/{}/state", a.cell);
        let sub = zenoh_logger(&client, &fkey, &forward_log)?;
        // the forwarder's publisher is made on the poller's thread (below) from `peer`
        Some((peer, client, sub, fkey))
    } else {
        None
    };
    let fastest = a.polls_us.iter().copied().min().unwrap_or(200);
    let mut threads = Vec::new();
    let mut local_logs: Vec<(u64, Log)> = Vec::new();
    for &poll_us in &a.polls_us {
        let log: Log = Arc::default();
        local_logs.push((poll_us, log.clone()));
        let stop = stop.clone();
        let cell_name = a.cell.clone();
        let publisher = match &forward {
            Some((peer, _, _, fkey)) if poll_us == fastest => Some(
                peer.declare_publisher(fkey.clone())
                    .congestion_control(CongestionControl::Drop)
                    .express(true)
                    .wait()
                    .map_err(|e| format!("forward reference publisher: {e}"))?,
            ),
            _ => None,
        };
        threads.push(std::thread::spawn(move || -> Result<(), String> {
            let cell = Cell::open(&cell_name, Process::Client).map_err(|e| e.to_string())?;
            let mut sub = cell.subscriber::<RobotState>().map_err(|e| e.to_string())?;
            let mut pending = Vec::with_capacity(bus::CLIENT_BUFFER);
            while !stop.load(Ordering::Relaxed) {
                pending.clear();
                sub.for_each(|m| pending.push(*m))
                    .map_err(|e| e.to_string())?;
                let received_ns = bus::monotonic_ns();
                let mut got = lock(&log);
                for m in &pending {
                    let h = m.header();
                    got.push(Seen {
                        sequence: h.sequence,
                        stamp_ns: h.timestamp_ns,
                        received_ns,
                    });
                }
                drop(got);
                if let Some(p) = &publisher {
                    for m in &pending {
                        let attachment = remote::Attachment::of(m).to_bytes().to_vec();
                        // a failed put loses the sample, as the gateway's does
                        let _ = p.put(m.to_bytes()).attachment(attachment).wait();
                    }
                }
                std::thread::sleep(Duration::from_micros(poll_us));
            }
            Ok(())
        }));
    }
    let until = Instant::now() + Duration::from_secs_f64(a.seconds);
    while Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::Relaxed);
    for t in threads {
        match t.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(format!("a local subscriber failed: {e}")),
            Err(_) => return Err("a local subscriber's thread panicked".into()),
        }
    }
    drop(forward);
    let remote_seen = lock(&remote_log).clone();
    if remote_seen.is_empty() {
        return Err(format!(
            "nothing received on {key} from {} in {} s: is the gateway of cell \"{}\" running \
             there?",
            a.remote, a.seconds, a.cell
        ));
    }
    let mut rows: Vec<(String, Vec<u64>)> = Vec::new();
    rows.push((
        format!("remote via the gateway ({})", a.remote),
        remote_seen.iter().map(Seen::latency_ns).collect(),
    ));
    let forward_seen = lock(&forward_log).clone();
    if a.forward {
        rows.push((
            format!("forward reference (a {fastest} us poll -> Zenoh TCP loopback)"),
            forward_seen.iter().map(Seen::latency_ns).collect(),
        ));
    }
    for (poll_us, log) in &local_logs {
        rows.push((
            format!("local, polling every {poll_us} us"),
            lock(log).iter().map(Seen::latency_ns).collect(),
        ));
    }
    // per sample seen both ways: remote minus the fastest local poller
    let fast: HashMap<u64, u64> = local_logs
        .iter()
        .find(|(p, _)| *p == fastest)
        .map(|(_, l)| {
            lock(l)
                .iter()
                .map(|s| (s.sequence, s.latency_ns()))
                .collect()
        })
        .unwrap_or_default();
    rows.push((
        format!("remote minus local ({fastest} us poll), same sample"),
        remote_seen
            .iter()
            .filter_map(|s| {
                fast.get(&s.sequence)
                    .map(|l| s.latency_ns().saturating_sub(*l))
            })
            .collect(),
    ));
    let span_s = match (remote_seen.first(), remote_seen.last()) {
        (Some(f), Some(l)) if l.received_ns > f.received_ns => {
            (l.received_ns - f.received_ns) as f64 * 1e-9
        }
        _ => a.seconds,
    };
    let mut text = format!(
        "state of cell \"{}\" for {} s: {} remote samples ({:.1} Hz); microseconds\n{:<60} \
         {:>8} {:>9} {:>9} {:>9} {:>9}\n",
        a.cell,
        a.seconds,
        remote_seen.len(),
        remote_seen.len() as f64 / span_s,
        "path",
        "samples",
        "p50",
        "p99",
        "p99.9",
        "max"
    );
    let mut json = Vec::new();
    for (label, v) in rows {
        match percentiles(v) {
            Some((n, p50, p99, p999, max)) => {
                text +=
                    &format!("{label:<60} {n:>8} {p50:>9.1} {p99:>9.1} {p999:>9.1} {max:>9.1}\n");
                json.push(
                    serde_json::json!({"path": label, "samples": n, "p50_us": p50,
                    "p99_us": p99, "p999_us": p999, "max_us": max}),
                );
            }
            None => text += &format!("{label:<60} no samples\n"),
        }
    }
    if let Some(path) = &a.json {
        let doc = serde_json::json!({"cell": a.cell, "remote": a.remote, "seconds": a.seconds,
            "remote_rate_hz": remote_seen.len() as f64 / span_s, "rows": json});
        std::fs::write(path, doc.to_string())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(text)
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("remote_latency: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("remote_latency: {e}");
            ExitCode::from(1)
        }
    }
}
