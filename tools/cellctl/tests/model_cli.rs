//! `cellctl model` end to end: the binary, real description files, JSON out, exit codes.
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

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn fixture() -> Value {
    let text =
        std::fs::read_to_string(repo().join("crates/model/tests/fixtures/model_reference.json"))
            .unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn arm_keys_and_values_match_the_references() {
    let fx = fixture();
    let s = &fx["robots"]["lwr4plus.toml"]["samples"][3];
    let (q, qd, qdd) = (nums(&s["q"]), nums(&s["qd"]), nums(&s["qdd"]));
    let (code, out, err) = cellctl(&[
        "model",
        "--robot",
        "config/robots/lwr4plus.toml",
        "--q",
        &join(&q),
        "--qd",
        &join(&qd),
        "--qdd",
        &join(&qdd),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: config/robots/lwr4plus.toml: dynamics.inertia[1]"),
        "{err}"
    );
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    for key in [
        "pose",
        "pose_jacobian",
        "mass_matrix",
        "gravity",
        "condition_number",
        "pose_jacobian_derivative",
        "coriolis",
        "inverse_dynamics",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let close = |a: &Value, b: &Value| {
        let (a, b): (Vec<f64>, Vec<f64>) = match a {
            Value::Array(x) if x.first().is_some_and(Value::is_array) => (
                x.iter().flat_map(nums).collect(),
                b.as_array().unwrap().iter().flat_map(nums).collect(),
            ),
            _ => (nums(a), nums(b)),
        };
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(&b)
            .all(|(x, y)| (x - y).abs() <= 1e-8 * y.abs().max(1.0))
    };
    for (ours, theirs) in [
        ("pose", "pose"),
        ("pose_jacobian", "pose_jacobian"),
        ("pose_jacobian_derivative", "pose_jacobian_derivative"),
        ("mass_matrix", "mass_matrix"),
        ("gravity", "gravity"),
        ("coriolis", "coriolis"),
        ("inverse_dynamics", "inverse_dynamics"),
    ] {
        assert!(
            close(&v[ours], &s[theirs]),
            "{ours} differs from the reference"
        );
    }
    assert_eq!(v["pose_jacobian"].as_array().unwrap().len(), 8);
}

#[test]
fn bazar_prints_the_whole_body_keys() {
    let zeros = vec![0.0; 17];
    let (code, out, _) = cellctl(&[
        "model",
        "--robot",
        "config/robots/bazar.toml",
        "--q",
        &join(&zeros),
        "--quiet",
    ]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    for key in [
        "absolute_pose",
        "absolute_jacobian",
        "relative_pose",
        "relative_jacobian",
        "right_pose",
        "left_pose",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let ja = v["absolute_jacobian"].as_array().unwrap();
    assert_eq!((ja.len(), ja[0].as_array().unwrap().len()), (8, 17));
    let jr = v["relative_jacobian"].as_array().unwrap();
    assert!(jr.iter().all(|row| {
        row.as_array().unwrap()[..3]
            .iter()
            .all(|x| x.as_f64() == Some(0.0))
    }));
}

#[test]
fn bad_numbers_and_counts_exit_2_with_one_line() {
    for (args, needle) in [
        (vec!["--q", "0,0,0"], "expected 7 values"),
        (vec!["--q", "0,0,0,x,0,0,0"], "\"x\" is not a number"),
        (vec!["--q", "0,0,0,NaN,0,0,0"], "not a finite number"),
        (
            vec!["--q", "0,0,0,0,0,0,0", "--qd", "1,2"],
            "--qd: expected 7",
        ),
        (
            vec!["--q", "0,0,0,0,0,0,0", "--qdd", "1,2,3,4,5,6,7"],
            "--qdd needs --qd",
        ),
    ] {
        let mut a = vec!["model", "--robot", "config/robots/lwr4plus.toml", "--quiet"];
        a.extend(args);
        let (code, out, err) = cellctl(&a);
        assert_eq!(code, 2, "{a:?}");
        assert!(out.is_empty());
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{err}");
    }
    let (code, _, err) = cellctl(&["model", "--robot", "config/robots/none.toml", "--q", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("config/robots/none.toml"));
}
