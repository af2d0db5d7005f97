//! The description loader: every shipped file loads with the warnings it should have, and bad
//! files are refused with the file, the key and the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use common::{Strings, load, robots_dir};
use model::description::load as load_from;
use model::{DescriptionError, Robot};

fn lwr() -> String {
    std::fs::read_to_string(robots_dir().join("lwr4plus.toml")).unwrap()
}

/// Loads `text` as "arm.toml" and returns the error.
fn refuse(text: String) -> DescriptionError {
    let mut src = Strings(vec![("arm.toml", text)]);
    match load_from(&mut src, "arm.toml") {
        Ok(_) => panic!("loaded a bad description"),
        Err(e) => e,
    }
}

fn invalid_key(e: &DescriptionError) -> (&str, &str, &str) {
    match e {
        DescriptionError::Invalid { file, key, reason } => (file, key, reason),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn shipped_descriptions_load() {
    for (name, dof) in [
        ("lwr4plus.toml", 7),
        ("lbr4plus.toml", 7),
        ("bazar_right_arm.toml", 7),
        ("bazar.toml", 17),
    ] {
        let d = load(name);
        let n = match &d.robot {
            Robot::Serial(c) => c.dof(),
            Robot::BimanualMobile(b) => b.dof(),
        };
        assert_eq!(n, dof, "{name}");
    }
}

#[test]
fn lwr4plus_links_2_to_6_break_the_triangle_inequality_and_are_named() {
    let d = load("lwr4plus.toml");
    let keys: Vec<&str> = d.warnings.iter().map(|w| w.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "dynamics.inertia[1]",
            "dynamics.inertia[2]",
            "dynamics.inertia[3]",
            "dynamics.inertia[4]",
            "dynamics.inertia[5]"
        ]
    );
    assert!(d.warnings[0].message.contains("link 2"));
    assert!(
        d.warnings[0]
            .to_string()
            .starts_with("lwr4plus.toml: dynamics.inertia[1]: link 2")
    );
    // the LBR4+ tensors are consistent
    assert!(load("lbr4plus.toml").warnings.is_empty());
    // BAZAR's two arms warn from the arm file they include
    let b = load("bazar.toml");
    assert_eq!(b.warnings.len(), 10);
    assert!(b.warnings.iter().all(|w| w.file.ends_with("lwr4plus.toml")));
}

#[test]
fn wrong_lengths_are_refused() {
    let e = refuse(lwr().replace(
        "mass = [2.70, 2.70, 2.68, 2.68, 1.67, 1.57, 0.27]",
        "mass = [2.70, 2.70]",
    ));
    let (file, key, reason) = invalid_key(&e);
    assert_eq!((file, key), ("arm.toml", "dynamics.mass"));
    assert!(reason.contains("has 2 entries, expected 7"), "{reason}");
    let e = refuse(lwr().replace("a = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", "a = [0.0]"));
    assert_eq!(invalid_key(&e).1, "kinematics.a");
    let e = refuse(lwr().replace("translation = [0.0, 0.0, 0.078]", "translation = [0.078]"));
    assert_eq!(invalid_key(&e).1, "kinematics.tool.translation");
    let e = refuse(lwr().replace("  [0.0138, -0.0032, 0.1059],\n", ""));
    assert_eq!(invalid_key(&e).1, "dynamics.com");
}

#[test]
fn unknown_convention_is_refused() {
    let e = refuse(lwr().replace("convention = \"modified\"", "convention = \"craig\""));
    let (_, key, reason) = invalid_key(&e);
    assert_eq!(key, "kinematics.convention");
    assert!(reason.contains("\"craig\""));
}

#[test]
fn non_positive_mass_is_refused() {
    let e = refuse(lwr().replace(
        "mass = [2.70, 2.70, 2.68, 2.68",
        "mass = [2.70, 2.70, 2.68, -2.68",
    ));
    let (_, key, reason) = invalid_key(&e);
    assert_eq!(key, "dynamics.mass[3]");
    assert!(reason.contains("link 4"), "{reason}");
}

#[test]
fn non_symmetric_or_indefinite_tensors_are_refused() {
    let e = refuse(lwr().replace(
        "[[0.0848, -0.0000, 0.0001], [-0.0000, 0.0825, 0.0009]",
        "[[0.0848, -0.0100, 0.0001], [-0.0000, 0.0825, 0.0009]",
    ));
    let (_, key, reason) = invalid_key(&e);
    assert_eq!(key, "dynamics.inertia[0]");
    assert!(reason.contains("not symmetric"), "{reason}");
    let e = refuse(lwr().replace(
        "[[0.0062, -0.0001, 0.0003], [-0.0001, 0.0066, -0.0001], [0.0003, -0.0001, 0.0010]]",
        "[[0.0062, -0.0001, 0.0003], [-0.0001, 0.0066, -0.0001], [0.0003, -0.0001, -0.0010]]",
    ));
    let (_, key, reason) = invalid_key(&e);
    assert_eq!(key, "dynamics.inertia[6]");
    assert!(reason.contains("not positive definite"), "{reason}");
}

#[test]
fn limits_with_min_above_max_are_refused() {
    let e = refuse(lwr().replace(
        "position_min_deg = [-170.0, -120.0, -170.0",
        "position_min_deg = [-170.0, 130.0, -170.0",
    ));
    let (_, key, reason) = invalid_key(&e);
    assert_eq!(key, "limits.position_min[1]");
    assert!(reason.contains("joint 2"), "{reason}");
}

#[test]
fn both_units_or_unknown_keys_are_refused() {
    let e = refuse(lwr().replace(
        "alpha_deg =",
        "alpha = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nalpha_deg =",
    ));
    assert_eq!(invalid_key(&e).1, "kinematics.alpha");
    let e = refuse(lwr().replace("[limits]", "[limits]\ntorgue = [1.0]"));
    match e {
        DescriptionError::Syntax { file, message } => {
            assert_eq!(file, "arm.toml");
            assert!(message.contains("torgue"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let e = refuse(lwr().replace("mass = [2.70,", "mass = [\"heavy\","));
    assert!(matches!(e, DescriptionError::Syntax { .. }));
    let e = refuse(lwr().replace("kind = \"serial\"", "kind = \"tripod\""));
    assert_eq!(invalid_key(&e).1, "kind");
}

#[test]
fn missing_arm_file_is_reported_with_its_path() {
    let text = std::fs::read_to_string(robots_dir().join("bazar_right_arm.toml")).unwrap();
    let mut src = Strings(vec![("cell/right.toml", text)]);
    let e = load_from(&mut src, "cell/right.toml").unwrap_err();
    match e {
        DescriptionError::Unreadable { file, .. } => assert_eq!(file, "cell/lwr4plus.toml"),
        other => panic!("{other:?}"),
    }
}
