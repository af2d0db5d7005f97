//! Helpers shared by the rosview tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use model::{DescriptionSource, Robot, SerialChain};

/// Reads descriptions from the repository's `config/robots/`.
pub struct RepoRobots;

impl DescriptionSource for RepoRobots {
    fn read(&mut self, path: &str) -> Result<String, String> {
        let full = repo().join("config/robots").join(path);
        std::fs::read_to_string(&full).map_err(|e| format!("{}: {e}", full.display()))
    }
}

/// The repository's root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// This crate's fixtures directory.
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// The serial chain of `config/robots/<name>`.
pub fn chain(name: &str) -> SerialChain {
    match model::description::load(&mut RepoRobots, name)
        .unwrap_or_else(|e| panic!("{e}"))
        .robot
    {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("{name} is not a serial chain"),
    }
}

/// The reference fixture written by tools/reference/ros2_types.py.
pub fn reference() -> serde_json::Value {
    let path = fixtures().join("ros2_reference.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// Bytes from lowercase hex.
pub fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}
