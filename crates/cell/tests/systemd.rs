//! systemd: the units under `config/systemd/` pass `systemd-analyze verify`, and a process
//! speaks the notify protocol: `READY=1` once its first cycle ran, `WATCHDOG=1` from its loop
//! at least three times per `WatchdogSec`, `STOPPING=1` when it stops (against a fake
//! `NOTIFY_SOCKET`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn the_units_pass_systemd_analyze_verify() {
    let Ok(out) = Command::new("systemd-analyze").arg("--version").output() else {
        eprintln!("skipped: systemd-analyze is not installed on this machine");
        return;
    };
    assert!(out.status.success());
    let dir = std::env::temp_dir().join(format!("dqcell-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut units = Vec::new();
    for e in std::fs::read_dir(repo().join("config/systemd")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_owned();
        // the installed path does not exist here: point ExecStart at the built binary
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("/opt/dqcell/bin/dqcell", env!("CARGO_BIN_EXE_dqcell"));
        let to = dir.join(&name);
        std::fs::write(&to, text).unwrap();
        units.push(to);
    }
    assert_eq!(units.len(), 6, "five services and the target");
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(&units)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // systemd-analyze exits 0 even when it ignores a line it cannot parse: any output fails
    assert!(out.status.success() && text.trim().is_empty(), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_process_sends_ready_after_its_first_cycle_then_watchdog_from_its_loop() {
    let dir = std::env::temp_dir().join(format!("dqcell-notify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let socket_path = dir.join("notify.sock");
    let _ = std::fs::remove_file(&socket_path);
    let socket = UnixDatagram::bind(&socket_path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let cell = format!("notify-{}", std::process::id());
    let mut child = Command::new(env!("CARGO_BIN_EXE_dqcell"))
        .args(["supervisor", "--config"])
        .arg(repo().join("config/cell.toml"))
        .args(["--cell", &cell])
        .env("NOTIFY_SOCKET", &socket_path)
        .env("WATCHDOG_USEC", "300000")
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut got: Vec<(Instant, String)> = Vec::new();
    let start = Instant::now();
    let mut buf = [0u8; 256];
    while start.elapsed() < Duration::from_secs(15) {
        if let Ok(n) = socket.recv(&mut buf) {
            got.push((
                Instant::now(),
                String::from_utf8_lossy(&buf[..n]).into_owned(),
            ));
        }
        let watchdogs = got.iter().filter(|m| m.1.contains("WATCHDOG=1")).count();
        if watchdogs >= 6 {
            break;
        }
    }
    // stop it the way systemd does (KillSignal=SIGINT)
    let pid = rustix::process::Pid::from_raw(child.id() as i32).unwrap();
    rustix::process::kill_process(pid, rustix::process::Signal::INT).unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        if let Ok(n) = socket.recv(&mut buf) {
            got.push((
                Instant::now(),
                String::from_utf8_lossy(&buf[..n]).into_owned(),
            ));
        }
        if matches!(child.try_wait(), Ok(Some(_))) {
            break;
        }
    }
    let status = child.wait().unwrap();
    let _ = bus::Cell::remove_stale(&cell);
    let _ = std::fs::remove_dir_all(&dir);
    let texts: Vec<&str> = got.iter().map(|m| m.1.trim()).collect();
    assert_eq!(texts.first(), Some(&"READY=1"), "{texts:?}");
    assert_eq!(
        texts.iter().filter(|t| **t == "READY=1").count(),
        1,
        "{texts:?}"
    );
    let times: Vec<Instant> = got
        .iter()
        .filter(|m| m.1.contains("WATCHDOG=1"))
        .map(|m| m.0)
        .collect();
    assert!(times.len() >= 6, "{texts:?}");
    for w in times.windows(2) {
        // at a third of WatchdogSec (100 ms), never near the 300 ms deadline
        assert!(
            w[1] - w[0] < Duration::from_millis(250),
            "{:?}",
            w[1] - w[0]
        );
    }
    assert_eq!(texts.last(), Some(&"STOPPING=1"), "{texts:?}");
    assert!(status.success(), "{status}");
}
