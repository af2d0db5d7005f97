//! `cellctl list | echo | hz | stats | status | goal | push` against a real cell: the four
//! `dqcell` processes in lockstep with the simulator, under a cell name of this test's own.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, Goal, Process, SimPush};

fn cellctl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .args(args)
        .output()
        .unwrap()
}

/// Runs cellctl while `poll` reads what it sends, as the cell's loops do: a sample a
/// publisher sent stays readable only while the publisher lives.
fn cellctl_polling(args: &[&str], mut poll: impl FnMut()) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = std::thread::spawn(move || child.wait_with_output().unwrap());
    while !out.is_finished() {
        poll();
        std::thread::sleep(Duration::from_millis(1));
    }
    out.join().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `target/<profile>/dqcell`, beside this test's executable (`target/<profile>/deps/`).
fn dqcell() -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let exe = me.parent().unwrap().parent().unwrap().join("dqcell");
    assert!(
        exe.is_file(),
        "{} is not built: `cargo build -p cell --bin dqcell` (with the same CARGO_TARGET_DIR and \
         profile; `cargo test --workspace` builds it)",
        exe.display()
    );
    exe
}

/// The shipped configuration under the cell name `name`, in lockstep, with absolute paths.
fn config(name: &str) -> PathBuf {
    let cfg = repo().join("config");
    let text = std::fs::read_to_string(cfg.join("cell.toml"))
        .unwrap()
        .replace("name = \"lwr\"", &format!("name = \"{name}\""))
        .replace("lockstep = false", "lockstep = true")
        // a loaded test machine may stall a lockstep cycle: topics stale after 0.5 s here
        .replace("[supervisor]\n", "[supervisor]\ntopic_deadline_s = 0.5\n")
        // lockstep steps the simulator through the bus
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
    let dir = std::env::temp_dir().join(format!("cellctl-attach-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The cell's processes, its name and the processes' logs.
struct Processes(Vec<Child>, String, Vec<PathBuf>);

impl Processes {
    fn start(config: &PathBuf, name: &str) -> Processes {
        let exe = dqcell();
        let _ = Cell::remove_stale(name);
        let mut v = Vec::new();
        let mut logs = Vec::new();
        for role in ["supervisor", "sim", "servo", "admittance"] {
            // each process's log beside the configuration, shown when the test fails
            let log = config.with_file_name(format!("{role}.log"));
            v.push(
                Command::new(&exe)
                    .args([role, "--config"])
                    .arg(config)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(std::fs::File::create(&log).unwrap())
                    .spawn()
                    .unwrap(),
            );
            logs.push(log);
        }
        Processes(v, name.to_string(), logs)
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        if std::thread::panicking() {
            for log in &self.2 {
                let all = std::fs::read_to_string(log).unwrap_or_default();
                let lines: Vec<&str> = all.lines().collect();
                eprintln!("--- the last lines of {}:", log.display());
                for l in &lines[lines.len().saturating_sub(30)..] {
                    eprintln!("{l}");
                }
            }
        }
        for c in &mut self.0 {
            let _ = Command::new("kill")
                .args(["-INT", &c.id().to_string()])
                .status();
        }
        for c in &mut self.0 {
            let until = Instant::now() + Duration::from_secs(3);
            while Instant::now() < until && matches!(c.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = Cell::remove_stale(&self.1);
    }
}

fn wait_running(name: &str) {
    let cell = Cell::open(name, Process::Client).unwrap();
    let mut status = cell.subscriber::<CellStatus>().unwrap();
    let t = Instant::now();
    loop {
        if status
            .latest()
            .unwrap()
            .is_some_and(|s| s.state == CellStatus::RUNNING)
        {
            return;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "cell {name} not running after 60 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_cell_that_does_not_run_gives_exit_3_and_one_line() {
    let name = format!("ctl-none-{}", std::process::id());
    for args in [
        vec!["list", "--cell", &name],
        vec!["echo", "state", "--cell", &name],
        vec!["status", "--cell", &name],
        vec!["push", "--force", "1,0,0", "--for", "1s", "--cell", &name],
    ] {
        let out = cellctl(&args);
        assert_eq!(out.status.code(), Some(3), "{args:?}: {out:?}");
        let err = text(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(&format!("\"{name}\"")), "{err}");
        assert!(err.contains("dqcell up --config config/cell.toml"), "{err}");
        assert!(out.stdout.is_empty());
    }
    // a cell without a sim process (hardware): a push is refused, exit 2
    let servo = Cell::open(&name, Process::Servo).unwrap();
    let out = cellctl(&["push", "--force", "1,0,0", "--for", "1s", "--cell", &name]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(
        text(&out.stderr).contains("no sim process alive"),
        "{out:?}"
    );
    drop(servo);
    // bad input is refused before looking for the cell
    let out = cellctl(&["echo", "nope", "--cell", &name]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("robot/command"), "{out:?}");
}

#[test]
fn the_tools_attach_to_a_lockstep_cell() {
    let name = format!("ctl-{}", std::process::id());
    let cfg = config(&name);
    let _cell = Processes::start(&cfg, &name);
    wait_running(&name);

    // echo --json: 50 lines, every field, sequence numbers without gaps (at low load; the
    // state topic keeps 8 samples per subscriber, a few ms of the lockstep servo, so a
    // descheduled client may lose some: three tries)
    let mut gapless = false;
    for attempt in 0..3 {
        let out = cellctl(&["echo", "state", "--json", "--count", "50", "--cell", &name]);
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        let lines: Vec<serde_json::Value> = text(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 50);
        for l in &lines {
            for key in ["header", "n", "mode", "q", "qd", "tau", "pose", "cycle"] {
                assert!(l.get(key).is_some(), "{key} missing in {l}");
            }
            assert_eq!(l["pose"].as_array().unwrap().len(), 8);
            assert_eq!(l["header"]["valid"], 1);
        }
        let seq: Vec<u64> = lines
            .iter()
            .map(|l| l["header"]["sequence"].as_u64().unwrap())
            .collect();
        if seq.windows(2).all(|w| w[1] == w[0] + 1) {
            gapless = true;
            break;
        }
        eprintln!("attempt {attempt}: gaps in {seq:?}");
    }
    assert!(gapless, "echo lost samples in three tries");

    // status
    let out = cellctl(&["status", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let s = text(&out.stdout);
    assert!(s.lines().next().unwrap().contains(": running"), "{s}");
    assert!(s.contains("servo, admittance, sim"), "{s}");

    // goal: 5 m away is refused and nothing reaches the cell; a reachable one does
    let client = Cell::open(&name, Process::Client).unwrap();
    let mut goals = client.subscriber::<Goal>().unwrap();
    let config_arg = repo().join("config/cell.toml");
    let config_arg = config_arg.to_str().unwrap();
    // `cellctl goal --pose P --duration S`, every goal that reaches the cell meanwhile
    let mut goal = |pose: &str, duration: &str| {
        let mut got = Vec::new();
        let args = [
            "goal",
            "--pose",
            pose,
            "--duration",
            duration,
            "--config",
            config_arg,
            "--cell",
            &name,
        ];
        let out = cellctl_polling(&args, || {
            goals.for_each(|g| got.push(*g)).unwrap();
        });
        if out.status.code() != Some(0) {
            // a refused goal: nothing may arrive later either
            std::thread::sleep(Duration::from_millis(300));
            goals.for_each(|g| got.push(*g)).unwrap();
        }
        (out, got)
    };
    let (out, got) = goal("5,0,0,0,0,0", "5");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(
        text(&out.stderr).contains("beyond the robot's reach"),
        "{out:?}"
    );
    assert!(got.is_empty(), "a refused goal arrived");
    // a move too fast for the supervisor's speeds (0.55 m and 2.6 rad in 2 s from the start
    // pose) is refused too, naming the shortest duration
    let (out, got) = goal("0.3,0,0.7,3.14159,0,0", "2");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(
        text(&out.stderr).contains("speed limits") && text(&out.stderr).contains("--duration"),
        "{out:?}"
    );
    assert!(got.is_empty(), "a refused goal arrived");
    // 2 cm from the start pose (p = (-0.171, -0.454, 0.623) m, the rotation kept): sent
    let (out, got) = goal("-0.17,-0.45,0.60,1.49405,-1.95917,1.35165", "2");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].kind, Goal::KIND_TARGET);
    assert_eq!(got[0].duration_s, 2.0);

    // push: the sim process is alive, so it is sent
    let mut pushes = client.subscriber::<SimPush>().unwrap();
    let mut got = Vec::new();
    let out = cellctl_polling(
        &[
            "push", "--force", "5,0,-1", "--torque", "0,0.1,0", "--for", "200ms", "--cell", &name,
        ],
        || {
            pushes.for_each(|p| got.push(*p)).unwrap();
        },
    );
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert_eq!(got.len(), 1, "{out:?}");
    assert_eq!(got[0].wrench, [5.0, 0.0, -1.0, 0.0, 0.1, 0.0]);
    assert!((got[0].duration_s - 0.2).abs() < 1e-12);
    drop(pushes);
    drop(goals);
    drop(client);

    // list: every topic, with counts and a rate, and the four processes
    let out = cellctl(&["list", "--rate-window", "500ms", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let s = text(&out.stdout);
    for t in bus::TOPICS {
        let line = s
            .lines()
            .find(|l| l.split_whitespace().next() == Some(t.name))
            .unwrap_or_else(|| panic!("{} missing in\n{s}", t.name));
        assert!(line.contains(t.type_name), "{line}");
        assert!(line.ends_with("Hz"), "{line}");
    }
    let state = s.lines().find(|l| l.starts_with("state ")).unwrap();
    let cols: Vec<&str> = state.split_whitespace().collect();
    assert_eq!(cols[2], "1", "one publisher of state: {state}");
    let rate: f64 = cols[4].parse().unwrap();
    assert!(rate > 10.0, "the state topic is alive: {state}");
    let alive = s
        .lines()
        .find(|l| l.starts_with("processes alive:"))
        .unwrap();
    for p in ["servo", "admittance", "supervisor", "sim"] {
        assert!(alive.contains(&format!("{p} (pid ")), "{alive}");
    }
    assert!(alive.ends_with("(4)"), "{alive}");

    // hz and stats run and stop
    let out = cellctl(&["hz", "state", "--for", "1s", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(text(&out.stdout).contains("state: total"), "{out:?}");
    let out = cellctl(&["stats", "--json", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let v: serde_json::Value = serde_json::from_str(text(&out.stdout).trim()).unwrap();
    assert!(
        v.get("servo").is_some() && v.get("supervisor").is_some(),
        "{v}"
    );
    assert!(v["supervisor"]["cycles"].as_u64().unwrap() > 0, "{v}");

    // an operator's hold, resume and reset, and a tool validated before it is sent
    // (state, cause) and the whole status, for the message when it is not what was waited for
    // waits up to 10 s for `cellctl status --json` to show (state, cause) as `want` says; the
    // message has the last status in full
    let wait_status = |what: &str, want: &dyn Fn(u32, u32) -> bool| {
        let t = Instant::now();
        loop {
            let out = cellctl(&["status", "--json", "--cell", &name]);
            let s = text(&out.stdout);
            let v: serde_json::Value = serde_json::from_str(s.trim()).unwrap_or_default();
            let state = v["state"].as_u64().unwrap_or(99) as u32;
            let cause = v["cause"].as_u64().unwrap_or(0) as u32;
            if want(state, cause) {
                return;
            }
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "{what}: {s}{}",
                text(&out.stderr)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let out = cellctl(&["hold", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    wait_status("no operator hold", &|state, cause| {
        (state, cause) == (CellStatus::HOLDING, 800)
    });
    let out = cellctl(&["resume", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    wait_status("not running after resume", &|state, _| {
        state == CellStatus::RUNNING
    });
    let out = cellctl(&["reset", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let out = cellctl(&["tare", "--cell", &name]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(text(&out.stdout).contains("tare sent"), "{out:?}");
    let out = cellctl(&["tool", "--mass", "50", "--com", "0,0,0.05", "--cell", &name]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(text(&out.stderr).contains("--mass 50"), "{out:?}");
}
