//! Helpers shared by the model tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use model::{Description, DescriptionSource};
use nalgebra::DMatrix;

/// Reads descriptions from the repository's `config/robots/`.
pub struct RepoRobots;

impl DescriptionSource for RepoRobots {
    fn read(&mut self, path: &str) -> Result<String, String> {
        let full = robots_dir().join(path);
        std::fs::read_to_string(&full).map_err(|e| format!("{}: {e}", full.display()))
    }
}

/// Descriptions given as strings, by name.
pub struct Strings(pub Vec<(&'static str, String)>);

impl DescriptionSource for Strings {
    fn read(&mut self, path: &str) -> Result<String, String> {
        self.0
            .iter()
            .find(|(n, _)| *n == path)
            .map(|(_, t)| t.clone())
            .ok_or_else(|| "no such file".to_string())
    }
}

pub fn robots_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/robots")
}

pub fn load(name: &str) -> Description {
    model::description::load(&mut RepoRobots, name).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest `|a - b| / max(1, |b|)`.
pub fn vector_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "length");
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = (x - y).abs() / y.abs().max(1.0);
            if d.is_nan() { f64::INFINITY } else { d }
        })
        .fold(0.0, f64::max)
}

pub fn matrix_err(a: &DMatrix<f64>, b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.nrows(), b.len(), "rows");
    let mut worst: f64 = 0.0;
    for (i, row) in b.iter().enumerate() {
        assert_eq!(a.ncols(), row.len(), "columns");
        for (j, y) in row.iter().enumerate() {
            let d = (a[(i, j)] - y).abs() / y.abs().max(1.0);
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    worst
}
