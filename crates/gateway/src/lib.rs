//! The gateway process's library (issue 17).

pub mod ros;
