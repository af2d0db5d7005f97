//! Tuning a running cell (issue 18), against the cell's four real processes in lockstep with the
//! simulator:
//! - `cellctl gains` changes the admittance's gains while the arm is pushed and deflected: the
//!   change is acknowledged on `admittance/gains_in_force` (applied, from which cycle, the
//!   stored energy before and after), x_c does not jump, and the supervisor's passivity monitor
//!   does not stop the cell for the energy the stiffer spring stores; every refusal (not
//!   positive definite, not the running law, outside `[supervisor.gain_bounds]`) exits 2 with its
//!   reason and the running gains stay; no cell, or no admittance answering, exits 3;
//! - `servo/conditioning` carries the manipulability (position mode) and cond(M) and cond(M + D)
//!   (TAC, torque mode) at the joints it names, equal to the model's at those joints computed
//!   here with nalgebra's SVD;
//! - `cellctl admittance --replay` of a `cellctl record` of a push replays x_c to 1e-9 with the
//!   recording's own gains (before any loss of the recorder), and with other stiffnesses gives
//!   the deflections f / K.
//!
//! `cargo test -p e2e` does not build the binaries: `cargo build -p cell --bin dqcell` and
//! `cargo build -p cellctl` first (same profile and target folder).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::{
    AdmittanceGainsInForce, Cell, CompliantReference, InnerLoopConditioning, Process, SimPush,
};
use e2e::{Client, Processes, config, pose, unique};
use model::{MotorInertia, Robot, SerialChain};

fn cellctl_exe() -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let exe = me.parent().unwrap().parent().unwrap().join("cellctl");
    assert!(
        exe.is_file(),
        "{} is not built: `cargo build -p cellctl`",
        exe.display()
    );
    exe
}

fn cellctl(args: &[&str]) -> Output {
    Command::new(cellctl_exe())
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

struct Src;
impl model::DescriptionSource for Src {
    fn read(&mut self, path: &str) -> Result<String, String> {
        std::fs::read_to_string(path).map_err(|e| e.to_string())
    }
}

fn lwr() -> SerialChain {
    let path = e2e::repo().join("config/robots/lwr4plus.toml");
    match model::description::load(&mut Src, path.to_str().unwrap())
        .unwrap()
        .robot
    {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("lwr4plus.toml is a serial arm"),
    }
}

/// Starts the cell of `cfg` and waits until it runs and the servo tracks.
fn start(cfg: &PathBuf, name: &str) -> (Processes, Client) {
    let procs = Processes::start(cfg, name);
    let mut c = Client::open(name);
    c.until("running and tracking", Duration::from_secs(90), |c| {
        c.running && c.state.is_some_and(|s| s.mode == bus::RobotState::TRACKING)
    });
    (procs, c)
}

fn push(c: &mut Client, fx: f64, seconds: f64) {
    let mut p = SimPush {
        wrench: [fx, 0.0, 0.0, 0.0, 0.0, 0.0],
        duration_s: seconds,
        ..SimPush::default()
    };
    c.push.publish_stamped(&mut p, true).unwrap();
}

/// x_c's distance from x_d (m).
fn deflection(r: &CompliantReference) -> f64 {
    (pose(&r.x).translation() - pose(&r.goal).translation()).norm()
}

#[test]
fn a_live_gain_change_is_acknowledged_without_a_jump_and_refusals_keep_the_running_gains() {
    let name = unique("gains");
    let cfg = config(&name);
    let (mut procs, mut c) = start(&cfg, &name);
    // the running gains, as TOML for [admittance.law]
    let out = cellctl(&["gains", "--cell", &name, "--show"]);
    assert!(out.status.success(), "{out:?}");
    let shown = text(&out.stdout);
    assert!(
        shown.starts_with("[admittance.law]\nlaw = \"aclog\"\n")
            && shown.contains("stiffness_translation = [200.0, 200.0, 200.0]"),
        "{shown}"
    );
    // a push deflects x_c towards f / K = 10 / 200 = 5 cm
    push(&mut c, 10.0, 60.0);
    c.until("x_c deflected by 4.5 cm", Duration::from_secs(60), |c| {
        c.reference.is_some_and(|r| deflection(&r) > 0.045)
    });
    // every reference and gains answer from here on
    let cell = Cell::open(&name, Process::Client).unwrap();
    let mut refs = cell.subscriber::<CompliantReference>().unwrap();
    let mut answers = cell.subscriber::<AdmittanceGainsInForce>().unwrap();
    let mut seen: Vec<CompliantReference> = Vec::new();
    let mut acks: Vec<AdmittanceGainsInForce> = Vec::new();
    let mut child = Command::new(cellctl_exe())
        .args([
            "gains",
            "--cell",
            &name,
            "--stiffness-translation",
            "400,400,400",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let status = loop {
        refs.for_each(|r| seen.push(*r)).unwrap();
        answers.for_each(|a| acks.push(*a)).unwrap();
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < Duration::from_secs(20), "cellctl gains hangs");
        std::thread::sleep(Duration::from_millis(1));
    };
    let out = child.wait_with_output().unwrap();
    assert!(status.success(), "{}", text(&out.stderr));
    let said = text(&out.stdout);
    assert!(
        said.starts_with("gains applied on cell")
            && said.contains("stiffness_translation = [400.0, 400.0, 400.0]"),
        "{said}"
    );
    // the acknowledgement: applied, the new gains, from a cycle, the stored energy doubled (the
    // same deflection in a spring twice as stiff, at rest)
    let ack = acks
        .iter()
        .find(|a| a.outcome == AdmittanceGainsInForce::APPLIED)
        .unwrap_or_else(|| panic!("no applied answer in {acks:?}"));
    assert_eq!(ack.stiffness, [10.0, 10.0, 10.0, 400.0, 400.0, 400.0]);
    assert_eq!(ack.cause, 0);
    assert!(
        said.contains(&format!("from servo cycle {}", ack.cycle)),
        "{said}"
    );
    let ratio = ack.energy_after / ack.energy_before;
    assert!(
        ack.energy_before > 0.1 && (ratio - 2.0).abs() < 0.05,
        "E {} -> {} J",
        ack.energy_before,
        ack.energy_after
    );
    // no jump of x_c at the change: the step into the change cycle is as small as the law's
    // acceleration allows (about 0.5 (dK x / M) dt^2 = 1.3e-5 m), not the 2.5 cm a reset to
    // the new equilibrium would be
    let keep: Vec<&CompliantReference> = seen.iter().filter(|r| r.header.is_valid()).collect();
    let at = keep
        .iter()
        .position(|r| r.header.sequence == ack.cycle)
        .unwrap_or_else(|| panic!("the reference of cycle {} was not seen", ack.cycle));
    assert!(at >= 2 && at + 10 < keep.len(), "{at} of {}", keep.len());
    let p = |i: usize| pose(&keep[i].x).translation();
    // per admittance cycle (this client may have lost a reference on a loaded machine: a step
    // over several cycles is divided by their number)
    let dk = keep
        .windows(2)
        .map(|w| w[1].header.sequence - w[0].header.sequence)
        .min()
        .unwrap();
    let per_cycle = |i: usize| {
        let cycles = (keep[i].header.sequence - keep[i - 1].header.sequence) / dk;
        (p(i) - p(i - 1)).norm() / cycles.max(1) as f64
    };
    let before = per_cycle(at - 1);
    let jump = per_cycle(at);
    eprintln!(
        "x_c step a cycle before the change {before:.3e} m, into it {jump:.3e} m; E {:.4} -> \
         {:.4} J",
        ack.energy_before, ack.energy_after
    );
    assert!(jump < 1e-4, "x_c jumped {jump} m at the gain change");
    // and on: no faster than the damped spring's speed, dK x / B dt = 1.3e-4 m a cycle
    for i in at + 1..at + 10 {
        let step = per_cycle(i);
        assert!(step < 2e-4, "x_c stepped {step} m a cycle after the change");
    }
    // the stiffer spring pulls x_c in towards f / 400 = 2.5 cm and the cell runs on: the 0.25 J
    // the change stored (above the 0.1 J passivity threshold) was announced, not generated
    c.until("x_c at 2.6 cm", Duration::from_secs(60), |c| {
        c.reference.is_some_and(|r| deflection(&r) < 0.026)
    });
    assert!(c.running, "{:?}", c.last_status);
    // refusals: exit 2 and why, the running gains kept
    for (args, why) in [
        (
            vec!["--damping", "-1,10,10,150,150,150"],
            "not positive definite (damping",
        ),
        (
            vec!["--stiffness", "10,10,10,400,400,400"],
            "not for the running law (law aclog_only is not the running law, aclog",
        ),
        (
            vec!["--stiffness-translation", "400,400,50000"],
            "outside the supervisor's gain bounds (stiffness_translation[2] = 50000 is outside \
             [0.1, 20000])",
        ),
    ] {
        let mut a = vec!["gains", "--cell", name.as_str()];
        a.extend(args.iter().copied());
        let out = cellctl(&a);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(why) && err.contains("the running gains are kept"),
            "{args:?}: {err}"
        );
        let shown = text(&cellctl(&["gains", "--cell", &name, "--show"]).stdout);
        assert!(
            shown.contains("stiffness_translation = [400.0, 400.0, 400.0]")
                && shown.contains("damping = [10.0, 10.0, 10.0, 150.0, 150.0, 150.0]"),
            "{args:?}: {shown}"
        );
    }
    assert!(c.running, "{:?}", c.last_status);
    // bad input never reaches the cell
    let out = cellctl(&["gains", "--cell", &name, "--inertia", "1,2,3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--inertia"));
    // no such cell: 3; no admittance answering: 3
    let out = cellctl(&["gains", "--cell", "e2e-no-such-cell-18", "--show"]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    procs.kill("admittance");
    let out = cellctl(&[
        "gains",
        "--cell",
        &name,
        "--stiffness-translation",
        "300,300,300",
        "--timeout",
        "1s",
    ]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    assert!(
        text(&out.stderr).contains("no admittance"),
        "{}",
        text(&out.stderr)
    );
}

/// The first conditioning message of cell `name`.
fn conditioning(name: &str) -> InnerLoopConditioning {
    let cell = Cell::open(name, Process::Client).unwrap();
    let mut sub = cell.subscriber::<InnerLoopConditioning>().unwrap();
    let t = Instant::now();
    loop {
        if let Some(m) = sub.latest().unwrap() {
            return m;
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "no servo/conditioning"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn the_conditioning_on_the_bus_is_the_models_at_its_joints() {
    let chain = lwr();
    let mut data = model::ChainData::new(&chain);
    // position mode: the manipulability sqrt(det(J J^T)) of the geometric Jacobian, here the
    // product of its singular values by nalgebra's SVD
    let name = unique("cond-pos");
    let (_procs, _c) = start(&config(&name), &name);
    let m = conditioning(&name);
    assert_eq!(m.mode, bus::JointCommand::MODE_POSITION);
    assert_eq!((m.n, m.cond_mass, m.cond_model), (7, 0.0, 0.0));
    let q = &m.q[..7];
    let j = model::kinematics::geometric_jacobian(&chain, &mut data, q)
        .unwrap()
        .clone();
    let w: f64 = j.svd(false, false).singular_values.iter().product();
    eprintln!("manipulability on the bus {}, by SVD {w}", m.manipulability);
    assert!(w > 1e-3 && ((m.manipulability - w) / w).abs() < 1e-9);
    drop(_procs);

    // torque mode, TAC with ACD: cond(M(q)) by SVD, and cond(M + D) below it (Theorem 4.3)
    let name = unique("cond-tac");
    let cfg = config(&name);
    let tac = std::fs::read_to_string(&cfg).unwrap();
    let start_at = tac.find("[servo.inner]").unwrap();
    let end_at = tac.find("[servo.rt]").unwrap();
    let tac = format!(
        "{}[servo.inner]\ncontroller = \"tac\"\nkp = 25.0\nkd = 10.0\nki = 0.0\nalpha = 5.0\n\
         rate = 0.1\ninitial = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n\n{}",
        &tac[..start_at],
        &tac[end_at..]
    );
    std::fs::write(&cfg, tac).unwrap();
    let (_procs, _c) = start(&cfg, &name);
    let m = conditioning(&name);
    assert_eq!(m.mode, bus::JointCommand::MODE_TORQUE);
    assert_eq!(m.manipulability, 0.0);
    let mass = model::dynamics::mass_matrix(&chain, &mut data, &m.q[..7], MotorInertia::Exclude)
        .unwrap()
        .clone();
    let s = mass.svd(false, false).singular_values;
    let cond = s.max() / s.min();
    eprintln!(
        "cond(M) on the bus {}, by SVD {cond}; cond(M + D) {}",
        m.cond_mass, m.cond_model
    );
    assert!(cond > 100.0 && ((m.cond_mass - cond) / cond).abs() < 1e-9);
    assert!(m.cond_model >= 1.0 && m.cond_model < m.cond_mass);
}

/// A recording of a push on cell `name` into `path`: `cellctl record` of the replay's topics,
/// a 10 N push once it records.
fn record_push(c: &mut Client, name: &str, path: &Path) {
    let mut rec = Command::new(cellctl_exe())
        .args([
            "record",
            "--cell",
            name,
            "-o",
            path.to_str().unwrap(),
            "reference",
            "wrench",
            "state",
            "admittance/gains_in_force",
            "--for",
            "3s",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    push(c, 10.0, 2.0);
    let t = Instant::now();
    while rec.try_wait().unwrap().is_none() {
        assert!(t.elapsed() < Duration::from_secs(30), "record hangs");
        c.poll();
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The translation of a replay sample's x_c.
fn x_c_of(s: &serde_json::Value) -> dq::Vec3 {
    let a: Vec<f64> = s["x_c"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    pose(&a.try_into().unwrap()).translation()
}

fn replay(file: &Path, dir: &Path, gains: &[&str]) -> serde_json::Value {
    let mut a = vec![
        "admittance",
        "--replay",
        file.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ];
    a.extend_from_slice(gains);
    let out = cellctl(&a);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let png = std::fs::read(dir.join("replay.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    serde_json::from_slice(&std::fs::read(dir.join("replay.json")).unwrap()).unwrap()
}

#[test]
fn a_recording_of_a_lockstep_cell_replays_to_1e_9_and_through_other_stiffnesses() {
    let name = unique("replay");
    let cfg = config(&name);
    let (_procs, mut c) = start(&cfg, &name);
    let dir = cfg.parent().unwrap().to_path_buf();
    // the recorder may lose messages on a loaded machine (a stalled client's queue
    // overflows), the first ones too (then the recording starts in motion, and the replay's
    // start at rest is not the cell's); the replay is exact from a start at rest up to its first
    // loss: up to six recordings, until one holds a long enough stretch of the push that way
    let mut checked = false;
    for attempt in 0..6 {
        let file = dir.join(format!("push{attempt}.mcap"));
        record_push(&mut c, &name, &file);
        let v = replay(&file, &dir.join(format!("own{attempt}")), &[]);
        // the scenario's keys, and the replay's
        for key in ["law", "samples", "final", "rotation_travelled", "replay"] {
            assert!(v.get(key).is_some(), "{key} missing");
        }
        let r = &v["replay"];
        assert_eq!(v["law"], "aclog");
        assert_eq!(r["dt"].as_f64(), Some(0.002));
        let before = r["cycles_before_gap"].as_u64().unwrap() as usize;
        let samples = v["samples"].as_array().unwrap();
        let p0 = x_c_of(&samples[0]);
        let moved = samples[..before]
            .iter()
            .map(|s| (x_c_of(s) - p0).norm())
            .fold(0.0, f64::max);
        let d = r["max_translation_difference_before_gap"].as_f64().unwrap();
        eprintln!(
            "attempt {attempt}: {before} cycles before the first loss ({} lost), x_c moved \
             {moved:.4} m there, replayed within {d:.3e} m; over all {} cycles within {:.3e} m",
            r["gaps"],
            r["cycles"],
            r["max_translation_difference"].as_f64().unwrap()
        );
        let at_rest = r["started_at_rest"].as_bool().unwrap();
        if !at_rest {
            eprintln!(
                "attempt {attempt}: the recording starts in motion (its first messages lost)"
            );
            continue;
        }
        assert!(d <= 1e-9, "the replay differs by {d} m before any loss");
        if before >= 100 && moved > 1e-3 {
            checked = true;
            break;
        }
    }
    assert!(
        checked,
        "no recording held 100 cycles from rest into the push before the recorder's first loss"
    );
    // the same push through three stiffnesses: the deflection at the end of the push is about
    // f / K (the push lasts long enough to settle at 10 / K within a few per cent for these).
    // A loaded machine can cost the recorder a burst of messages (the replay then runs on
    // without them): up to three recordings, until one gives all three within 10 %
    let mut last_failure = String::new();
    let mut settled = false;
    for attempt in 0..3 {
        let file = dir.join(format!("push-long{attempt}.mcap"));
        let mut rec = Command::new(cellctl_exe())
            .args([
                "record",
                "--cell",
                &name,
                "-o",
                file.to_str().unwrap(),
                "reference",
                "wrench",
                "state",
                "admittance/gains_in_force",
                "--for",
                "4s",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(200));
        push(&mut c, 10.0, 6.0);
        rec.wait().unwrap();
        let mut failures = Vec::new();
        for k in ["400", "800", "1600"] {
            let v = replay(
                &file,
                &dir.join(format!("k{k}-{attempt}")),
                &["--stiffness-translation", &format!("{k},{k},{k}")],
            );
            let g = &v["replay"]["gains"];
            assert_eq!(
                g["stiffness_translation"][0].as_f64().unwrap().to_string(),
                k
            );
            let samples = v["samples"].as_array().unwrap();
            let p0 = x_c_of(&samples[0]);
            let deepest = samples
                .iter()
                .map(|s| (x_c_of(s) - p0).norm())
                .fold(0.0, f64::max);
            let expected = 10.0 / k.parse::<f64>().unwrap();
            eprintln!(
                "attempt {attempt}: K = {k}: deepest {deepest:.5} m, f / K = {expected:.5} m \
                 ({} lost)",
                v["replay"]["gaps"]
            );
            if (deepest - expected).abs() >= 0.1 * expected {
                failures.push(format!(
                    "K = {k}: x_c went {deepest} m deep, f / K = {expected} m ({} lost)",
                    v["replay"]["gaps"]
                ));
            }
        }
        // let the push end before the next recording
        std::thread::sleep(Duration::from_secs(3));
        if failures.is_empty() {
            settled = true;
            break;
        }
        last_failure = failures.join("; ");
    }
    assert!(
        settled,
        "three recordings, none replayed to f / K: {last_failure}"
    );
}
