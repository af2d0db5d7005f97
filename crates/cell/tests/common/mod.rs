//! What the cell's integration tests share: the shipped LWR4+ description, loaded from disk.
#![allow(clippy::unwrap_used, clippy::panic, dead_code)]

use model::{Robot, SerialChain};

struct Src;
impl model::DescriptionSource for Src {
    fn read(&mut self, path: &str) -> Result<String, String> {
        std::fs::read_to_string(path).map_err(|e| e.to_string())
    }
}

/// The LWR4+ of `config/robots/lwr4plus.toml`.
pub fn lwr() -> SerialChain {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/robots/lwr4plus.toml"
    );
    match model::description::load(&mut Src, path).unwrap().robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("lwr4plus.toml is a serial arm"),
    }
}

/// The start joints of the cores' closed-loop tests: the arm bent, away from every limit.
pub const Q0: [f64; 7] = [
    0.0,
    0.5,
    core::f64::consts::FRAC_PI_2,
    -core::f64::consts::FRAC_PI_2,
    0.0,
    0.6,
    0.0,
];

/// The admittance law of the cores' closed-loop tests: ACLog with K = 200 N/m (f / K = 5 cm
/// under 10 N).
pub const LAW: cell::admittance::AdmittanceLaw = cell::admittance::AdmittanceLaw::Aclog {
    inertia: [1.5; 6],
    damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
    stiffness_rotation: [10.0; 3],
    stiffness_translation: [200.0; 3],
};
