//! The gateway's core fed from a real iceoryx2 cell (a unique name), and a Zenoh client
//! session in the same process connected to it over TCP loopback, as a remote tool would be:
//! the state arrives as the bus's bytes at its limited rate; nothing of the never-exported list
//! is seen, nor passes the access control either way; the liveliness token lists the cell;
//! `@info` answers; a remote hold reaches the bus; a goal is refused unless commands are
//! allowed, and then checked as `cellctl goal` checks it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::{
    Cell, CompliantReference, Goal, JointCommand, OperatorCommand, Process, RobotState, Topic, Wire,
};
use cellconfig::SupervisorSection;
use cellconfig::commands::Reach;
use dq::{UnitDualQuat, UnitQuat, Vec3};
use gateway::{Gateway, GatewayPlan, GoalChecks};
use zenoh::Wait as _;

fn unique_cell(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "gw{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A TCP port free on loopback now.
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

fn plan(cell: &str, port: u16, allow_commands: bool) -> GatewayPlan {
    GatewayPlan {
        enabled: true,
        file: "config/cell.toml".into(),
        cell: cell.into(),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        connect: Vec::new(),
        interface: None,
        guarded: Vec::new(),
        rates: gateway::policy::exported()
            .into_iter()
            .map(|n| (n, (n == "state").then_some(100.0)))
            .collect(),
        allow_commands,
        ros: None,
        tls: None,
        zenoh_config: None,
        goal: GoalChecks {
            reach: Reach {
                centre: Vec3::new(0.0, 0.0, 0.3105),
                radius: 0.868,
                source: "robot description",
            },
            limits: SupervisorSection::default().goal_limits(),
            source: "[supervisor] of config/cell.toml".into(),
        },
    }
}

fn client(port: u16) -> zenoh::Session {
    let c = remote::client_config(&format!("tcp/127.0.0.1:{port}")).unwrap();
    remote::open(c).unwrap()
}

type Seen = Arc<Mutex<Vec<(String, Vec<u8>, Option<Vec<u8>>)>>>;

fn subscribe_all(session: &zenoh::Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Seen) {
    let seen: Seen = Arc::new(Mutex::new(Vec::new()));
    let s = seen.clone();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            s.lock().unwrap().push((
                sample.key_expr().as_str().to_string(),
                sample.payload().to_bytes().into_owned(),
                sample.attachment().map(|a| a.to_bytes().into_owned()),
            ));
        })
        .wait()
        .unwrap();
    (sub, seen)
}

/// Sends a query and runs the gateway until its reply comes: `Ok` its text, `Err` the
/// refusal's.
fn ask(
    gateway: &mut Gateway,
    client: &zenoh::Session,
    key: &str,
    payload: Option<(Vec<u8>, Vec<u8>)>,
) -> Result<String, String> {
    let mut get = client.get(key.to_string()).timeout(Duration::from_secs(5));
    if let Some((bytes, attachment)) = payload {
        get = get.payload(bytes).attachment(attachment);
    }
    let replies = get.wait().unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        gateway.cycle();
        if let Ok(Some(r)) = replies.try_recv() {
            return match r.result() {
                Ok(s) => Ok(String::from_utf8(s.payload().to_bytes().into_owned()).unwrap()),
                Err(e) => Err(String::from_utf8(e.payload().to_bytes().into_owned()).unwrap()),
            };
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("no reply to {key}");
}

fn command<T: Topic>(m: &T) -> Option<(Vec<u8>, Vec<u8>)> {
    Some((m.to_bytes(), remote::Attachment::of(m).to_bytes().to_vec()))
}

/// Waits for the client session to reach the gateway (its subscriber declared there).
fn settle(gateway: &mut Gateway) {
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        gateway.cycle();
        std::thread::sleep(Duration::from_millis(4));
    }
}

#[test]
fn a_remote_client_sees_the_state_at_its_rate_and_never_a_key_that_stays_on_the_host() {
    let name = unique_cell("view");
    let port = free_port();
    let servo = Cell::open(&name, Process::Servo).unwrap();
    let mut states = servo.publisher::<RobotState>().unwrap();
    let mut commands = servo.publisher::<JointCommand>().unwrap();
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&plan(&name, port, false), &cell).unwrap();
    // the exporter never made a publisher for a topic that stays on the host
    let keys = gateway.keys();
    for t in bus::TOPICS {
        let key = remote::topic_key(&name, t.name);
        assert_eq!(
            keys.contains(&key.as_str()),
            !remote::NEVER_EXPORTED.contains(&t.name),
            "{key}"
        );
    }
    let remote = client(port);
    let (_sub, seen) = subscribe_all(&remote, "dqcell/**");
    // what reaches the gateway's own session from the client (the access control's ingress)
    let (_gsub, at_gateway) = subscribe_all(gateway.session(), "dqcell/**");
    settle(&mut gateway);

    // 2 s of the servo's 1 kHz state, and its commands, which never leave the host
    let mut published = std::collections::HashMap::new();
    let start = Instant::now();
    let mut k = 0u64;
    let (mut first_ns, mut last_ns) = (0u64, 0u64);
    while start.elapsed() < Duration::from_secs(2) {
        let mut s = RobotState {
            n: 7,
            ..RobotState::default()
        };
        s.q[1] = 0.5 + 1e-4 * k as f64;
        let seq = states.publish_stamped(&mut s, true).unwrap();
        published.insert(seq, s.to_bytes());
        if first_ns == 0 {
            first_ns = s.header.timestamp_ns;
        }
        last_ns = s.header.timestamp_ns;
        let mut c = JointCommand::default();
        commands.publish_stamped(&mut c, true).unwrap();
        k += 1;
        if k.is_multiple_of(4) {
            gateway.cycle();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    settle(&mut gateway);
    // the gateway's own session putting on a never-exported key: the access control stops it
    // on its way out; another client putting on one: stopped on its way in (and so never
    // routed to the first client either)
    gateway
        .session()
        .put(remote::topic_key(&name, "robot/command"), vec![1u8; 8])
        .wait()
        .unwrap();
    let intruder = client(port);
    settle(&mut gateway);
    intruder
        .put(remote::topic_key(&name, "ft/raw"), vec![2u8; 8])
        .wait()
        .unwrap();
    intruder
        .put(remote::topic_key(&name, "probe"), vec![3u8; 8])
        .wait()
        .unwrap();
    settle(&mut gateway);

    let seen = seen.lock().unwrap().clone();
    let state_key = remote::topic_key(&name, "state");
    let got: Vec<_> = seen.iter().filter(|s| s.0 == state_key).collect();
    // bytes equal to the bus's, with the attachment's layout hash and sequence
    for (_, payload, attachment) in &got {
        let a = remote::Attachment::from_bytes(attachment.as_deref().unwrap()).unwrap();
        assert_eq!(a.layout_hash, RobotState::LAYOUT_HASH);
        assert_eq!(Some(payload), published.get(&a.sequence), "{}", a.sequence);
        let s: RobotState = remote::decode(payload, attachment.as_deref()).unwrap();
        assert_eq!(s.header.sequence, a.sequence);
        assert_eq!(s.header.timestamp_ns, a.timestamp_ns);
    }
    // at the limited rate: 100 Hz over the published span, within 10 % (the first message and
    // the ends of the span)
    let span_s = (last_ns - first_ns) as f64 * 1e-9;
    let rate = got.len() as f64 / span_s;
    assert!(
        (rate - 100.0).abs() < 10.0,
        "{} states in {span_s:.2} s: {rate:.1} Hz (published {k})",
        got.len()
    );
    // never a never-exported key, neither from the exporter nor past the access control
    for (key, _, _) in &seen {
        let topic = remote::topic_of_key(&name, key).unwrap_or(key);
        assert!(
            !remote::NEVER_EXPORTED.contains(&topic),
            "{key} left the host"
        );
    }
    let at_gateway = at_gateway.lock().unwrap().clone();
    let probe = remote::topic_key(&name, "probe");
    assert!(
        at_gateway.iter().any(|s| s.0 == probe),
        "the client's probe did not reach the gateway: {:?}",
        at_gateway.iter().map(|s| &s.0).collect::<Vec<_>>()
    );
    assert!(
        !at_gateway
            .iter()
            .any(|s| s.0 == remote::topic_key(&name, "ft/raw")),
        "a never-exported key came in"
    );
    // the bus's counts: every state read, a tenth of them sent
    let counts = gateway.counts();
    let (_, read, sent, failed) = counts.iter().find(|c| c.0 == "state").unwrap();
    assert!(*read >= k * 9 / 10, "{read} of {k}");
    assert_eq!(*failed, 0);
    assert!(*sent as usize >= got.len());
}

#[test]
fn the_cell_is_found_described_and_takes_a_hold_but_no_goal_unless_allowed() {
    let name = unique_cell("cmd");
    let port = free_port();
    // the supervisor (the receiver of a hold) and a tool watching the operator topic
    let supervisor = Cell::open(&name, Process::Supervisor).unwrap();
    let mut operator = supervisor.subscriber::<OperatorCommand>().unwrap();
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&plan(&name, port, false), &cell).unwrap();
    let remote = client(port);
    settle(&mut gateway);

    // the liveliness token lists the cell
    let tokens = remote
        .liveliness()
        .get(remote::ALL_CELLS)
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let mut cells = Vec::new();
    while let Ok(r) = tokens.recv() {
        if let Ok(s) = r.result() {
            cells.push(s.key_expr().as_str().to_string());
        }
    }
    assert!(cells.contains(&remote::liveliness_key(&name)), "{cells:?}");

    // @info
    let info = ask(&mut gateway, &remote, &remote::info_key(&name), None).unwrap();
    let v: serde_json::Value = serde_json::from_str(&info).unwrap();
    assert_eq!(v["cell"], name.as_str());
    assert_eq!(v["allow_commands"], false);
    assert_eq!(v["commands"], serde_json::json!(["operator"]));
    assert_eq!(v["ros"]["enabled"], false);
    let processes: Vec<&str> = v["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert!(
        processes.contains(&"supervisor") && processes.contains(&"gateway"),
        "{processes:?}"
    );
    let topics = v["topics"].as_array().unwrap();
    assert_eq!(
        topics.len(),
        bus::TOPICS.len() - remote::NEVER_EXPORTED.len()
    );
    let state = topics.iter().find(|t| t["name"] == "state").unwrap();
    assert_eq!(state["rate_hz"], 100.0);
    assert_eq!(
        state["layout_hash"],
        bus::format_hash(RobotState::LAYOUT_HASH).as_str()
    );
    assert!(topics.iter().all(|t| t["name"] != "robot/command"));

    // a hold: accepted, and on the bus's operator topic
    let hold = OperatorCommand {
        command: OperatorCommand::HOLD,
        ..OperatorCommand::default()
    };
    let key = remote::command_key(&name, "operator");
    let text = ask(&mut gateway, &remote, &key, command(&hold)).unwrap();
    assert_eq!(text, format!("hold sent to cell \"{name}\""));
    let got = operator.latest().unwrap().expect("the hold on the bus");
    assert_eq!(got.command, OperatorCommand::HOLD);
    assert!(got.header.is_valid() && got.header.sequence >= 1);

    // a resume and a goal: refused without allow_commands
    let resume = OperatorCommand {
        command: OperatorCommand::RESUME,
        ..OperatorCommand::default()
    };
    let e = ask(&mut gateway, &remote, &key, command(&resume)).unwrap_err();
    assert_eq!(e, gateway::commands::NOT_ALLOWED);
    let goal = Goal {
        kind: Goal::KIND_TARGET,
        x: UnitDualQuat::IDENTITY.to_array(),
        duration_s: 5.0,
        ..Goal::default()
    };
    let goal_key = remote::command_key(&name, "goal");
    let e = ask(&mut gateway, &remote, &goal_key, command(&goal)).unwrap_err();
    assert!(e.contains("allow_commands = false"), "{e}");
    assert_eq!(operator.latest().unwrap(), None, "nothing else entered");

    // another dqcell's layout, a short payload, no attachment
    let (bytes, attachment) = command(&hold).unwrap();
    let mut other = remote::Attachment::from_bytes(&attachment).unwrap();
    other.layout_hash ^= 1;
    let e = ask(
        &mut gateway,
        &remote,
        &key,
        Some((bytes.clone(), other.to_bytes().to_vec())),
    )
    .unwrap_err();
    assert!(
        e.contains("layout hash") && e.contains("operator refused"),
        "{e}"
    );
    let e = ask(
        &mut gateway,
        &remote,
        &key,
        Some((bytes[1..].to_vec(), attachment.clone())),
    )
    .unwrap_err();
    assert!(e.contains("payload bytes"), "{e}");
    let e = ask(&mut gateway, &remote, &key, Some((bytes, Vec::new()))).unwrap_err();
    assert!(e.contains("attachment"), "{e}");
    assert_eq!(operator.latest().unwrap(), None, "nothing entered");
}

#[test]
fn with_commands_allowed_a_goal_is_checked_as_cellctl_checks_it_then_sent() {
    let name = unique_cell("goal");
    let port = free_port();
    let admittance = Cell::open(&name, Process::Admittance).unwrap();
    let mut goals = admittance.subscriber::<Goal>().unwrap();
    let mut references = admittance.publisher::<CompliantReference>().unwrap();
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&plan(&name, port, true), &cell).unwrap();
    let remote = client(port);
    let at = |p: [f64; 3]| {
        let r = UnitQuat::exp(&Vec3::new(3.0, 0.0, 0.0).scale(0.5));
        UnitDualQuat::from_rotation_translation(&r, &Vec3::new(p[0], p[1], p[2])).to_array()
    };
    // the cell's desired pose now
    let mut r = CompliantReference {
        goal: at([0.3, 0.0, 0.6]),
        x: at([0.3, 0.0, 0.6]),
        ..CompliantReference::default()
    };
    references.publish_stamped(&mut r, true).unwrap();
    settle(&mut gateway);
    let key = remote::command_key(&name, "goal");
    let goal = |p: [f64; 3], d: f64| Goal {
        kind: Goal::KIND_TARGET,
        x: at(p),
        duration_s: d,
        ..Goal::default()
    };
    // outside the workspace box: cellctl goal's words
    let below = goal([0.0, 0.0, -0.52], 5.0);
    let local = cellconfig::commands::check_limits(
        &below.x,
        None,
        5.0,
        &SupervisorSection::default().goal_limits(),
        "[supervisor] of config/cell.toml",
    )
    .unwrap_err();
    let e = ask(&mut gateway, &remote, &key, command(&below)).unwrap_err();
    assert_eq!(e, local);
    // too fast from the desired pose now
    let e = ask(
        &mut gateway,
        &remote,
        &key,
        command(&goal([0.3, 0.5, 0.6], 1.0)),
    )
    .unwrap_err();
    assert!(e.contains("--duration 3.8 or more"), "{e}");
    assert_eq!(goals.latest().unwrap(), None);
    // within everything: sent, stamped by the gateway
    let ok = goal([0.3, 0.1, 0.6], 2.0);
    let text = ask(&mut gateway, &remote, &key, command(&ok)).unwrap();
    assert!(
        text.starts_with(&format!("goal sent to cell \"{name}\"")),
        "{text}"
    );
    let got = goals.latest().unwrap().expect("the goal on the bus");
    assert_eq!((got.x, got.duration_s), (ok.x, 2.0));
    assert!(got.header.is_valid() && got.header.timestamp_ns > 0);
}

/// Runs openssl with `args` in `dir`; false when it is not installed.
fn openssl(dir: &std::path::Path, args: &[&str]) -> bool {
    match std::process::Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
    {
        Ok(out) => {
            assert!(
                out.status.success(),
                "openssl {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            true
        }
        Err(_) => false,
    }
}

/// A test authority and two certificates it signed (the gateway's, a client's), in `dir`.
fn certificates(dir: &std::path::Path) -> bool {
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let mut ca = vec!["req", "-x509"];
    ca.extend(ec);
    ca.extend([
        "-keyout",
        "ca-key.pem",
        "-out",
        "ca.pem",
        "-days",
        "2",
        "-subj",
        "/CN=dqcell test authority",
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
    ]);
    if !openssl(dir, &ca) {
        return false;
    }
    std::fs::write(
        dir.join("ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n\
         keyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n",
    )
    .unwrap();
    for who in ["gateway", "client"] {
        let key = format!("{who}-key.pem");
        let csr = format!("{who}.csr");
        let pem = format!("{who}.pem");
        let mut req = vec!["req"];
        req.extend(ec);
        req.extend(["-keyout", &key, "-out", &csr, "-subj", "/CN=localhost"]);
        openssl(dir, &req);
        openssl(
            dir,
            &[
                "x509",
                "-req",
                "-in",
                &csr,
                "-CA",
                "ca.pem",
                "-CAkey",
                "ca-key.pem",
                "-CAcreateserial",
                "-out",
                &pem,
                "-days",
                "2",
                "-extfile",
                "ext",
            ],
        );
    }
    true
}

fn tls_client(
    port: u16,
    dir: &std::path::Path,
    with_certificate: bool,
) -> Result<zenoh::Session, remote::SessionError> {
    let mut c = remote::client_config(&format!("tls/127.0.0.1:{port}")).unwrap();
    let path = |f: &str| format!("\"{}\"", dir.join(f).display());
    c.insert_json5("transport/link/tls/root_ca_certificate", &path("ca.pem"))
        .unwrap();
    if with_certificate {
        c.insert_json5(
            "transport/link/tls/connect_certificate",
            &path("client.pem"),
        )
        .unwrap();
        c.insert_json5(
            "transport/link/tls/connect_private_key",
            &path("client-key.pem"),
        )
        .unwrap();
        // (Zenoh presents a client's certificate only with mutual TLS on its side too)
        c.insert_json5("transport/link/tls/enable_mtls", "true")
            .unwrap();
    }
    c.insert_json5("connect/timeout_ms", "1500").unwrap();
    remote::open(c)
}

fn tokens(session: &zenoh::Session) -> Vec<String> {
    let replies = session
        .liveliness()
        .get(remote::ALL_CELLS)
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let mut cells = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            cells.push(s.key_expr().as_str().to_string());
        }
    }
    cells
}

#[test]
fn over_tls_only_a_holder_of_a_certificate_of_the_authority_connects() {
    let dir = std::env::temp_dir().join(format!("dqcell-gw-tls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    if !certificates(&dir) {
        eprintln!("skipped: openssl is not installed (it makes the test's certificates)");
        return;
    }
    let name = unique_cell("tls");
    let port = free_port();
    let mut p = plan(&name, port, false);
    p.listen = vec![format!("tls/127.0.0.1:{port}")];
    let file = |f: &str| dir.join(f).display().to_string();
    p.tls = Some(gateway::TlsPlan {
        root_ca: file("ca.pem"),
        certificate: file("gateway.pem"),
        private_key: file("gateway-key.pem"),
    });
    let cell = Cell::open(&name, Process::Gateway).unwrap();
    let mut gateway = Gateway::open(&p, &cell).unwrap();
    let with = tls_client(port, &dir, true).unwrap();
    settle(&mut gateway);
    assert!(
        tokens(&with).contains(&remote::liveliness_key(&name)),
        "a client with a certificate sees the cell"
    );
    let info = ask(&mut gateway, &with, &remote::info_key(&name), None).unwrap();
    assert!(info.contains(&name), "{info}");
    // mutual TLS: without a certificate of the authority, no link (a client session that
    // reaches nothing does not open)
    let without = tls_client(port, &dir, false);
    assert!(
        matches!(&without, Err(remote::SessionError::Open(_))),
        "a client without a certificate reached the cell"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
