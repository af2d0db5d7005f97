//! `cellctl --remote tcp/127.0.0.1:PORT ...` against fake gateways written here: Zenoh peers
//! listening on a free loopback port that keep the `remote` crate's contract (the liveliness
//! token `dqcell/<cell>`, the state published under `dqcell/<cell>/state` with its bytes and
//! attachment, the `@info` queryable, the `@command/<topic>` queryables, refusing every goal).
//! No cell and no shared memory is involved: only Zenoh over TCP.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::{Goal, OperatorCommand, RobotState, Topic, Wire};
use serde_json::Value;
use zenoh::Wait;

/// A TCP port that was free a moment ago (bound to port 0, then released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Runs cellctl; kills it (and fails the test) if it has not ended within `limit`.
fn cellctl_within(limit: Duration, args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("cellctl {args:?} did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    }
}

fn cellctl(args: &[&str]) -> Output {
    cellctl_within(Duration::from_secs(30), args)
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The state the fake gateway publishes as its `k`-th: `q[0] = k / 1000`, `q[1] = 0.5`.
fn state(k: u64) -> RobotState {
    let mut s = RobotState {
        n: 7,
        header: bus::Header::new(k, bus::monotonic_ns(), true),
        ..RobotState::default()
    };
    s.q[0] = k as f64 * 1e-3;
    s.q[1] = 0.5;
    s.cycle.cycles = 10 * k;
    s.cycle.lateness_p99_ns = 12_000;
    s
}

/// The status the fake gateway publishes beside its `k`-th state: running, servo, admittance
/// and supervisor alive; stamped on another clock than this host's (a cell host that booted a
/// second ago), as a remote cell's are.
fn status(k: u64) -> bus::CellStatus {
    let mut s = bus::CellStatus {
        header: bus::Header::new(k, 1_000_000_000 + k * 10_000_000, true),
        state: bus::CellStatus::RUNNING,
        alive: bus::Process::Servo.bit()
            | bus::Process::Admittance.bit()
            | bus::Process::Supervisor.bit(),
        ..bus::CellStatus::default()
    };
    s.set_text("running (fake gateway)");
    s
}

/// The state's publishing rate (Hz).
const RATE_HZ: f64 = 100.0;

/// The refusal text of the fake gateway for every goal.
const GOAL_REFUSAL: &str = "goal refused: x = 2.000 m is outside the workspace box [-1, 1] m \
                            ([supervisor] of config/cell.toml)";

/// The commands a fake gateway received: topic and payload.
type Received = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

struct Options {
    cell: &'static str,
    listen: Option<u16>,
    connect: Option<u16>,
    /// The layout hash in the state's attachment.
    state_hash: u64,
    /// Whether it declares the command queryables.
    commands: bool,
}

impl Options {
    fn new(cell: &'static str) -> Options {
        Options {
            cell,
            listen: None,
            connect: None,
            state_hash: RobotState::LAYOUT_HASH,
            commands: true,
        }
    }
}

/// A fake `dqcell gateway`: stops publishing and closes its session when dropped.
struct Gateway {
    stop: Arc<AtomicBool>,
    publisher: Option<std::thread::JoinHandle<()>>,
    received: Received,
    _token: zenoh::liveliness::LivelinessToken,
    _queryables: Vec<zenoh::query::Queryable<()>>,
    session: zenoh::Session,
}

impl Drop for Gateway {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.publisher.take() {
            let _ = t.join();
        }
        let _ = self.session.close().wait();
    }
}

fn info_json(cell: &str) -> String {
    serde_json::json!({
        "cell": cell,
        "host": "fake-host",
        "dqcell": "0.1.0",
        "allow_commands": false,
        "processes": [
            {"name": "servo", "pid": 101},
            {"name": "admittance", "pid": 102},
            {"name": "supervisor", "pid": 103},
            {"name": "sim", "pid": 104}
        ],
        "topics": [
            {"name": "state", "key": remote::topic_key(cell, "state"), "type": "dqcell::RobotState/v1",
             "layout_hash": bus::format_hash(RobotState::LAYOUT_HASH), "rate_hz": RATE_HZ},
            {"name": "status", "layout_hash": bus::format_hash(bus::CellStatus::LAYOUT_HASH),
             "rate_hz": null}
        ],
        "commands": ["operator"],
        // the fake cell host's clock: booted at another time than this one
        "clock": {"monotonic_to_utc_offset_ns": FAKE_UTC_OFFSET_NS, "uncertainty_ns": 7}
    })
    .to_string()
}

/// The fake gateway's `CLOCK_MONOTONIC`-to-UTC offset (2023-11-14 22:13:20 UTC at its boot):
/// a remote recording must use it, not this host's.
const FAKE_UTC_OFFSET_NS: u64 = 1_700_000_000_000_000_000;

fn gateway(o: Options) -> Gateway {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let listen = o
        .listen
        .map(|p| format!("[\"tcp/127.0.0.1:{p}\"]"))
        .unwrap_or_else(|| "[]".into());
    c.insert_json5("listen/endpoints", &listen).unwrap();
    if let Some(p) = o.connect {
        c.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{p}\"]"))
            .unwrap();
    }
    let session = zenoh::open(c).wait().unwrap();
    let cell = o.cell;
    let token = session
        .liveliness()
        .declare_token(remote::liveliness_key(cell))
        .wait()
        .unwrap();
    let mut queryables = Vec::new();
    let info = info_json(cell);
    queryables.push(
        session
            .declare_queryable(remote::info_key(cell))
            .callback(move |q| {
                let _ = q.reply(q.key_expr().clone(), info.clone()).wait();
            })
            .wait()
            .unwrap(),
    );
    let received: Received = Arc::default();
    if o.commands {
        for topic in remote::COMMAND_TOPICS {
            let received = Arc::clone(&received);
            queryables.push(
                session
                    .declare_queryable(remote::command_key(cell, topic))
                    .callback(move |q| {
                        let payload = q
                            .payload()
                            .map(|p| p.to_bytes().to_vec())
                            .unwrap_or_default();
                        let attachment = q.attachment().map(|a| a.to_bytes().to_vec());
                        let verdict: Result<String, String> = match topic {
                            "goal" => remote::decode::<Goal>(&payload, attachment.as_deref())
                                .map_err(|e| e.to_string())
                                .and_then(|_| Err(GOAL_REFUSAL.to_string())),
                            "operator" => {
                                remote::decode::<OperatorCommand>(&payload, attachment.as_deref())
                                    .map_err(|e| e.to_string())
                                    .and_then(|c| {
                                        if c.command == OperatorCommand::HOLD {
                                            Ok("hold taken by the supervisor".to_string())
                                        } else {
                                            Err("commands are not allowed (allow_commands = \
                                                 false): only hold is taken"
                                                .to_string())
                                        }
                                    })
                            }
                            _ => Err("commands are not allowed".to_string()),
                        };
                        received.lock().unwrap().push((topic.to_string(), payload));
                        let _ = match verdict {
                            Ok(t) => q.reply(q.key_expr().clone(), t).wait(),
                            Err(e) => q.reply_err(e).wait(),
                        };
                    })
                    .wait()
                    .unwrap(),
            );
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let stop = Arc::clone(&stop);
        let p = session
            .declare_publisher(remote::topic_key(cell, "state"))
            .wait()
            .unwrap();
        let p_status = session
            .declare_publisher(remote::topic_key(cell, "status"))
            .wait()
            .unwrap();
        let hash = o.state_hash;
        std::thread::spawn(move || {
            let period = Duration::from_secs_f64(1.0 / RATE_HZ);
            let mut next = Instant::now();
            let mut k = 0u64;
            while !stop.load(Ordering::SeqCst) {
                k += 1;
                let s = state(k);
                let mut a = remote::Attachment::of(&s);
                a.layout_hash = hash;
                let _ = p.put(s.to_bytes()).attachment(a.to_bytes().to_vec()).wait();
                let st = status(k);
                let _ = p_status
                    .put(st.to_bytes())
                    .attachment(remote::Attachment::of(&st).to_bytes().to_vec())
                    .wait();
                next += period;
                if let Some(d) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
        })
    };
    Gateway {
        stop,
        publisher: Some(publisher),
        received,
        _token: token,
        _queryables: queryables,
        session,
    }
}

/// A listening fake gateway of cell `cell` and its `--remote`.
fn listening(cell: &'static str) -> (Gateway, String) {
    let port = free_port();
    let g = gateway(Options {
        listen: Some(port),
        ..Options::new(cell)
    });
    (g, format!("tcp/127.0.0.1:{port}"))
}

#[test]
fn two_gateways_on_one_network_are_both_listed() {
    let port = free_port();
    let _a = gateway(Options {
        listen: Some(port),
        ..Options::new("alpha")
    });
    let _b = gateway(Options {
        connect: Some(port),
        ..Options::new("beta")
    });
    // the second peer's token reaches the first
    std::thread::sleep(Duration::from_millis(500));
    let remote = format!("tcp/127.0.0.1:{port}");
    let out = cellctl(&["--remote", &remote, "list", "--rate-window", "1500ms"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    for cell in ["alpha", "beta"] {
        let header = format!("cell \"{cell}\": keys dqcell/{cell}/<topic> over Zenoh");
        let at = stdout.find(&header).unwrap_or_else(|| panic!("{stdout}"));
        let block = &stdout[at..];
        let block = &block[..block[1..].find("cell \"").map_or(block.len(), |e| e + 1)];
        let state = block
            .lines()
            .find(|l| l.starts_with("state "))
            .unwrap_or_else(|| panic!("{block}"));
        let cols: Vec<&str> = state.split_whitespace().collect();
        // state  dqcell::RobotState/v1  100 Hz  ok  <rate> Hz
        assert_eq!(cols[2..5], ["100", "Hz", "ok"], "{state}");
        let rate: f64 = cols[5].parse().unwrap();
        assert!((50.0..=120.0).contains(&rate), "{state}");
        // the gateway's limit of the status: its full rate
        let status = block.lines().find(|l| l.starts_with("status ")).unwrap();
        let cols: Vec<&str> = status.split_whitespace().collect();
        assert_eq!(cols[2..4], ["full", "ok"], "{status}");
        assert!(
            block.contains("gateway: host fake-host, dqcell 0.1.0, remote commands: hold only")
        );
        assert!(block.contains(
            "processes alive: servo (pid 101), admittance (pid 102), supervisor (pid 103), sim \
             (pid 104) (4)"
        ));
        let never = block
            .lines()
            .find(|l| l.starts_with("robot/command "))
            .unwrap();
        assert!(never.ends_with("never exported"), "{never}");
        assert!(
            block
                .lines()
                .any(|l| l.starts_with("goal ") && l.ends_with("absent"))
        );
    }
    // one of them by name; a name the network does not have: 3, naming the remote
    let out = cellctl(&[
        "--remote",
        &remote,
        "list",
        "--cell",
        "beta",
        "--rate-window",
        "200ms",
    ]);
    assert!(out.status.success());
    assert!(!text(&out.stdout).contains("cell \"alpha\""));
    let out = cellctl(&["--remote", &remote, "list", "--cell", "gamma"]);
    assert_eq!(out.status.code(), Some(3));
    let e = text(&out.stderr);
    assert!(
        e.contains("gamma") && e.contains(&remote) && e.contains("alpha, beta"),
        "{e}"
    );
}

#[test]
fn echo_prints_the_published_states_values() {
    let (_g, remote) = listening("alpha");
    let out = cellctl(&[
        "--remote", &remote, "echo", "state", "--cell", "alpha", "--json", "--count", "5",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<Value> = text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5);
    let mut last = 0;
    for v in &lines {
        let k = v["header"]["sequence"].as_u64().unwrap();
        assert!(k > last, "sequences {lines:?}");
        last = k;
        assert_eq!(v["q"][0].as_f64().unwrap(), k as f64 * 1e-3);
        assert_eq!(v["q"][1].as_f64().unwrap(), 0.5);
        assert_eq!(v["n"].as_u64().unwrap(), 7);
        assert_eq!(v["header"]["valid"].as_u64().unwrap(), 1);
    }
}

#[test]
fn status_and_stats_read_the_published_messages() {
    let (_g, remote) = listening("alpha");
    let out = cellctl(&["--remote", &remote, "status", "--cell", "alpha", "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: Value = serde_json::from_str(text(&out.stdout).trim()).unwrap();
    assert_eq!(v["state_name"], "running");
    // its age is not taken from a timestamp of the cell host's clock
    let age = v["age_s"].as_f64().unwrap();
    assert!((0.0..0.5).contains(&age), "{v}");
    assert_eq!(v["cause_text"], "none");
    assert_eq!(
        v["alive_processes"],
        serde_json::json!(["servo", "admittance", "supervisor"])
    );
    let out = cellctl(&["--remote", &remote, "status", "--cell", "alpha"]);
    assert!(
        text(&out.stdout).starts_with("cell \"alpha\": running"),
        "{}",
        text(&out.stdout)
    );
    assert!(text(&out.stdout).contains("text: running (fake gateway)"));
    assert!(!text(&out.stdout).contains("STALE"));
    let out = cellctl(&["--remote", &remote, "stats", "--cell", "alpha", "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: Value = serde_json::from_str(text(&out.stdout).trim()).unwrap();
    assert_eq!(v["servo"]["source"], "state");
    assert!(v["servo"]["cycles"].as_u64().unwrap() >= 10);
    assert_eq!(v["servo"]["lateness_p99_ns"].as_u64().unwrap(), 12_000);
}

#[test]
fn a_gateway_that_leaves_the_network_is_said() {
    // cellctl connected to alpha's gateway, reading beta's, which is connected to alpha's
    let (_a, remote) = listening("alpha");
    let port: u16 = remote.rsplit(':').next().unwrap().parse().unwrap();
    let g = gateway(Options {
        connect: Some(port),
        ..Options::new("beta")
    });
    std::thread::sleep(Duration::from_millis(500));
    let mut child = Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .args(["--remote", &remote, "echo", "state", "--cell", "beta"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = stdout.read_to_end(&mut v);
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = stderr.read_to_end(&mut v);
        v
    });
    std::thread::sleep(Duration::from_secs(2));
    drop(g);
    std::thread::sleep(Duration::from_secs(2));
    let _ = child.kill();
    let _ = child.wait();
    let out = text(&out.join().unwrap());
    let e = text(&err.join().unwrap());
    assert!(out.lines().count() > 20, "{out}");
    assert!(
        e.contains("the gateway of cell \"beta\" left the network"),
        "{e}"
    );
}

#[test]
fn hz_counts_the_published_rate() {
    let (_g, remote) = listening("alpha");
    let out = cellctl(&[
        "--remote", &remote, "hz", "state", "--cell", "alpha", "--for", "2s",
    ]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    // state: total N msgs in T s (R Hz), lost L
    let total = stdout.lines().find(|l| l.contains("total")).unwrap();
    let hz: f64 = total
        .split('(')
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((60.0..=115.0).contains(&hz), "{total}");
    assert!(total.ends_with("lost 0"), "{total}");
}

#[test]
fn record_writes_an_mcap_with_the_published_states() {
    let (_g, remote) = listening("alpha");
    let dir = std::env::temp_dir().join(format!("cellctl-remote-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("remote.mcap");
    let file = path.to_str().unwrap();
    let out = cellctl(&[
        "--remote", &remote, "record", "--cell", "alpha", "-o", file, "state", "--for", "1500ms",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bytes = std::fs::read(&path).unwrap();
    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert!(msgs.len() >= 75, "{} messages", msgs.len());
    let mut last = 0;
    let mut run_offset: Option<i128> = None;
    for m in &msgs {
        assert_eq!(m.channel.topic, "/state");
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        let k = v["header"]["sequence"].as_u64().unwrap();
        assert!(k > last);
        last = k;
        assert_eq!(u64::from(m.sequence), k);
        assert_eq!(v["q"][0].as_f64().unwrap(), k as f64 * 1e-3);
        // UTC (issue 19): publish time = the header's monotonic stamp + one offset per run
        let offset =
            m.publish_time as i128 - i128::from(v["header"]["timestamp_ns"].as_u64().unwrap());
        assert_eq!(
            *run_offset.get_or_insert(offset),
            offset,
            "one offset for the run"
        );
    }
    // the cell host's offset, as its gateway gives it, not this host's
    assert_eq!(run_offset, Some(i128::from(FAKE_UTC_OFFSET_NS)));
    // one host, one CLOCK_MONOTONIC (the fake gateway's offset on both times): received (log
    // time) after published (the header's time);
    // the difference is the fake gateway -> Zenoh TCP loopback -> cellctl latency
    let mut latency_us: Vec<f64> = msgs
        .iter()
        .map(|m| {
            assert!(m.log_time >= m.publish_time);
            (m.log_time - m.publish_time) as f64 * 1e-3
        })
        .collect();
    latency_us.sort_by(f64::total_cmp);
    let at = |q: f64| latency_us[((latency_us.len() - 1) as f64 * q) as usize];
    eprintln!(
        "remote record over loopback: latency p50 {:.0} us, p99 {:.0} us, max {:.0} us ({} \
         messages; includes up to one {} ms poll of the recorder)",
        at(0.5),
        at(0.99),
        at(1.0),
        latency_us.len(),
        bus::CLIENT_POLL_MS
    );
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(meta.metadata["cell"], "alpha");
    assert_eq!(meta.metadata["state.written"], msgs.len().to_string());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hold_is_accepted_and_a_goal_refused_with_the_gateways_text() {
    let (g, remote) = listening("alpha");
    let start = Instant::now();
    let out = cellctl(&["--remote", &remote, "hold", "--cell", "alpha"]);
    eprintln!(
        "remote hold over loopback: {:.0} ms, the process's start to its end",
        start.elapsed().as_secs_f64() * 1e3
    );
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    assert!(
        stdout.contains("hold sent to cell \"alpha\"")
            && stdout.contains("hold taken by the supervisor"),
        "{stdout}"
    );
    {
        let r = g.received.lock().unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, "operator");
        let c = OperatorCommand::from_bytes(&r[0].1).unwrap();
        assert_eq!(c.command, OperatorCommand::HOLD);
        assert!(c.header.is_valid());
    }
    let out = cellctl(&[
        "--remote",
        &remote,
        "goal",
        "--cell",
        "alpha",
        "--pose",
        "2,0,0.5,0,0,0",
        "--duration",
        "3",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stdout));
    let e = text(&out.stderr);
    assert!(
        e.contains(&format!("refused remotely: {GOAL_REFUSAL}")),
        "{e}"
    );
    let r = g.received.lock().unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!(r[1].0, "goal");
    // the goal as the local command builds it: the pose, the duration, a target
    let goal = Goal::from_bytes(&r[1].1).unwrap();
    assert_eq!(goal.kind, Goal::KIND_TARGET);
    assert_eq!(goal.duration_s, 3.0);
    let x = dq::UnitDualQuat::try_from_array(&goal.x).unwrap();
    assert!((x.translation() - dq::Vec3::new(2.0, 0.0, 0.5)).norm() < 1e-12);
    drop(r);
    // what the client checks itself is refused before anything is sent
    let out = cellctl(&[
        "--remote",
        &remote,
        "goal",
        "--cell",
        "alpha",
        "--pose",
        "0.4,0,nan,0,0,0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = cellctl(&[
        "--remote", &remote, "tool", "--cell", "alpha", "--mass", "-1", "--com", "0,0,0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(g.received.lock().unwrap().len(), 2);
    // a push: built as locally, refused by this gateway
    let out = cellctl(&[
        "--remote",
        &remote,
        "push",
        "--cell",
        "alpha",
        "--force",
        "10,0,-2.5",
        "--for",
        "2s",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("push refused remotely: commands are not allowed"));
    {
        let r = g.received.lock().unwrap();
        assert_eq!(r.len(), 3);
        assert_eq!(r[2].0, "sim/push");
        let p = bus::SimPush::from_bytes(&r[2].1).unwrap();
        assert_eq!(p.wrench, [10.0, 0.0, -2.5, 0.0, 0.0, 0.0]);
        assert_eq!(p.duration_s, 2.0);
    }
    // resume: not allowed by this gateway
    let out = cellctl(&["--remote", &remote, "resume", "--cell", "alpha"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("resume refused remotely: commands are not allowed"));
}

#[test]
fn a_command_no_gateway_answers_exits_3() {
    let port = free_port();
    let _g = gateway(Options {
        listen: Some(port),
        commands: false,
        ..Options::new("alpha")
    });
    let remote = format!("tcp/127.0.0.1:{port}");
    let out = cellctl(&["--remote", &remote, "hold", "--cell", "alpha"]);
    assert_eq!(out.status.code(), Some(3));
    let e = text(&out.stderr);
    assert!(
        e.contains("no gateway of cell \"alpha\" answered") && e.contains(&remote),
        "{e}"
    );
}

#[test]
fn an_unknown_cell_exits_3_naming_the_remote() {
    let (_g, remote) = listening("alpha");
    for args in [
        vec!["echo", "state", "--cell", "nope"],
        vec!["status", "--cell", "nope"],
        vec!["hold", "--cell", "nope"],
    ] {
        let mut all = vec!["--remote", remote.as_str()];
        all.extend(args);
        let out = cellctl(&all);
        assert_eq!(out.status.code(), Some(3), "{all:?}");
        let e = text(&out.stderr);
        assert!(
            e.contains("no cell \"nope\"") && e.contains(&remote) && e.contains("alpha"),
            "{e}"
        );
    }
    // a topic that never leaves the host: refused, not waited for
    let out = cellctl(&[
        "--remote",
        &remote,
        "echo",
        "robot/command",
        "--cell",
        "alpha",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("never leaves the cell's host"));
}

#[test]
fn a_foreign_layout_is_reported_once_and_skipped() {
    let port = free_port();
    let _g = gateway(Options {
        listen: Some(port),
        state_hash: RobotState::LAYOUT_HASH ^ 1,
        ..Options::new("alpha")
    });
    let remote = format!("tcp/127.0.0.1:{port}");
    let out = cellctl(&[
        "--remote", &remote, "hz", "state", "--cell", "alpha", "--for", "1s",
    ]);
    assert!(out.status.success());
    let e = text(&out.stderr);
    assert_eq!(e.matches("such samples are skipped").count(), 1, "{e}");
    assert!(
        e.contains(&bus::format_hash(RobotState::LAYOUT_HASH ^ 1))
            && e.contains("another dqcell version"),
        "{e}"
    );
    // counted: the total at the end
    assert!(e.contains("samples skipped"), "{e}");
    assert!(text(&out.stdout).contains("total 0 msgs"));
}

#[test]
fn a_bad_remote_exits_2_naming_it_and_offline_commands_refuse_it() {
    for bad in ["udp/10.0.0.1:7447", "tcp/nohost", "/no/such/zenoh.json5"] {
        let out = cellctl(&["--remote", bad, "list"]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(text(&out.stderr).contains(bad), "{}", text(&out.stderr));
    }
    // nothing listens there: no cell (3), naming it
    let remote = format!("tcp/127.0.0.1:{}", free_port());
    let out = cellctl(&["--remote", &remote, "status"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(text(&out.stderr).contains(&remote));
    let out = cellctl(&[
        "--remote", &remote, "model", "--robot", "x.toml", "--q", "0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(e.contains("`cellctl model` works on local files"), "{e}");
}

#[test]
fn bridge_serves_a_remote_cell() {
    use std::io::BufRead;
    let (_g, remote) = listening("alpha");
    let mut child = Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .args([
            "--remote", &remote, "bridge", "--cell", "alpha", "--port", "0",
        ])
        .args(["--config", "/no/such/cell.toml"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            if tx.send(line.unwrap_or_default()).is_err() {
                break;
            }
        }
    });
    let line = rx.recv_timeout(Duration::from_secs(20));
    let _ = child.kill();
    let _ = child.wait();
    let line = line.expect("the bridge printed nothing within 20 s");
    assert!(
        line.starts_with("bridge: cell \"alpha\" on ws://127.0.0.1:"),
        "{line}"
    );
    // the port it printed is a real one, not the 0 asked for
    let port: u16 = line
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert_ne!(port, 0);
}

#[test]
fn a_remote_that_never_answers_exits_3_within_the_open_timeout() {
    // a TCP listener that takes the connection and says nothing (not Zenoh)
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let stop = Arc::new(AtomicBool::new(false));
    let holder = {
        let stop = Arc::clone(&stop);
        listener.set_nonblocking(true).unwrap();
        std::thread::spawn(move || {
            let mut held = Vec::new();
            while !stop.load(Ordering::SeqCst) {
                if let Ok((c, _)) = listener.accept() {
                    held.push(c);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let remote = format!("tcp/127.0.0.1:{port}");
    let start = Instant::now();
    let out = cellctl_within(Duration::from_secs(25), &["--remote", &remote, "status"]);
    let took = start.elapsed();
    stop.store(true, Ordering::SeqCst);
    holder.join().unwrap();
    assert_eq!(out.status.code(), Some(3));
    let e = text(&out.stderr);
    assert!(e.contains(&remote), "{e}");
    eprintln!("a silent remote: exit 3 after {took:?}");
}
