//! Issue 17 end to end: the cell beyond one host. Two cells run on this host (`dqcell up --sim`,
//! each with its gateway, `[gateway] enabled`), in the root network namespace; the remote
//! client runs in a second network namespace joined to this one by a veth pair, with a private
//! `/dev/shm` (a fresh tmpfs in its own mount namespace), so that shared memory cannot be the
//! path: whatever it sees came over Zenoh TCP through the veth.
//!
//! - the remote `/dev/shm` is empty (no iceoryx2 file of the cells is visible there);
//! - subscribed to everything (`**`, `crates/remote/examples/tap.rs`), the remote sees the state
//!   at its configured 100 Hz, with payloads equal byte for byte to `bus::Wire` of the states a
//!   local iceoryx2 subscriber got at the same sequence, and never a key of the never-exported
//!   list (`robot/measurement`, `robot/command`, `ft/raw`, `supervisor/command`);
//! - a push on the host deflects x_c by f/K, as seen remotely (the reference's bytes decoded);
//! - a remote goal is refused (exit 2, naming `allow_commands`) by the gateway that does not
//!   allow commands, and moves the cell whose gateway does;
//! - a remote hold is accepted by the gateway that does not allow commands, and holds the cell;
//! - with a Zenoh configuration file that connects to both gateways, `cellctl --remote FILE
//!   list` lists both cells.
//!
//! Needs root (network namespaces); without it the test says why on stderr and returns
//! without checking anything (skipped, not passed: the output says so). CI runs as root.
//! `cargo test --workspace` builds the binaries it runs (`dqcell`, `cellctl`, the `tap` example).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, CompliantReference, Process, RobotState, Wire};
use dq::UnitDualQuat;

/// `target/<profile>/<rel>`, beside this test's own executable (`target/<profile>/deps/`).
fn built(rel: &str) -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let exe = me.parent().unwrap().parent().unwrap().join(rel);
    assert!(
        exe.is_file(),
        "{} is not built (cargo test --workspace builds it)",
        exe.display()
    );
    exe
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn run(cmd: &mut Command) -> Result<Output, String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{cmd:?}: {e}"))?;
    if out.status.success() {
        Ok(out)
    } else {
        Err(format!(
            "{cmd:?}: {}{}",
            text(&out.stdout),
            text(&out.stderr)
        ))
    }
}

/// A second network namespace joined to this one by a veth pair: this side `host_ip`, the
/// other `.2` of the same /24. Removed (with its end of the pair, which takes ours) on drop.
struct Netns {
    name: String,
    host_if: String,
    host_ip: String,
}

impl Netns {
    fn create() -> Result<Netns, String> {
        let pid = std::process::id();
        let name = format!("dqcell-e2e-{pid}");
        let host_if = format!("dqh{}", pid % 1_000_000);
        let peer_if = format!("dqp{}", pid % 1_000_000);
        let subnet = format!("10.213.{}", 10 + pid % 200);
        let host_ip = format!("{subnet}.1");
        run(Command::new("ip").args(["netns", "add", &name]))?;
        let ns = Netns {
            name,
            host_if,
            host_ip,
        };
        let inside = |args: &[&str]| {
            run(Command::new("ip")
                .args(["netns", "exec", &ns.name, "ip"])
                .args(args))
        };
        run(Command::new("ip").args([
            "link",
            "add",
            &ns.host_if,
            "type",
            "veth",
            "peer",
            "name",
            &peer_if,
        ]))?;
        run(Command::new("ip").args(["link", "set", &peer_if, "netns", &ns.name]))?;
        run(Command::new("ip").args([
            "addr",
            "add",
            &format!("{}/24", ns.host_ip),
            "dev",
            &ns.host_if,
        ]))?;
        run(Command::new("ip").args(["link", "set", &ns.host_if, "up"]))?;
        inside(&["addr", "add", &format!("{subnet}.2/24"), "dev", &peer_if])?;
        inside(&["link", "set", &peer_if, "up"])?;
        inside(&["link", "set", "lo", "up"])?;
        Ok(ns)
    }

    /// `program args` in the other namespace, with a private, empty `/dev/shm`.
    fn remote(&self, program: &Path, args: &[&str]) -> Command {
        let mut c = Command::new("ip");
        c.args([
            "netns",
            "exec",
            &self.name,
            "unshare",
            "--mount",
            "--propagation",
            "private",
        ])
        .args([
            "sh",
            "-c",
            "mount -t tmpfs dqcell-remote-shm /dev/shm && exec \"$0\" \"$@\"",
        ])
        .arg(program)
        .args(args)
        .stdin(Stdio::null());
        c
    }

    /// Runs `program args` remotely, killed after `limit`.
    fn remote_output(&self, limit: Duration, program: &Path, args: &[&str]) -> Output {
        drained(self.remote(program, args)).finish(limit)
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = run(Command::new("ip").args(["netns", "del", &self.name]));
        let _ = run(Command::new("ip").args(["link", "del", &self.host_if]));
    }
}

/// A child whose pipes are drained from the start: one that writes more than a pipe holds must
/// never block on it while the test does something else.
struct Drained {
    child: Child,
    out: std::thread::JoinHandle<Vec<u8>>,
    err: std::thread::JoinHandle<Vec<u8>>,
}

fn drained(mut cmd: Command) -> Drained {
    fn drain(
        pipe: Option<impl std::io::Read + Send + 'static>,
    ) -> std::thread::JoinHandle<Vec<u8>> {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            buf
        })
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    Drained { child, out, err }
}

impl Drained {
    /// Its output, killing it after `limit` (the output so far is kept).
    fn finish(mut self, limit: Duration) -> Output {
        let until = Instant::now() + limit;
        while Instant::now() < until && matches!(self.child.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let status = self.child.wait().unwrap();
        Output {
            status,
            stdout: self.out.join().unwrap(),
            stderr: self.err.join().unwrap(),
        }
    }
}

/// Why this machine cannot run the test, if it cannot.
fn unsupported() -> Option<String> {
    if !rustix::process::geteuid().is_root() {
        return Some("not root: network namespaces need CAP_SYS_ADMIN (CI runs as root)".into());
    }
    for tool in ["ip", "unshare", "mount", "sh"] {
        if Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .output()
            .map(|o| !o.status.success())
            .unwrap_or(true)
        {
            return Some(format!("`{tool}` is not installed"));
        }
    }
    None
}

/// A free TCP port on `ip` (bound, read, released).
fn free_port(ip: &str) -> u16 {
    std::net::TcpListener::bind((ip, 0))
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The shipped configuration, as cell `name` with its own loopback FRI and Net F/T ports and
/// the gateway on: listening on `ip:port`, that address its interface, commands as given.
fn config(dir: &Path, name: &str, ip: &str, port: u16, allow_commands: bool) -> PathBuf {
    let cfg = e2e::repo().join("config");
    let text = std::fs::read_to_string(cfg.join("cell.toml")).unwrap();
    let text = e2e::with_ports(&text, e2e::free_ports())
        .replace("name = \"lwr\"", &format!("name = \"{name}\""))
        .replace(
            "robot = \"robots/",
            &format!("robot = \"{}/robots/", cfg.display()),
        )
        .replace(
            "wrench = \"wrench/",
            &format!("wrench = \"{}/wrench/", cfg.display()),
        );
    let start = text
        .find("[gateway]\n")
        .expect("config/cell.toml has [gateway]");
    let end = text[start..]
        .find("\n[gateway.")
        .map_or(text.len(), |i| start + i + 1);
    let gateway = format!(
        "[gateway]\nenabled = true\ninterface = \"{ip}\"\nlisten = [\"tcp/{ip}:{port}\"]\n\
         allow_commands = {allow_commands}\n"
    );
    let text = format!("{}{gateway}{}", &text[..start], &text[end..]);
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// A cell started with `dqcell up --sim` (interrupted and waited for on drop).
struct UpCell(Child);

impl UpCell {
    fn start(config: &Path, log: &Path) -> UpCell {
        let log = std::fs::File::create(log).unwrap();
        let child = Command::new(built("dqcell"))
            .args(["up", "--sim", "--config"])
            .arg(config)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap();
        UpCell(child)
    }
}

impl Drop for UpCell {
    fn drop(&mut self) {
        e2e::interrupt_and_wait([&mut self.0], Duration::from_secs(10));
    }
}

fn cellctl(args: &[&str]) -> Output {
    let mut c = Command::new(built("cellctl"));
    c.args(args).stdin(Stdio::null());
    drained(c).finish(Duration::from_secs(30))
}

/// Waits until cell `name`'s supervisor says RUNNING (a client on this host).
fn wait_running(name: &str, limit: Duration, log: &Path) {
    let until = Instant::now() + limit;
    loop {
        let out = cellctl(&["status", "--cell", name, "--json"]);
        let state = serde_json::from_slice::<serde_json::Value>(&out.stdout)
            .ok()
            .and_then(|v| v["state_name"].as_str().map(str::to_lowercase));
        if out.status.success() && state.as_deref() == Some("running") {
            return;
        }
        assert!(
            Instant::now() < until,
            "cell {name} not running within {limit:?}: {}{}\n--- its log:\n{}",
            text(&out.stdout),
            text(&out.stderr),
            std::fs::read_to_string(log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// One line of the tap: key, sequence, timestamp, payload.
struct Tapped {
    key: String,
    sequence: u64,
    timestamp_ns: u64,
    payload: Vec<u8>,
}

fn tapped(out: &Output) -> Vec<Tapped> {
    text(&out.stdout)
        .lines()
        .filter_map(|l| {
            let mut f = l.split(' ');
            let key = f.next()?.to_owned();
            let sequence = f.next()?.parse().ok()?;
            let timestamp_ns = f.next()?.parse().ok()?;
            let hex = f.next().unwrap_or("");
            let payload = (0..hex.len() / 2)
                .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            Some(Tapped {
                key,
                sequence,
                timestamp_ns,
                payload,
            })
        })
        .collect()
}

#[test]
fn a_remote_host_sees_and_commands_the_cell_only_over_zenoh() {
    if let Some(why) = unsupported() {
        eprintln!("SKIPPED gateway_netns: {why}");
        return;
    }
    let net = match Netns::create() {
        Ok(n) => n,
        Err(why) => {
            eprintln!("SKIPPED gateway_netns: cannot make the network namespaces: {why}");
            return;
        }
    };
    let ip = net.host_ip.clone();
    let dir = std::env::temp_dir().join(format!("dqcell-gateway-netns-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (e2e::unique("gwa"), e2e::unique("gwb"));
    let (port_a, port_b) = (free_port(&ip), free_port(&ip));
    let (log_a, log_b) = (dir.join("a.log"), dir.join("b.log"));
    let _cell_a = UpCell::start(&config(&dir, &a, &ip, port_a, false), &log_a);
    let _cell_b = UpCell::start(&config(&dir, &b, &ip, port_b, true), &log_b);
    wait_running(&a, Duration::from_secs(60), &log_a);
    wait_running(&b, Duration::from_secs(60), &log_b);
    let remote_a = format!("tcp/{ip}:{port_a}");
    let remote_b = format!("tcp/{ip}:{port_b}");
    // `up` starts the gateway after the cell's processes: wait until the remote finds each
    for (remote, cell, log) in [(&remote_a, &a, &log_a), (&remote_b, &b, &log_b)] {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let out = net.remote_output(
                Duration::from_secs(20),
                &built("cellctl"),
                &["--remote", remote, "list", "--cell", cell],
            );
            if out.status.success() {
                break;
            }
            assert!(
                Instant::now() < until,
                "the remote does not find cell {cell} at {remote}: {}\n--- its log:\n{}",
                text(&out.stderr),
                std::fs::read_to_string(log).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    // the remote's /dev/shm is its own: nothing of the cells there
    let ls = net.remote_output(
        Duration::from_secs(10),
        Path::new("/bin/ls"),
        &["-A", "/dev/shm"],
    );
    assert!(ls.status.success(), "{}", text(&ls.stderr));
    assert_eq!(
        text(&ls.stdout).trim(),
        "",
        "the remote /dev/shm is not private"
    );

    // everything the remote sees for 4 s, and beside it what a local subscriber gets
    let tap = drained(net.remote(&built("examples/tap"), &[&remote_a, "**", "4"]));
    let local = Cell::open(&a, Process::Client).unwrap();
    let mut states = local.subscriber::<RobotState>().unwrap();
    let mut seen: HashMap<u64, Vec<u8>> = HashMap::new();
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        states
            .for_each(|s| {
                seen.insert(s.header.sequence, s.to_bytes());
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let tap = tap.finish(Duration::from_secs(20));
    let lines = tapped(&tap);
    assert!(
        !lines.is_empty(),
        "the remote saw nothing: {}",
        text(&tap.stderr)
    );
    for l in &lines {
        for never in remote::NEVER_EXPORTED {
            assert!(
                !l.key.ends_with(&format!("/{never}")),
                "a never-exported key reached the remote: {}",
                l.key
            );
        }
    }
    let state_key = remote::topic_key(&a, "state");
    let remote_states: Vec<&Tapped> = lines.iter().filter(|l| l.key == state_key).collect();
    assert!(remote_states.len() > 100, "{} states", remote_states.len());
    let span_s =
        (remote_states.last().unwrap().timestamp_ns - remote_states[0].timestamp_ns) as f64 * 1e-9;
    let rate = (remote_states.len() - 1) as f64 / span_s;
    assert!(
        (95.0..=105.0).contains(&rate),
        "the state at {rate:.1} Hz remotely, configured 100 Hz"
    );
    let mut compared = 0;
    for s in &remote_states {
        if let Some(local) = seen.get(&s.sequence) {
            assert_eq!(&s.payload, local, "state {} differs", s.sequence);
            compared += 1;
        }
    }
    assert!(compared > 50, "only {compared} states seen on both sides");
    eprintln!(
        "remote: {} samples over {} keys, state at {rate:.2} Hz, {compared} states equal byte \
         for byte",
        lines.len(),
        lines
            .iter()
            .map(|l| l.key.as_str())
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    );

    // a push on the host: x_c deflects by f/K, seen remotely
    let tap = drained(net.remote(
        &built("examples/tap"),
        &[&remote_a, &remote::topic_key(&a, "reference"), "5"],
    ));
    std::thread::sleep(Duration::from_millis(500));
    let push = cellctl(&["push", "--cell", &a, "--force", "10,0,0", "--for", "3s"]);
    assert!(push.status.success(), "{}", text(&push.stderr));
    let tap = tap.finish(Duration::from_secs(20));
    let deflection = tapped(&tap)
        .iter()
        .filter_map(|l| CompliantReference::from_bytes(&l.payload))
        .filter_map(|r| {
            let x_c = UnitDualQuat::try_from_array(&r.x).ok()?;
            let x_d = UnitDualQuat::try_from_array(&r.goal).ok()?;
            Some(x_c.translation()[0] - x_d.translation()[0])
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let expected = 10.0 / 200.0; // f / K_p of config/cell.toml
    assert!(
        (deflection - expected).abs() < 0.1 * expected,
        "x_c deflected {deflection} m remotely, f/K = {expected} m"
    );
    eprintln!("remote: a 10 N push deflected x_c by {deflection:.4} m (f/K = {expected} m)");

    // commands: refused without allow_commands, a hold always taken; the goal 2 cm above the
    // cell's desired pose now, orientation kept
    let goal_of = |cell: &Cell| -> [f64; 8] {
        let mut reference = cell.subscriber::<CompliantReference>().unwrap();
        let until = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(x_d) = reference
                .latest()
                .unwrap()
                .and_then(|r| UnitDualQuat::try_from_array(&r.goal).ok())
            {
                let p = x_d.translation() + dq::Vec3::new(0.0, 0.0, 0.02);
                return UnitDualQuat::from_rotation_translation(&x_d.rotation(), &p).to_array();
            }
            assert!(Instant::now() < until, "no reference");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let goal_args = |remote: &str, cell: &str, x: &[f64; 8]| -> Vec<String> {
        let dq: Vec<String> = x.iter().map(|v| format!("{v:.17}")).collect();
        [
            "--remote",
            remote,
            "goal",
            "--cell",
            cell,
            "--dq",
            &dq.join(","),
            "--duration",
            "3",
        ]
        .iter()
        .map(|s| (*s).to_owned())
        .collect()
    };
    let ctl = built("cellctl");
    let args = goal_args(&remote_a, &a, &goal_of(&local));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let refused = net.remote_output(Duration::from_secs(30), &ctl, &args);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused.stderr));
    assert!(
        text(&refused.stderr).contains("allow_commands"),
        "{}",
        text(&refused.stderr)
    );
    let hold = net.remote_output(
        Duration::from_secs(30),
        &ctl,
        &["--remote", &remote_a, "hold", "--cell", &a],
    );
    assert!(hold.status.success(), "{}", text(&hold.stderr));
    let mut status = local.subscriber::<CellStatus>().unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    loop {
        if let Some(s) = status.latest().unwrap()
            && s.state == CellStatus::HOLDING
        {
            break;
        }
        assert!(
            Instant::now() < until,
            "the remote hold did not hold cell {a}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    // a goal through the gateway that allows commands moves the cell
    let local_b = Cell::open(&b, Process::Client).unwrap();
    let target = goal_of(&local_b);
    let args = goal_args(&remote_b, &b, &target);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let sent = net.remote_output(Duration::from_secs(30), &ctl, &args);
    assert!(sent.status.success(), "{}", text(&sent.stderr));
    let target = UnitDualQuat::try_from_array(&target).unwrap().translation();
    let mut reference = local_b.subscriber::<CompliantReference>().unwrap();
    let until = Instant::now() + Duration::from_secs(15);
    loop {
        let at_goal = reference.latest().unwrap().and_then(|r| {
            let x_d = UnitDualQuat::try_from_array(&r.goal).ok()?;
            Some((x_d.translation() - target).norm() < 1e-4)
        });
        if at_goal == Some(true) {
            break;
        }
        assert!(
            Instant::now() < until,
            "the remote goal did not move cell {b}: {}",
            std::fs::read_to_string(&log_b).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    // both cells on one Zenoh network, listed remotely (a peer connects to every endpoint it is
    // given; a client would take one)
    let zenoh_config = dir.join("both.json5");
    std::fs::write(
        &zenoh_config,
        format!(
            "{{ mode: \"peer\", connect: {{ endpoints: [\"{remote_a}\", \"{remote_b}\"] }}, \
             scouting: {{ multicast: {{ enabled: false }} }} }}"
        ),
    )
    .unwrap();
    let list = net.remote_output(
        Duration::from_secs(30),
        &ctl,
        &["--remote", zenoh_config.to_str().unwrap(), "list"],
    );
    assert!(list.status.success(), "{}", text(&list.stderr));
    let listed = text(&list.stdout);
    assert!(listed.contains(&a) && listed.contains(&b), "{listed}");
}
