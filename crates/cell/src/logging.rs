//! The cell's logs: one `tracing` subscriber for every process, writing to standard error.
//!
//! The filter is a `RUST_LOG`-style list of directives (`info`, `cell=debug`,
//! `warn,cell::runtime=trace`), taken from the first of: the `--log` option, the `RUST_LOG`
//! environment variable (empty counts as unset), `cell.log` in the configuration, `"info"`
//! ([`choose_filter`]). The format follows where standard error goes ([`choose_format`]):
//!
//! - a terminal: compact, with colours (unless `NO_COLOR` is set) and a short time (UTC,
//!   `HH:MM:SS.mmm`);
//! - the journal (systemd's `JOURNAL_STREAM` names standard error): no colours, no time (the
//!   journal stamps each line), the level as a word first, after a `<N>` syslog priority prefix
//!   that journald takes off and keeps as the line's priority (`journalctl -p warning`);
//! - anything else (a pipe, a file, a test): no colours, an RFC 3339 UTC time first.
//!
//! [`choose_filter`] and [`choose_format`] are pure; [`init`] reads the environment and
//! installs the subscriber.

use std::fmt;
use std::io::IsTerminal;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::FormatTime;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// The filter when neither `--log`, `RUST_LOG` nor `cell.log` gives one.
pub const DEFAULT_FILTER: &str = "info";

/// Where the filter in force came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterSource {
    /// The `--log` option.
    Flag,
    /// The `RUST_LOG` environment variable.
    Env,
    /// `log` in the configuration's `[cell]`.
    Config,
    /// [`DEFAULT_FILTER`].
    Default,
}

impl fmt::Display for FilterSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FilterSource::Flag => "--log",
            FilterSource::Env => "RUST_LOG",
            FilterSource::Config => "cell.log",
            FilterSource::Default => "the default log filter",
        })
    }
}

/// The filter in force: the first of `flag`, `env` (an empty or blank `RUST_LOG` counts as
/// unset, as it does for `tracing-subscriber`), `config`, else [`DEFAULT_FILTER`].
#[must_use]
pub fn choose_filter<'a>(
    flag: Option<&'a str>,
    env: Option<&'a str>,
    config: Option<&'a str>,
) -> (&'a str, FilterSource) {
    if let Some(f) = flag {
        (f, FilterSource::Flag)
    } else if let Some(e) = env.filter(|e| !e.trim().is_empty()) {
        (e, FilterSource::Env)
    } else if let Some(c) = config {
        (c, FilterSource::Config)
    } else {
        (DEFAULT_FILTER, FilterSource::Default)
    }
}

/// A log filter that is not a list of directives: the filter, where it came from and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogFilterError {
    /// The refused filter, as given.
    pub filter: String,
    /// Where it came from.
    pub source: FilterSource,
    /// What the parser said.
    pub reason: String,
}

impl fmt::Display for LogFilterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} \"{}\": not a log filter ({}); give directives such as \"info\", \
             \"cell=debug\" or \"warn,cell::runtime=trace\"",
            self.source, self.filter, self.reason
        )
    }
}

impl std::error::Error for LogFilterError {}

// `cell.log` is validated with the configuration by the same parse (`cellconfig`); its path
// here stays.
pub use cellconfig::logging::parse_filter;

/// The format of the lines, chosen by where standard error goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// A terminal: compact, colours, a short time.
    Terminal,
    /// systemd's journal: a syslog priority prefix, the level as a word, no time, no colours.
    Journal,
    /// A pipe or a file: an RFC 3339 time, no colours.
    Plain,
}

/// The format: [`LogFormat::Journal`] when `journal_stream` (systemd's `JOURNAL_STREAM`,
/// `device:inode`) is set and names standard error (`stderr_id`, its device and inode; when
/// unknown, the variable alone decides), else [`LogFormat::Terminal`] when standard error is a
/// terminal, else [`LogFormat::Plain`].
#[must_use]
pub fn choose_format(
    stderr_is_terminal: bool,
    journal_stream: Option<&str>,
    stderr_id: Option<(u64, u64)>,
) -> LogFormat {
    let journal = match (journal_stream, stderr_id) {
        (Some(s), Some((dev, ino))) => s.trim() == format!("{dev}:{ino}"),
        (Some(s), None) => !s.trim().is_empty(),
        (None, _) => false,
    };
    if journal {
        LogFormat::Journal
    } else if stderr_is_terminal {
        LogFormat::Terminal
    } else {
        LogFormat::Plain
    }
}

/// Standard error's device and inode, to compare with `JOURNAL_STREAM`.
fn stderr_id() -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self/fd/2")
        .ok()
        .map(|m| (m.dev(), m.ino()))
}

/// The format for this process's standard error.
#[must_use]
pub fn current_format() -> LogFormat {
    choose_format(
        std::io::stderr().is_terminal(),
        std::env::var("JOURNAL_STREAM").ok().as_deref(),
        stderr_id(),
    )
}

/// Installs the process's subscriber: the filter from `flag` (`--log`), `RUST_LOG` or `config`
/// (`cell.log`) as [`choose_filter`] says, the format as [`current_format`] says. A second call
/// leaves the first subscriber in place.
pub fn init(flag: Option<&str>, config: Option<&str>) -> Result<LogFormat, LogFilterError> {
    let env = std::env::var("RUST_LOG").ok();
    let (filter, source) = choose_filter(flag, env.as_deref(), config);
    let env_filter = parse_filter(filter).map_err(|reason| LogFilterError {
        filter: filter.to_string(),
        source,
        reason,
    })?;
    let format = current_format();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(env_filter)
        .with_writer(std::io::stderr)
        .with_target(false);
    // a subscriber already installed (a second call) stays
    let _ = match format {
        // colours unless NO_COLOR is set (tracing-subscriber's default)
        LogFormat::Terminal => builder.compact().with_timer(ShortTime).try_init(),
        LogFormat::Journal => builder
            .with_ansi(false)
            .event_format(JournalLine)
            .try_init(),
        LogFormat::Plain => builder.with_ansi(false).try_init(),
    };
    Ok(format)
}

/// A command's last word on a failure, `error: <message>` on standard error whatever the filter
/// (it tells why the exit status is not 0, even before the subscriber exists), with the
/// journal's error priority under systemd.
pub fn report_failure(message: &str) {
    let prefix = if current_format() == LogFormat::Journal {
        "<3>"
    } else {
        ""
    };
    eprintln!("{prefix}error: {message}");
}

/// The time of day in UTC to the millisecond, `HH:MM:SS.mmm`, for the terminal.
struct ShortTime;

impl FormatTime for ShortTime {
    fn format_time(&self, w: &mut Writer<'_>) -> fmt::Result {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let s = d.as_secs() % 86_400;
        write!(
            w,
            "{:02}:{:02}:{:02}.{:03}",
            s / 3600,
            s / 60 % 60,
            s % 60,
            d.subsec_millis()
        )
    }
}

/// The syslog priority journald reads from a `<N>` prefix.
fn syslog_priority(level: Level) -> u8 {
    match level {
        Level::ERROR => 3,
        Level::WARN => 4,
        Level::INFO => 6,
        _ => 7,
    }
}

/// One journal line: `<N>LEVEL message fields`.
struct JournalLine;

impl<S, N> FormatEvent<S, N> for JournalLine
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        let level = *event.metadata().level();
        write!(writer, "<{}>{} ", syslog_priority(level), level)?;
        ctx.field_format().format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_wins_over_rust_log_over_the_configuration_over_the_default() {
        let (f, s) = choose_filter(Some("debug"), Some("warn"), Some("error"));
        assert_eq!((f, s), ("debug", FilterSource::Flag));
        let (f, s) = choose_filter(None, Some("warn"), Some("error"));
        assert_eq!((f, s), ("warn", FilterSource::Env));
        let (f, s) = choose_filter(None, None, Some("error"));
        assert_eq!((f, s), ("error", FilterSource::Config));
        let (f, s) = choose_filter(None, None, None);
        assert_eq!((f, s), (DEFAULT_FILTER, FilterSource::Default));
        // an empty RUST_LOG is unset
        let (f, s) = choose_filter(None, Some(" "), Some("error"));
        assert_eq!((f, s), ("error", FilterSource::Config));
        // the flag wins even when RUST_LOG would be refused
        assert_eq!(
            choose_filter(Some("info"), Some("cell=loud"), None).1,
            FilterSource::Flag
        );
    }

    #[test]
    fn directives_parse_and_a_bad_filter_is_refused() {
        for ok in [
            "info",
            "cell=debug",
            "warn,cell::runtime=trace",
            "off",
            DEFAULT_FILTER,
        ] {
            assert!(parse_filter(ok).is_ok(), "{ok}");
        }
        for bad in ["cell=loud", "", "  ", "=", "info,[x{"] {
            assert!(parse_filter(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn a_refused_filter_names_itself_and_its_source() {
        let e = LogFilterError {
            filter: "cell=loud".into(),
            source: FilterSource::Flag,
            reason: parse_filter("cell=loud").err().unwrap_or_default(),
        };
        let text = e.to_string();
        assert!(
            text.starts_with("--log \"cell=loud\": not a log filter"),
            "{text}"
        );
        assert!(!e.reason.is_empty());
    }

    #[test]
    fn the_journal_stream_must_name_standard_error() {
        use LogFormat::*;
        assert_eq!(choose_format(true, None, Some((1, 2))), Terminal);
        assert_eq!(choose_format(false, None, Some((1, 2))), Plain);
        assert_eq!(choose_format(false, Some("1:2"), Some((1, 2))), Journal);
        // inherited by a process whose standard error went elsewhere
        assert_eq!(choose_format(false, Some("1:3"), Some((1, 2))), Plain);
        assert_eq!(choose_format(true, Some("1:3"), Some((1, 2))), Terminal);
        assert_eq!(choose_format(false, Some("1:2"), None), Journal);
    }

    #[test]
    fn journal_priorities_are_syslogs() {
        assert_eq!(syslog_priority(Level::ERROR), 3);
        assert_eq!(syslog_priority(Level::WARN), 4);
        assert_eq!(syslog_priority(Level::INFO), 6);
        assert_eq!(syslog_priority(Level::DEBUG), 7);
        assert_eq!(syslog_priority(Level::TRACE), 7);
    }
}
