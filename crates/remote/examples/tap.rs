//! Prints every sample a Zenoh session sees on a key expression, one line each:
//! `<key> <sequence> <timestamp_ns> <payload as hex>` (sequence and timestamp from the dqcell
//! attachment, `- -` without one). For looking at what a gateway puts on the network, whatever the key: the end-to-end
//! test of issue 17 runs it in another network namespace to check that the native view carries
//! the bus's exact bytes and that no never-exported key ever shows up.
//!
//!     cargo run -p remote --example tap -- tcp/HOST:7447 'dqcell/**' 5
//!
//! Arguments: the endpoint (or a Zenoh configuration file), the key expression (default `**`),
//! how many seconds to listen (default 5). Exit status 2 on bad arguments, 1 when Zenoh fails.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use zenoh::Wait;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(remote) = args.first() else {
        eprintln!("usage: tap ENDPOINT|CONFIG [KEY_EXPRESSION] [SECONDS]");
        return ExitCode::from(2);
    };
    let key = args.get(1).map_or("**", String::as_str);
    let seconds: f64 = match args.get(2).map(|s| s.parse::<f64>()) {
        None => 5.0,
        Some(Ok(s)) if s.is_finite() && s > 0.0 => s,
        Some(_) => {
            eprintln!("tap: SECONDS must be a positive number");
            return ExitCode::from(2);
        }
    };
    let config = match remote::client_config(remote) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("tap: {e}");
            return ExitCode::from(2);
        }
    };
    let session = match remote::open(config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("tap: {e}");
            return ExitCode::from(1);
        }
    };
    let subscriber = match session.declare_subscriber(key).wait() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("tap: cannot subscribe to \"{key}\": {e}");
            return ExitCode::from(1);
        }
    };
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let mut out = std::io::stdout().lock();
    while let Some(left) = until.checked_duration_since(Instant::now()) {
        let Ok(Some(sample)) = subscriber.recv_timeout(left) else {
            continue;
        };
        let stamp = sample
            .attachment()
            .and_then(|a| remote::Attachment::from_bytes(&a.to_bytes()))
            .map_or_else(
                || "- -".to_owned(),
                |a| format!("{} {}", a.sequence, a.timestamp_ns),
            );
        let hex: String = sample
            .payload()
            .to_bytes()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        if writeln!(out, "{} {stamp} {hex}", sample.key_expr()).is_err() {
            break;
        }
    }
    let _ = out.flush();
    ExitCode::SUCCESS
}
