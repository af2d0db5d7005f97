//! The log filter as `cell.log` writes it: `RUST_LOG`-style directives, checked when the
//! configuration is validated. `cell::logging` re-exports [`parse_filter`] and installs the
//! filter it returns.

use tracing_subscriber::EnvFilter;

/// `filter` as an `EnvFilter`, or why it is not one (an empty filter is refused: it would
/// silence everything but errors without saying so).
pub fn parse_filter(filter: &str) -> Result<EnvFilter, String> {
    if filter.trim().is_empty() {
        return Err("empty".into());
    }
    EnvFilter::builder()
        .parse(filter)
        .map_err(|e| e.to_string())
}
