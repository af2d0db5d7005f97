//! `cellctl record`, `plot` and `bridge` against the cell's four real processes (`dqcell servo
//! | admittance | supervisor | sim`) in lockstep with the simulator:
//! - `record --for 2s` writes an MCAP file the Rust `mcap` reader reads back: every channel
//!   with its JSON Schema, per topic as many messages as the header's sequence numbers say
//!   less the losses the recorder counted, messages that parse as JSON with the fields;
//! - `plot` on it writes PNGs (signature, size, 1000 x 600), and refuses a file that is not
//!   MCAP or lacks the topics a series needs;
//! - `bridge` serves the Foxglove WebSocket protocol (`foxglove.sdk.v1`): a client reads the
//!   server info and the advertisements, subscribes to `/tf` and `/state` as Foxglove does, and
//!   the poses it decodes are those of the cell's state topic at the same timestamp;
//! - issue 19: every recorded message and every JSON message of the bridge validates against
//!   its channel's JSON Schema (the `jsonschema` crate), log and publish times are UTC, the
//!   payload's monotonic stamp plus the offset the file's metadata (or the server info) gives,
//!   a client that subscribes to `/log` gets the current status, and `--rate` 50, 100 and 200
//!   are delivered within 2 % while the topic publishes faster.
//!
//! `cargo test -p e2e` does not build the binaries: `cargo build -p cell --bin dqcell` and
//! `cargo build -p cellctl` first (same profile and target folder).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, Process, RobotState};
use dq::UnitDualQuat;
use foxglove::Decode as _;
use serde_json::Value;

/// `target/<profile>/<name>`, beside this test's own executable (`target/<profile>/deps/`).
fn binary(name: &str) -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let exe = me.parent().unwrap().parent().unwrap().join(name);
    assert!(
        exe.is_file(),
        "{} is not built: `cargo build -p cell --bin dqcell` and `cargo build -p cellctl` (with \
         the same CARGO_TARGET_DIR and profile)",
        exe.display()
    );
    exe
}

fn cellctl(args: &[&str]) -> Output {
    Command::new(binary("cellctl"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shipped configuration under the cell name `name`, in lockstep over shared memory, with
/// absolute paths.
fn config(name: &str) -> PathBuf {
    let cfg = repo().join("config");
    let text = std::fs::read_to_string(cfg.join("cell.toml"))
        .unwrap()
        .replace("name = \"lwr\"", &format!("name = \"{name}\""))
        .replace("lockstep = false", "lockstep = true")
        // a loaded test machine may stall a lockstep cycle: topics stale after 0.5 s here
        .replace("[supervisor]\n", "[supervisor]\ntopic_deadline_s = 0.5\n")
        // lockstep steps the simulator through the bus (no-ops where the file says so already)
        .replace("link = \"fri\"", "link = \"shm\"")
        .replace("sensor = \"netft\"", "sensor = \"shm\"")
        .replace(
            "robot = \"robots/",
            &format!("robot = \"{}/", cfg.join("robots").display()),
        )
        .replace(
            "wrench = \"wrench/",
            &format!("wrench = \"{}/", cfg.join("wrench").display()),
        );
    let dir = temp_dir(name);
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dqcell-e2e-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Stops a child with SIGINT (as Ctrl-C), then kills it if it has not ended in 3 s.
fn interrupt(c: &mut Child) {
    if let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32) {
        let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
    }
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until && matches!(c.try_wait(), Ok(None)) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = c.kill();
    let _ = c.wait();
}

struct Processes(Vec<Child>, String);

impl Processes {
    fn start(config: &Path, name: &str) -> Processes {
        let exe = binary("dqcell");
        let _ = Cell::remove_stale(name);
        let mut v = Vec::new();
        for role in ["supervisor", "sim", "servo", "admittance"] {
            v.push(
                Command::new(&exe)
                    .args([role, "--config"])
                    .arg(config)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .unwrap(),
            );
        }
        Processes(v, name.to_string())
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for c in &mut self.0 {
            interrupt(c);
        }
        let _ = Cell::remove_stale(&self.1);
    }
}

fn wait_running(name: &str) {
    let cell = Cell::open(name, Process::Client).unwrap();
    let mut status = cell.subscriber::<CellStatus>().unwrap();
    let mut state = cell.subscriber::<RobotState>().unwrap();
    let t = Instant::now();
    let (mut running, mut tracking) = (false, false);
    while !(running && tracking) {
        if let Some(s) = status.latest().unwrap() {
            running = s.state == CellStatus::RUNNING;
        }
        if let Some(s) = state.latest().unwrap() {
            tracking = s.mode == RobotState::TRACKING;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "cell {name} not running and tracking after 60 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// UTC now, ns since 1970.
fn utc_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

fn unique(tag: &str) -> String {
    format!("e2e-{tag}-{}", std::process::id())
}

/// The pose of a message's `[f64; 8]`; a test fails on one the cell published that is none.
fn pose(v: &[f64; 8]) -> UnitDualQuat {
    UnitDualQuat::try_from_array(v)
        .unwrap_or_else(|e| panic!("not a pose off the bus ({e}): {v:?}"))
}

/// A PNG's width and height, after checking its signature and that the first chunk is IHDR.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "not a PNG: {:?}",
        &bytes[..8.min(bytes.len())]
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

/// Per publisher (the heartbeat's sender; one stream elsewhere): the sequence numbers.
fn streams(topic: &str, msgs: &[Value]) -> BTreeMap<u64, Vec<u64>> {
    let mut out: BTreeMap<u64, Vec<u64>> = BTreeMap::new();
    for m in msgs {
        let stream = if topic == "heartbeat" {
            m["process"].as_u64().unwrap()
        } else {
            0
        };
        out.entry(stream)
            .or_default()
            .push(m["header"]["sequence"].as_u64().unwrap());
    }
    out
}

/// The topics every cell has had since the bus began (a newer bus may add others).
const CORE_TOPICS: [&str; 11] = [
    "robot/command",
    "robot/measurement",
    "ft/raw",
    "state",
    "wrench",
    "reference",
    "goal",
    "supervisor/command",
    "status",
    "heartbeat",
    "sim/push",
];

#[test]
fn record_then_read_back_and_plot() {
    let name = unique("record");
    // a cell that does not run: one line, exit 3, no file
    let dir = temp_dir(&name);
    let nofile = dir.join("none.mcap");
    let out = cellctl(&[
        "record",
        "-o",
        nofile.to_str().unwrap(),
        "--for",
        "1s",
        "--cell",
        &name,
    ]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    assert_eq!(text(&out.stderr).lines().count(), 1, "{out:?}");
    assert!(
        text(&out.stderr).contains(&format!("\"{name}\"")),
        "{out:?}"
    );
    assert!(!nofile.exists());

    let cfg = config(&name);
    let cell_started_utc = utc_now_ns();
    let _cell = Processes::start(&cfg, &name);
    wait_running(&name);

    let file = dir.join("all.mcap");
    let started = Instant::now();
    let out = cellctl(&[
        "record",
        "-o",
        file.to_str().unwrap(),
        "--for",
        "2s",
        "--progress",
        "1s",
        "--cell",
        &name,
    ]);
    let took = started.elapsed();
    let err = text(&out.stderr);
    eprintln!("{err}");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(took >= Duration::from_secs(2), "{took:?}");
    assert!(err.contains("record: 1.0 s:"), "a progress line: {err}");
    assert!(err.contains("recorded "), "a summary: {err}");
    // every topic recorded: the three cycle-stamped ones are named
    assert!(
        err.contains("; reference, wrench and admittance/energy stamped with the servo cycle"),
        "{err}"
    );

    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section (the file was finished)");
    // every topic its channel, every channel its JSON Schema named after the type
    assert!(summary.channels.len() >= CORE_TOPICS.len());
    let mut by_topic: HashMap<String, u16> = HashMap::new();
    for c in summary.channels.values() {
        let info = bus::TOPICS
            .iter()
            .find(|t| format!("/{}", t.name) == c.topic)
            .unwrap_or_else(|| panic!("channel {} is no topic", c.topic));
        assert_eq!(c.message_encoding, "json");
        let s = c.schema.as_ref().expect("a schema");
        assert_eq!(s.encoding, "jsonschema", "{}", c.topic);
        assert_eq!(s.name, info.type_name);
        let schema: Value = serde_json::from_slice(&s.data).unwrap();
        assert_eq!(schema["type"], "object");
        assert!(schema["properties"]["header"].is_object(), "{}", c.topic);
        assert_eq!(
            c.metadata["service"],
            format!("dqcell/{name}/{}", info.name)
        );
        by_topic.insert(info.name.to_string(), c.id);
    }
    let meta_index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "dqcell.record")
        .expect("the recorder's metadata");
    let meta = mcap::read::metadata(&bytes, meta_index).unwrap().metadata;
    assert_eq!(meta["cell"], name);
    // issue 19: log and publish times in UTC, the payloads' stamps plus one offset per run,
    // which the file's metadata gives
    let clock_index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "dqcell")
        .expect("the clock's metadata");
    let clock = mcap::read::metadata(&bytes, clock_index).unwrap().metadata;
    let offset: u64 = clock["monotonic_to_utc_offset_ns"].parse().unwrap();
    assert!(
        clock["clock_source"].contains("CLOCK_REALTIME"),
        "{clock:?}"
    );
    assert_eq!(meta["realtime_minus_monotonic_ns"], offset.to_string());
    let utc_now = utc_now_ns();
    // every channel's schema, for an independent validator
    let validators: HashMap<u16, jsonschema::Validator> = summary
        .channels
        .values()
        .map(|c| {
            let schema: Value = serde_json::from_slice(&c.schema.as_ref().unwrap().data).unwrap();
            (c.id, jsonschema::validator_for(&schema).unwrap())
        })
        .collect();
    let mut validated = 0;

    // every message: JSON, its header's timestamp (plus the offset) as publish time, and as
    // log time; valid against its channel's schema
    let mut msgs: HashMap<String, Vec<Value>> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(
            v["header"]["timestamp_ns"].as_u64().unwrap() + offset,
            m.publish_time
        );
        assert!(m.log_time >= m.publish_time, "{} {v}", m.channel.topic);
        assert_eq!(
            m.log_time - offset,
            v["header"]["timestamp_ns"].as_u64().unwrap(),
            "{}",
            m.channel.topic
        );
        // not 1970: UTC between the cell's start and now (a topic's history sample may be
        // older than the recording, not than the cell; 1 s for the offset's reading)
        assert!(
            m.log_time + 1_000_000_000 >= cell_started_utc && m.log_time <= utc_now + 1_000_000_000,
            "{}: log time {} not between the cell's start {cell_started_utc} and now {utc_now}",
            m.channel.topic,
            m.log_time
        );
        let errors: Vec<String> = validators[&m.channel.id]
            .iter_errors(&v)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{}: {errors:?} in {v}", m.channel.topic);
        validated += 1;
        assert_eq!(
            u64::from(m.sequence),
            v["header"]["sequence"].as_u64().unwrap() & 0xffff_ffff
        );
        msgs.entry(m.channel.topic[1..].to_string())
            .or_default()
            .push(v);
    }
    eprintln!("{validated} messages valid against their channels' schemas (jsonschema)");
    assert!(validated > 1000, "{validated}");
    for t in CORE_TOPICS {
        assert!(by_topic.contains_key(t), "no channel /{t}");
    }
    let stats = summary.stats.as_ref().unwrap();
    for t in bus::TOPICS.iter().filter(|t| by_topic.contains_key(t.name)) {
        let got = msgs.get(t.name).map_or(&[][..], Vec::as_slice);
        let id = by_topic[t.name];
        assert_eq!(
            stats.channel_message_counts.get(&id).copied().unwrap_or(0),
            got.len() as u64,
            "{}",
            t.name
        );
        let written: u64 = meta[&format!("{}.written", t.name)].parse().unwrap();
        let gaps: u64 = meta[&format!("{}.sequence_gaps", t.name)].parse().unwrap();
        // the reference, the wrench state and the energy account carry the servo cycle they
        // answer as their sequence: their gaps are not losses, and the recorder does not count
        // them as such
        let stamped = ["reference", "wrench", "admittance/energy"].contains(&t.name);
        let lost_text = &meta[&format!("{}.lost", t.name)];
        let lost: u64 = if stamped {
            assert!(lost_text.starts_with("unknown"), "{}: {lost_text}", t.name);
            gaps
        } else {
            lost_text.parse().unwrap()
        };
        assert_eq!(gaps, lost, "{}", t.name);
        let dropped: u64 = meta[&format!("{}.dropped", t.name)].parse().unwrap();
        let out_of_order: u64 = meta[&format!("{}.out_of_order", t.name)].parse().unwrap();
        assert_eq!(written, got.len() as u64, "{}", t.name);
        assert_eq!(dropped, 0, "{}: the writer kept up", t.name);
        assert_eq!(out_of_order, 0, "{}", t.name);
        // the sequence numbers say how many were sent while recording; the ones missing are
        // exactly the ones the recorder counted as lost
        let mut missing = 0;
        for (stream, seq) in streams(t.name, got) {
            assert!(
                seq.windows(2).all(|w| w[1] > w[0]),
                "{} stream {stream}: increasing",
                t.name
            );
            let span = seq.last().unwrap() - seq.first().unwrap() + 1;
            missing += span - seq.len() as u64;
        }
        assert_eq!(missing, lost, "{}", t.name);
        eprintln!(
            "{}: {} messages, {gaps} sequence gaps{}",
            t.name,
            got.len(),
            if stamped {
                " (servo cycles)"
            } else {
                " (lost)"
            }
        );
    }
    // the cell's own topics were all heard, at their rates (the servo runs far above 100 Hz
    // in lockstep, the supervisor at 100 Hz)
    for t in [
        "state",
        "reference",
        "wrench",
        "robot/command",
        "robot/measurement",
        "ft/raw",
    ] {
        assert!(msgs[t].len() > 200, "{t}: {}", msgs[t].len());
    }
    assert!(msgs["status"].len() > 100, "{}", msgs["status"].len());
    assert_eq!(streams("heartbeat", &msgs["heartbeat"]).len(), 4);
    let s = &msgs["state"][0];
    for key in ["header", "n", "mode", "q", "qd", "tau", "pose", "cycle"] {
        assert!(s.get(key).is_some(), "{key} missing in {s}");
    }
    assert_eq!(s["pose"].as_array().unwrap().len(), 8);
    assert_eq!(s["n"], 7);
    let st = &msgs["status"][0];
    assert_eq!(st["text"], "running");

    // plot: one PNG per quantity
    let png = dir.join("all.png");
    let out = cellctl(&["plot", file.to_str().unwrap(), "-o", png.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let printed: Vec<String> = text(&out.stdout).lines().map(String::from).collect();
    let expected = [
        png.clone(),
        dir.join("all-wrench.png"),
        dir.join("all-joints.png"),
    ];
    assert_eq!(
        printed,
        expected
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
    );
    for p in &expected {
        let b = std::fs::read(p).unwrap();
        assert_eq!(png_size(&b), (1000, 600), "{}", p.display());
        // a white page with axes alone compresses to a few kB; curves and labels add more
        assert!(b.len() > 20_000, "{}: {} bytes", p.display(), b.len());
    }
    eprintln!("plots: {}", printed.join(" "));

    // plot refuses what it cannot use, with exit 2 and the reason
    let out = cellctl(&["plot", cfg.to_str().unwrap(), "-o", png.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(text(&out.stderr).contains("not an MCAP file"), "{out:?}");
    let status_only = dir.join("status.mcap");
    let out = cellctl(&[
        "record",
        "-o",
        status_only.to_str().unwrap(),
        "status",
        "--for",
        "300ms",
        "--cell",
        &name,
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    // no cycle-stamped topic recorded: none named
    let line = text(&out.stderr);
    assert!(
        line.contains("(sequence gaps):") && !line.contains("stamped"),
        "{line}"
    );
    let out = cellctl(&[
        "plot",
        status_only.to_str().unwrap(),
        "--series",
        "pose",
        "-o",
        dir.join("none.png").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = text(&out.stderr);
    assert!(
        err.contains("no messages on /state") && err.contains("--series pose"),
        "{err}"
    );
    assert!(!dir.join("none.png").exists());
}

/// The bridge's offset from the messages' monotonic stamps to UTC, from its server info's
/// metadata; checked against this process's own reading of the two clocks.
fn utc_offset_of(info: &Value) -> u64 {
    let offset: u64 = info["metadata"]["monotonic_to_utc_offset_ns"]
        .as_str()
        .unwrap_or_else(|| panic!("no offset in {info}"))
        .parse()
        .unwrap();
    let here = utc_now_ns() - bus::monotonic_ns();
    assert!(
        offset.abs_diff(here) < 50_000_000,
        "offset {offset} against {here} read here"
    );
    offset
}

/// A text frame's JSON, skipping pings; panics on anything else or a timeout.
fn next_json(
    ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
) -> Value {
    let t = Instant::now();
    loop {
        assert!(t.elapsed() < Duration::from_secs(20), "no text frame");
        match ws.read() {
            Ok(tungstenite::Message::Text(s)) => return serde_json::from_str(s.as_str()).unwrap(),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("websocket: {e}"),
        }
    }
}

#[test]
fn a_foxglove_client_of_the_bridge_sees_the_cells_poses() {
    use tungstenite::client::IntoClientRequest;

    let name = unique("bridge");
    let out = cellctl(&["bridge", "--port", "0", "--cell", &name]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");

    let cfg = config(&name);
    let _cell = Processes::start(&cfg, &name);
    wait_running(&name);
    let mut bridge = Command::new(binary("cellctl"))
        .args(["bridge", "--port", "0", "--rate", "200", "--config"])
        .arg(&cfg)
        .args(["--cell", &name])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(bridge.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    eprintln!("{}", line.trim());

    let mut request = url.as_str().into_client_request().unwrap();
    request
        .headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request).unwrap();
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        "foxglove.sdk.v1"
    );
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
    }

    let info = next_json(&mut ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert!(info["name"].as_str().unwrap().contains(&name), "{info}");
    // issue 19: message times are UTC, the states' stamps plus this offset
    let offset = utc_offset_of(&info);
    // the advertisements (one or several messages) until /tf and /state are known
    let mut channels: HashMap<String, Value> = HashMap::new();
    while !(channels.contains_key("/tf") && channels.contains_key("/state")) {
        let m = next_json(&mut ws);
        if m["op"] == "advertise" {
            for c in m["channels"].as_array().unwrap() {
                channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
            }
        }
    }
    for t in [
        "/tf",
        "/state",
        "/reference",
        "/wrench",
        "/joints",
        "/errors",
        "/stats",
        "/log",
    ] {
        assert!(channels.contains_key(t), "{t} not advertised: {channels:?}");
    }
    assert_eq!(channels["/tf"]["schemaName"], "foxglove.FrameTransforms");
    assert_eq!(channels["/tf"]["encoding"], "protobuf");
    assert_eq!(channels["/state"]["encoding"], "json");
    assert_eq!(channels["/state"]["schemaName"], "dqcell::RobotState/v1");
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": channels["/tf"]["id"]},
        {"id": 2, "channelId": channels["/state"]["id"]},
    ]});
    ws.send(tungstenite::Message::Text(subscribe.to_string().into()))
        .unwrap();

    // the cell's states by timestamp, read beside the bridge
    let client = Cell::open(&name, Process::Client).unwrap();
    let mut states = client.subscriber::<RobotState>().unwrap();
    let mut by_time: HashMap<u64, [f64; 8]> = HashMap::new();
    let (mut tf_matched, mut state_matched, mut tf_frames, mut json_msgs) = (0, 0, 0, 0);
    let mut seen_reference = false;
    let t = Instant::now();
    while (tf_matched < 5 || state_matched < 5) && t.elapsed() < Duration::from_secs(60) {
        states
            .for_each(|s| {
                by_time.insert(s.header.timestamp_ns, s.pose);
            })
            .unwrap();
        let frame = match ws.read() {
            Ok(tungstenite::Message::Binary(b)) => b,
            Ok(_) => continue,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => panic!("websocket: {e}"),
        };
        // messageData: opcode 1, u32 subscription id, u64 log time (little-endian), payload
        assert_eq!(frame[0], 1, "opcode");
        let sub = u32::from_le_bytes(frame[1..5].try_into().unwrap());
        let log_time = u64::from_le_bytes(frame[5..13].try_into().unwrap());
        let payload = &frame[13..];
        states
            .for_each(|s| {
                by_time.insert(s.header.timestamp_ns, s.pose);
            })
            .unwrap();
        match sub {
            1 => {
                let tfs = foxglove::messages::FrameTransforms::decode(payload).unwrap();
                let names: Vec<&str> = tfs
                    .transforms
                    .iter()
                    .map(|f| f.child_frame_id.as_str())
                    .collect();
                for n in ["x", "link0", "link7"] {
                    assert!(names.contains(&n), "{n} missing in {names:?}");
                }
                // x_c and x_d once the bridge has seen a reference (a state may come first),
                // and from then on in every message
                let with_reference = names.contains(&"x_c") && names.contains(&"x_d");
                assert!(
                    with_reference || !seen_reference,
                    "x_c or x_d gone from {names:?}"
                );
                seen_reference |= with_reference;
                tf_frames = names.len();
                let x = tfs
                    .transforms
                    .iter()
                    .find(|f| f.child_frame_id == "x")
                    .unwrap();
                assert_eq!(x.parent_frame_id, "world");
                let ts = x.timestamp.unwrap();
                let ns = u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec());
                assert_eq!(ns, log_time, "log time is the state's timestamp");
                let Some(v) = by_time.get(&(ns - offset)) else {
                    continue;
                };
                let want = pose(v);
                let p = x.translation.as_ref().unwrap();
                let q = x.rotation.as_ref().unwrap();
                let wp = want.translation();
                let wr = want.rotation().vec4();
                assert!(
                    (p.x - wp[0]).abs() < 1e-9
                        && (p.y - wp[1]).abs() < 1e-9
                        && (p.z - wp[2]).abs() < 1e-9,
                    "translation {p:?} against the state's {wp:?}"
                );
                assert!(
                    (q.w - wr[0]).abs() < 1e-9
                        && (q.x - wr[1]).abs() < 1e-9
                        && (q.y - wr[2]).abs() < 1e-9
                        && (q.z - wr[3]).abs() < 1e-9,
                    "rotation {q:?} against the state's {wr:?}"
                );
                tf_matched += 1;
            }
            2 => {
                json_msgs += 1;
                let v: Value = serde_json::from_slice(payload).unwrap();
                let ns = v["header"]["timestamp_ns"].as_u64().unwrap();
                assert_eq!(ns + offset, log_time);
                let Some(want) = by_time.get(&ns) else {
                    continue;
                };
                let got: Vec<f64> = v["pose"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(got.len(), 8);
                for (a, b) in got.iter().zip(want) {
                    assert!((a - b).abs() < 1e-12, "{got:?} against {want:?}");
                }
                state_matched += 1;
            }
            other => panic!("subscription {other} was never asked for"),
        }
    }
    eprintln!(
        "bridge: {tf_matched} transforms and {state_matched} states matched the state topic \
         ({json_msgs} /state messages, {tf_frames} frames each)"
    );
    assert!(tf_matched >= 5, "{tf_matched} transforms matched");
    assert!(seen_reference, "no transforms of x_c and x_d");
    assert!(state_matched >= 5, "{state_matched} states matched");
    // x, x_c, x_d and the 8 joint frames K_0 .. K_7 of the LWR4+
    assert_eq!(tf_frames, 11);
    drop(ws);
    interrupt(&mut bridge);
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// A child interrupted (as Ctrl-C) when dropped, also when a test fails.
struct Interrupted(Child);

impl Drop for Interrupted {
    fn drop(&mut self) {
        interrupt(&mut self.0);
    }
}

/// Starts `cellctl bridge --rate <rate>` on a free port; the child and its address.
fn start_bridge(cfg: &Path, name: &str, rate: &str) -> (Interrupted, String) {
    let mut bridge = Command::new(binary("cellctl"))
        .args(["bridge", "--port", "0", "--rate", rate, "--config"])
        .arg(cfg)
        .args(["--cell", name])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(bridge.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    (Interrupted(bridge), url)
}

/// Connects as Foxglove does; the server info and every channel advertised, by topic.
fn connect(url: &str) -> (Ws, Value, HashMap<String, Value>) {
    use tungstenite::client::IntoClientRequest;
    let mut request = url.into_client_request().unwrap();
    request
        .headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).unwrap();
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
    }
    let info = next_json(&mut ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    let mut channels: HashMap<String, Value> = HashMap::new();
    let wanted = [
        "/tf",
        "/state",
        "/reference",
        "/wrench",
        "/joints",
        "/errors",
        "/stats",
        "/log",
    ];
    while !wanted.iter().all(|t| channels.contains_key(*t)) {
        let m = next_json(&mut ws);
        if m["op"] == "advertise" {
            for c in m["channels"].as_array().unwrap() {
                channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
            }
        }
    }
    (ws, info, channels)
}

/// The next binary frame, or none before `until`.
fn next_binary(ws: &mut Ws, until: Instant) -> Option<Vec<u8>> {
    while Instant::now() < until {
        match ws.read() {
            Ok(tungstenite::Message::Binary(b)) => return Some(b.to_vec()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("websocket: {e}"),
        }
    }
    None
}

/// Issue 19 over the bridge: every JSON message valid against its channel's advertised schema
/// (an independent validator), message times in UTC (the payload's stamp plus the offset of
/// the server info), the current status sent to a client as it subscribes to `/log`, and
/// `--rate` 50, 100 and 200 delivered within 2 % on `/state` (which the lockstep cell publishes
/// at kHz) whenever the topic publishes faster: a loaded machine stalls the lockstep cell (and
/// any client) for tens of ms at times, and the bridge does not burst to make up for a stall, so
/// the time the topic itself was silent for a period or more (seen by a subscriber of this test)
/// is taken out of the span.
#[test]
fn a_foxglove_client_gets_valid_messages_at_the_asked_rate_in_utc() {
    let name = unique("rate");
    let cfg = config(&name);
    let _cell = Processes::start(&cfg, &name);
    wait_running(&name);
    let json_topics = [
        "/state",
        "/reference",
        "/wrench",
        "/joints",
        "/errors",
        "/stats",
    ];
    let mut results = Vec::new();
    // a rate whose window the loaded machine spoiled (the lockstep cell stalled, or the bridge
    // was descheduled long enough to lose samples this test's subscriber got) is measured again,
    // up to three times
    let attempts = [50.0f64, 100.0, 200.0]
        .into_iter()
        .flat_map(|r| (0..3).map(move |a| (r, a)));
    let mut done: Vec<f64> = Vec::new();
    for (k, (rate, attempt)) in attempts.enumerate() {
        if done.contains(&rate) {
            continue;
        }
        // the topic as this test sees it, beside the bridge: a thread polling every 0.5 ms
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let watcher = {
            let (stop, name) = (std::sync::Arc::clone(&stop), name.clone());
            std::thread::spawn(move || {
                let cell = Cell::open(&name, Process::Client).unwrap();
                let mut sub = cell.subscriber::<RobotState>().unwrap();
                let mut seen: Vec<u64> = Vec::new();
                while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                    sub.for_each(|s| seen.push(s.header.timestamp_ns)).unwrap();
                    std::thread::sleep(Duration::from_micros(500));
                }
                seen
            })
        };
        let (bridge, url) = start_bridge(&cfg, &name, &format!("{rate}"));
        let (mut ws, info, channels) = connect(&url);
        let offset = utc_offset_of(&info);
        for t in json_topics {
            assert_eq!(channels[t]["encoding"], "json", "{t}");
            assert_eq!(channels[t]["schemaEncoding"], "jsonschema", "{t}");
        }
        let validators: HashMap<u32, (String, jsonschema::Validator)> = json_topics
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let schema: Value =
                    serde_json::from_str(channels[*t]["schema"].as_str().unwrap()).unwrap();
                (
                    i as u32 + 1,
                    (t.to_string(), jsonschema::validator_for(&schema).unwrap()),
                )
            })
            .collect();
        let log_sub = json_topics.len() as u32 + 1;
        let mut subscriptions: Vec<Value> = json_topics
            .iter()
            .enumerate()
            .map(|(i, t)| serde_json::json!({"id": i + 1, "channelId": channels[*t]["id"]}))
            .collect();
        subscriptions.push(serde_json::json!({"id": log_sub, "channelId": channels["/log"]["id"]}));
        let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
        ws.send(tungstenite::Message::Text(subscribe.to_string().into()))
            .unwrap();

        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        // /state: (payload stamp, sequence) of each message, after the first second
        let mut states: Vec<(u64, u64)> = Vec::new();
        let mut logs: Vec<foxglove::messages::Log> = Vec::new();
        let start = Instant::now();
        let settle = start + Duration::from_secs(1);
        let until = start + Duration::from_secs(5);
        while let Some(frame) = next_binary(&mut ws, until) {
            assert_eq!(frame[0], 1, "opcode");
            let sub = u32::from_le_bytes(frame[1..5].try_into().unwrap());
            let log_time = u64::from_le_bytes(frame[5..13].try_into().unwrap());
            let payload = &frame[13..];
            if sub == log_sub {
                let log = foxglove::messages::Log::decode(payload).unwrap();
                let ts = log.timestamp.unwrap();
                assert_eq!(
                    u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
                    log_time
                );
                logs.push(log);
                continue;
            }
            let (topic, validator) = &validators[&sub];
            let v: Value = serde_json::from_slice(payload).unwrap();
            let errors: Vec<String> = validator
                .iter_errors(&v)
                .map(|e| format!("{} at {}", e, e.instance_path()))
                .collect();
            assert!(errors.is_empty(), "{topic}: {errors:?} in {v}");
            *counts.entry(topic.clone()).or_default() += 1;
            // UTC, 2026 and not 1970
            assert!(
                log_time.abs_diff(utc_now_ns()) < 10_000_000_000,
                "{topic}: log time {log_time}"
            );
            let stamp = v["header"]["timestamp_ns"].as_u64();
            if let Some(stamp) = stamp {
                assert_eq!(stamp + offset, log_time, "{topic}");
            }
            if topic == "/state" && Instant::now() >= settle {
                states.push((stamp.unwrap(), v["header"]["sequence"].as_u64().unwrap()));
            }
        }
        // the status of a cell that runs does not change: what came is the current one, sent
        // on subscribing
        assert!(!logs.is_empty(), "no status on /log after subscribing");
        assert!(
            logs[0].message.starts_with("running"),
            "{}",
            logs[0].message
        );
        assert_eq!(logs[0].level, foxglove::messages::log::Level::Info as i32);
        if k == 0 {
            // a second client, connected while the first still is: the status has not changed
            // since the first got it, and the second gets it all the same on subscribing
            let (mut late, _, late_channels) = connect(&url);
            let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": late_channels["/log"]["id"]},
            ]});
            late.send(tungstenite::Message::Text(subscribe.to_string().into()))
                .unwrap();
            let frame = next_binary(&mut late, Instant::now() + Duration::from_secs(5))
                .expect("the late client got no status on subscribing to /log");
            let log = foxglove::messages::Log::decode(&frame[13..]).unwrap();
            assert!(log.message.starts_with("running"), "{}", log.message);
            assert_eq!(log.message, logs[logs.len() - 1].message);
            drop(late);
        }
        for t in ["/state", "/reference", "/wrench", "/joints", "/errors"] {
            assert!(counts.get(t).copied().unwrap_or(0) > 50, "{t}: {counts:?}");
        }
        assert!(
            counts.get("/stats").copied().unwrap_or(0) >= 3,
            "{counts:?}"
        );

        let (t0, s0) = states[0];
        let (t1, s1) = states[states.len() - 1];
        let span = (t1 - t0) as f64 * 1e-9;
        let delivered = (states.len() - 1) as f64 / span;
        let published = (s1 - s0) as f64 / span;
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        let mut topic = watcher.join().unwrap();
        // what a pacer at the rate must send of the topic as this test's own subscriber saw it,
        // by the rule of issue 19 (the next due one period after the previous due time; after a
        // silence of more than a period, anew from the message that ends it, no burst): the
        // rate whenever the topic publishes faster, and nothing during the stalls a loaded
        // machine gives the lockstep cell. A sample this subscriber lost makes a silence that
        // was none, so this owes at most what the bridge, with its own view, owes.
        topic.sort_unstable();
        topic.dedup();
        let period_ns = (1e9 / rate).round() as u64;
        let inside: Vec<u64> = topic
            .iter()
            .copied()
            .filter(|t| (t0..=t1).contains(t))
            .collect();
        let mut due: Option<u64> = None;
        let mut owed = 0usize;
        for &t in &inside {
            if due.is_none_or(|d| t >= d) {
                owed += 1;
                due = Some(match due {
                    Some(d) if t < d + period_ns => d + period_ns,
                    _ => t + period_ns,
                });
            }
        }
        let while_faster = rate * states.len() as f64 / owed as f64;
        eprintln!(
            "--rate {rate}: /state delivered {delivered:.2} Hz over {span:.2} s ({} messages) \
             of a topic at {published:.0} Hz; owed by the rule {owed} ({:.2} Hz over the span): \
             {while_faster:.2} Hz while the topic published faster; {counts:?}",
            states.len(),
            (owed - 1) as f64 / span
        );
        // never above the rate (2 %), in any attempt
        assert!(
            delivered < rate * 1.02,
            "--rate {rate}: {delivered:.2} Hz delivered"
        );
        // and at least 98 % of what the rule owes, in a window where the topic ran
        let measurable = published > 1.5 * rate && owed as f64 > 0.7 * span * rate;
        if measurable && while_faster > rate * 0.98 {
            done.push(rate);
            results.push((k, rate, delivered));
        } else {
            assert!(
                attempt < 2,
                "--rate {rate}, 3 attempts: the last sent {} messages where the rule owes \
                 {owed} (the topic at {published:.0} Hz over {span:.2} s)",
                states.len()
            );
            eprintln!(
                "--rate {rate}: attempt {} spoiled by the load, again",
                attempt + 1
            );
        }
        drop(ws);
        drop(bridge);
    }
    assert_eq!(done, [50.0, 100.0, 200.0]);
    assert_eq!(results.len(), 3);
}
