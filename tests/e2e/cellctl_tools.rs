//! `cellctl record`, `plot` and `bridge` against the cell's four real processes (`dqcell servo
//! | admittance | supervisor | sim`) in lockstep with the simulator:
//! - `record --for 2s` writes an MCAP file the Rust `mcap` reader reads back: every channel
//!   with its JSON Schema, per topic as many messages as the header's sequence numbers say
//!   less the losses the recorder counted, messages that parse as JSON with the fields;
//! - `plot` on it writes PNGs (signature, size, 1000 x 600), and refuses a file that is not
//!   MCAP or lacks the topics a series needs;
//! - `bridge` serves the Foxglove WebSocket protocol (`foxglove.sdk.v1`): a client reads the
//!   server info and the advertisements, subscribes to `/tf` and `/state` as Foxglove does, and
//!   the poses it decodes are those of the cell's state topic at the same timestamp.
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

    // every message: JSON, its header's timestamp as publish time, received after it was sent
    let mut msgs: HashMap<String, Vec<Value>> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(
            v["header"]["timestamp_ns"].as_u64().unwrap(),
            m.publish_time
        );
        assert!(m.log_time >= m.publish_time, "{} {v}", m.channel.topic);
        assert_eq!(
            u64::from(m.sequence),
            v["header"]["sequence"].as_u64().unwrap() & 0xffff_ffff
        );
        msgs.entry(m.channel.topic[1..].to_string())
            .or_default()
            .push(v);
    }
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
                let Some(v) = by_time.get(&ns) else {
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
                assert_eq!(ns, log_time);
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
