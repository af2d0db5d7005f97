//! `cellctl admittance` end to end on the committed scenarios (E7, 5.5.4.5-6), and its refusals.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cellctl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cellctl"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn scenario(name: &str) -> Value {
    let path = format!("config/scenarios/{name}");
    let (code, out, err) = cellctl(&["admittance", "--scenario", &path]);
    assert_eq!(code, 0, "{name}: {err}");
    serde_json::from_str(out.trim()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn angle(x: &Value) -> f64 {
    let x: Vec<f64> = x.as_array().unwrap().iter().map(f).collect();
    2.0 * (x[1] * x[1] + x[2] * x[2] + x[3] * x[3]).sqrt().atan2(x[0])
}

const PI: f64 = std::f64::consts::PI;

#[test]
fn output_has_the_documented_keys() {
    let v = scenario("e7_rotation_switched.toml");
    assert_eq!(v["law"], "aclog");
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 7);
    for s in samples.iter().chain([&v["final"]]) {
        for k in ["t", "x_cd", "zeta", "error_norm", "energy"] {
            assert!(s.get(k).is_some(), "missing {k}");
        }
        assert_eq!(s["x_cd"].as_array().unwrap().len(), 8);
        assert_eq!(s["zeta"].as_array().unwrap().len(), 6);
    }
    assert!((f(&samples[0]["t"]) - 0.5).abs() < 1e-12);
    assert!((f(&v["final"]["t"]) - 30.0).abs() < 1e-9);
    // the stored energy never increases in free motion
    let e: Vec<f64> = samples.iter().map(|s| f(&s["energy"])).collect();
    assert!(e.windows(2).all(|w| w[1] <= w[0] + 1e-12), "{e:?}");
}

#[test]
fn e7_unwinding() {
    let a = f(&scenario("e7_rotation_switched.toml")["rotation_travelled"]);
    let b = f(&scenario("e7_rotation_unswitched.toml")["rotation_travelled"]);
    assert!((a - 0.2).abs() < 0.01, "switched: {a}");
    assert!((b - (2.0 * PI - 0.2)).abs() < 0.05, "unswitched: {b}");
    let c = scenario("e7_translation_switched.toml");
    let d = scenario("e7_translation_unswitched.toml");
    assert!(f(&c["rotation_travelled"]) < 1e-9);
    assert!((f(&d["rotation_travelled"]) - 2.0 * PI).abs() < 0.05);
    // error_norm is not switched: the switched run ends at x_cd = -1, an angle of 2 pi
    assert!((f(&c["final"]["error_norm"]) - 2.0 * PI).abs() < 1e-2);
}

#[test]
fn topological_obstruction() {
    let trapped = scenario("obstruction_acim_pi.toml");
    for s in trapped["samples"].as_array().unwrap() {
        assert!(
            (f(&s["error_norm"]) - PI).abs() < 1e-12,
            "ACIm's error stays at pi"
        );
    }
    let free = scenario("obstruction_aclog_pi.toml");
    assert!(f(&free["final"]["error_norm"]) < 1e-3);
    let w = scenario("obstruction_acim_pi_wrench.toml");
    assert!(
        (angle(&w["final"]["x_cd"]) - PI).abs() < 1e-9,
        "rotation unchanged"
    );
    let z: f64 = w["final"]["zeta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| f(v).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(z < 1e-3, "translation settled");
    let wl = scenario("obstruction_aclog_pi_wrench.toml");
    let a = angle(&wl["final"]["x_cd"]);
    assert!(a.min(2.0 * PI - a) < 2e-3);
    // near pi, ACIm is slower: compare the error at 10 s
    let at10 = |v: &Value| {
        v["samples"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| (f(&s["t"]) - 10.0).abs() < 1e-9)
            .map(|s| f(&s["error_norm"]))
            .unwrap()
    };
    let im = at10(&scenario("near_pi_acim.toml"));
    let log = at10(&scenario("near_pi_aclog.toml"));
    assert!(im > 3.0 * log, "at 10 s: ACIm {im}, ACLog {log}");
}

fn write(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("cellctl-admittance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

fn base() -> String {
    std::fs::read_to_string(repo().join("config/scenarios/e7_rotation_switched.toml")).unwrap()
}

#[test]
fn refusals_name_the_key_in_one_line_and_exit_2() {
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "law",
            base().replace("law = \"aclog\"", "law = \"pid\""),
            "law: unknown law",
        ),
        (
            "missing",
            base().replace(
                "stiffness_rotation = [[80, 0, 0], [0, 80, 0], [0, 0, 80]]\n",
                "",
            ),
            "stiffness_rotation: missing",
        ),
        (
            "extra",
            base().replace("dt = 0.001", "dt = 0.001\ngain = 3"),
            "gain",
        ),
        (
            "extra for law",
            base().replace("law = \"aclog\"", "law = \"acim\""),
            "switch: not a key",
        ),
        (
            "size",
            base().replace(
                "stiffness_rotation = [[80, 0, 0], [0, 80, 0], [0, 0, 80]]",
                "stiffness_rotation = [[80, 0], [0, 80]]",
            ),
            "stiffness_rotation:",
        ),
        (
            "unit",
            base().replace("x_cd = [", "x_cd = [0.5, "),
            "initial.x_cd",
        ),
        (
            "unit2",
            base().replace("x_cd = [-0.9950041652780258", "x_cd = [-0.5"),
            "initial.x_cd: not a unit",
        ),
        (
            "gain",
            base().replace(
                "stiffness_translation = [[80, 0, 0]",
                "stiffness_translation = [[-80, 0, 0]",
            ),
            "stiffness_translation: the matrix is not positive definite",
        ),
        ("dt", base().replace("dt = 0.001", "dt = -0.001"), "dt:"),
        (
            "sample",
            base().replace("sample_times = [", "sample_times = [99.0, "),
            "sample_times[0]",
        ),
    ];
    for (what, text, needle) in cases {
        let path = write(&format!("{}.toml", what.replace(' ', "_")), &text);
        let (code, out, err) = cellctl(&["admittance", "--scenario", &path]);
        assert_eq!(code, 2, "{what}: {err}");
        assert!(out.is_empty(), "{what}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
        assert!(err.contains(needle), "{what}: {err}");
    }
}

#[test]
fn csv_wrench_profiles_are_interpolated() {
    let csv = write(
        "push.csv",
        "t,fx,fy,fz,mx,my,mz\n0,0,0,0,0,0,0\n1,10,0,0,0,0,0\n2,10,0,0,0,0,0\n",
    );
    let text = base().replace("duration = 30.0", "duration = 3.0").replace(
        "sample_times = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0]",
        "sample_times = [3.0]",
    ) + &format!(
        "\n[wrench]\ncsv = \"{}\"\n",
        std::path::Path::new(&csv)
            .file_name()
            .unwrap()
            .to_string_lossy()
    );
    let path = write("csv.toml", &text);
    let (code, out, err) = cellctl(&["admittance", "--scenario", &path]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    // a force of +10 N along x pushes x_cd's translation to -f/K'_p after the transient
    let x: Vec<f64> = v["final"]["x_cd"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    // p = 2 D r^*; r is near -1 here (the switched run from the hemisphere of -1 ends at -1)
    let r = nalgebra::Vector4::new(x[0], x[1], x[2], x[3]);
    let d = nalgebra::Vector4::new(x[4], x[5], x[6], x[7]);
    let px = 2.0 * (d[1] * r[0] - d[0] * r[1] - d[2] * r[3] + d[3] * r[2]);
    assert!(px < -0.02, "pushed along -x: {px}");
    let bad = write("bad.csv", "t,fx\n0,1\n");
    let text = base()
        + &format!(
            "\n[wrench]\ncsv = \"{}\"\n",
            std::path::Path::new(&bad)
                .file_name()
                .unwrap()
                .to_string_lossy()
        );
    let path = write("badcsv.toml", &text);
    let (code, _, err) = cellctl(&["admittance", "--scenario", &path]);
    assert_eq!(code, 2);
    assert!(err.contains("wrench.csv"), "{err}");
}
