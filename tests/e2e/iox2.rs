//! iceoryx2's own command-line tool on a running cell, unchanged (issue 10): `iox2 service list`
//! shows every service of the cell, and `iox2 service hz` on the robot state reports the servo's
//! 1 kHz within 5 %. The cell runs in real time with the shipped configuration (FRI and RDT on
//! loopback, its own name and ports). Skipped, with the reason printed, where `iox2` is not
//! installed (`.ci/run` installs it: `cargo install iceoryx2-cli --version 0.10.0 --locked`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{Cell, CellStatus, Process};

fn iox2() -> Option<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect())
        .unwrap_or_default();
    if let Some(h) = std::env::var_os("CARGO_HOME") {
        dirs.push(PathBuf::from(h).join("bin"));
    }
    if let Some(h) = std::env::var_os("HOME") {
        dirs.push(PathBuf::from(h).join(".cargo/bin"));
    }
    dirs.into_iter()
        .map(|d| d.join("iox2"))
        .find(|p| p.is_file())
}

fn config(name: &str) -> PathBuf {
    let cfg = e2e::repo().join("config");
    let text = e2e::with_ports(
        &std::fs::read_to_string(cfg.join("cell.toml")).unwrap(),
        e2e::free_ports(),
    )
    .replace("name = \"lwr\"", &format!("name = \"{name}\""))
    .replace(
        "robot = \"robots/",
        &format!("robot = \"{}/", cfg.join("robots").display()),
    )
    .replace(
        "wrench = \"wrench/",
        &format!("wrench = \"{}/", cfg.join("wrench").display()),
    );
    let dir = std::env::temp_dir().join(format!("dqcell-e2e-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

struct Processes(Vec<Child>, String);

impl Drop for Processes {
    fn drop(&mut self) {
        e2e::interrupt_and_wait(&mut self.0, Duration::from_secs(5));
        let _ = Cell::remove_stale(&self.1);
    }
}

#[test]
fn iox2_lists_every_service_of_the_cell_and_measures_the_servo_rate() {
    let Some(iox2) = iox2() else {
        eprintln!(
            "skipped: iox2 (iceoryx2-cli 0.10) is not installed here; \
             `cargo install iceoryx2-cli --version 0.10.0 --locked` installs it"
        );
        return;
    };
    let name = format!("e2e-iox2-{}", std::process::id());
    let cfg = config(&name);
    let mut p = Processes(Vec::new(), name.clone());
    for role in ["supervisor", "sim", "servo", "admittance"] {
        p.0.push(
            Command::new(e2e::dqcell())
                .args([role, "--config"])
                .arg(&cfg)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
    }
    let cell = Cell::open(&name, Process::Client).unwrap();
    let mut status = cell.subscriber::<CellStatus>().unwrap();
    let t = Instant::now();
    loop {
        if status
            .latest()
            .unwrap()
            .is_some_and(|s| s.state == CellStatus::RUNNING)
        {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "the cell never ran");
        std::thread::sleep(Duration::from_millis(20));
    }
    // every service of the cell, as iox2 lists them
    let out = Command::new(&iox2)
        .args(["service", "list"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let listed = String::from_utf8_lossy(&out.stdout);
    for t in bus::TOPICS {
        let service = format!("dqcell/{name}/{}", t.name);
        assert!(
            listed.contains(&format!("\"{service}\"")),
            "{service} not listed by iox2:\n{listed}"
        );
    }
    // the robot state's rate: the servo's 1 kHz within 5 %
    let out = Command::new(&iox2)
        .args([
            "service",
            "hz",
            &format!("dqcell/{name}/state"),
            "--window",
            "1000",
            "--timeout",
            "6",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let rates: Vec<f64> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("rate_hz:"))
        .filter_map(|v| v.trim().trim_end_matches(',').parse().ok())
        .collect();
    assert!(!rates.is_empty(), "no rate from iox2 service hz:\n{text}");
    let mut sorted = rates.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    eprintln!("iox2 service hz on the state: {rates:?}, median {median:.1} Hz");
    assert!(
        (median - 1000.0).abs() < 50.0,
        "iox2 measured the state at {median} Hz, the servo runs at 1000 Hz"
    );
}
