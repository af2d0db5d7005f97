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
