//! `cellctl record -o FILE.mcap [TOPICS...]`: every message of the chosen topics into an MCAP
//! file, one channel per topic, JSON messages with a JSON Schema per message type.
//!
//! Two threads: this one only polls the subscribers and counts sequence gaps; a writer thread
//! encodes and writes. Between them a bounded queue: if the writer falls behind, messages are
//! dropped (and counted), never queued without end; the cell's processes never wait for either
//! thread (subscribers only, and every topic overwrites the oldest sample of a full queue).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};

use clap::Args;

use super::{AnyMessage, CellArg, Gaps, POLL, check_topic, input, parse_duration, source};
use crate::CliError;

/// Arguments of `cellctl record`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  \
cellctl record -o run.mcap                       # every topic, until Ctrl-C\n  \
cellctl record -o push.mcap state reference wrench --for 10s\n  \
cellctl plot push.mcap -o push.png               # then look at it, or open it in Foxglove\n\n\
Channels are named /<topic> (/state, /robot/command, ...), messages are JSON (every field under \
its name, as `cellctl echo --json` prints them) with a JSON Schema per message type. Log and \
publish time are the message header's timestamp (CLOCK_MONOTONIC, kept in the payload) plus one \
offset per run: UTC ns; the file's metadata record \"dqcell\" has the offset \
(monotonic_to_utc_offset_ns) and how it was read, \"dqcell.record\" per topic the messages \
written and lost. A slow recorder loses samples (counted \
from the header's sequence numbers, and reported at the end; not on reference and wrench, whose \
sequence is the servo cycle they answer); the cell never waits for it.\n\n\
Exit status: 0 ok (also Ctrl-C, which finishes the file), 1 the file or shared memory failed, \
2 bad input, 3 no such cell.")]
pub struct RecordArgs {
    /// The MCAP file to write (replaced if it exists).
    #[arg(short = 'o', long = "output", value_name = "FILE.mcap")]
    output: PathBuf,
    /// Topics to record, as in bus::TOPICS (default: every topic of the cell).
    #[arg(value_name = "TOPICS")]
    topics: Vec<String>,
    /// Stop after this long (10s, 500ms, 2min); without it, record until Ctrl-C.
    #[arg(long = "for", value_name = "DURATION")]
    for_: Option<String>,
    /// Print the messages recorded per topic to standard error this often.
    #[arg(long, value_name = "DURATION", default_value = "5s")]
    progress: String,
    #[command(flatten)]
    cell: CellArg,
}

/// What was recorded of one topic.
#[derive(Debug, Default, Clone)]
pub struct TopicTally {
    /// The topic name.
    pub name: &'static str,
    /// Messages received from the bus.
    pub received: u64,
    /// Messages written to the file.
    pub written: u64,
    /// Gaps in the publishers' sequence numbers: samples the recorder never got, except on
    /// the [`super::CYCLE_STAMPED`] topics, whose sequence is the servo cycle.
    pub gaps: Gaps,
    /// Received but dropped because the writer fell behind.
    pub dropped: u64,
}

impl TopicTally {
    /// Samples lost, if the sequence numbers tell ([`super::gaps_are_losses`]).
    #[must_use]
    pub fn lost(&self) -> Option<u64> {
        super::gaps_are_losses(self.name).then_some(self.gaps.lost)
    }
}

enum Item {
    Message {
        topic: usize,
        msg: Box<dyn AnyMessage>,
    },
    /// The last item: the tallies for the file's metadata.
    Done(Vec<TopicTally>),
}

/// Messages the queue between the polling and the writing thread holds (a few seconds of a
/// cell at full rate).
const QUEUE: usize = 1 << 16;

/// The MCAP channel topic of a bus topic.
#[must_use]
pub fn channel_topic(name: &str) -> String {
    format!("/{name}")
}

/// The name of the metadata record that says how a file's (and the bridge's) times were made.
pub const CLOCK_METADATA: &str = "dqcell";

/// One run's offset from the messages' `CLOCK_MONOTONIC` stamps to UTC: a message stamped `t`
/// (ns since boot) is logged at `t + ns` (ns since 1970, UTC), in `record`'s MCAP log and
/// publish times and in the bridge's message times; `t` itself stays in the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UtcOffset {
    /// UTC minus `CLOCK_MONOTONIC`, ns (0: the times are the monotonic stamps themselves).
    pub ns: u64,
    /// Half the interval between the two monotonic readings around the wall-clock one, ns:
    /// how far the offset can be from the true one.
    pub uncertainty_ns: u64,
    /// True when the cell's gateway measured it on the cell's host (`cellctl --remote`: the
    /// stamps are that host's `CLOCK_MONOTONIC`, so its offset is the one that turns them into
    /// UTC), false when measured here.
    pub from_gateway: bool,
}

impl UtcOffset {
    /// How the offset was taken, for the metadata (`clock_source`).
    pub const SOURCE: &'static str = "CLOCK_REALTIME - CLOCK_MONOTONIC, read back to back once \
                                      at start (best of 5 readings)";

    /// How a remote cell's offset was taken (`clock_source` of a remote recording).
    pub const GATEWAY_SOURCE: &'static str = "the cell host's CLOCK_REALTIME - CLOCK_MONOTONIC, \
                                              read back to back by its gateway (best of 5 \
                                              readings) and given in its @info at start";

    /// Measures it: `CLOCK_REALTIME` (`SystemTime::now`) between two readings of
    /// `CLOCK_MONOTONIC` (`bus::monotonic_ns`), five times; the tightest pair is kept. A wall
    /// clock that reads before the monotonic one (not set) gives 0: monotonic times, as before.
    #[must_use]
    pub fn measure() -> UtcOffset {
        let mut best = UtcOffset {
            ns: 0,
            uncertainty_ns: u64::MAX,
            from_gateway: false,
        };
        for _ in 0..5 {
            let before = bus::monotonic_ns();
            let wall = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
            let after = bus::monotonic_ns();
            let half = after.saturating_sub(before) / 2;
            if half < best.uncertainty_ns {
                best = UtcOffset {
                    ns: wall.saturating_sub(before.saturating_add(half)),
                    uncertainty_ns: half,
                    from_gateway: false,
                };
            }
        }
        best
    }

    /// The UTC time of monotonic stamp `monotonic_ns`.
    #[must_use]
    pub fn utc(&self, monotonic_ns: u64) -> u64 {
        monotonic_ns.saturating_add(self.ns)
    }

    /// The metadata that records it: `monotonic_to_utc_offset_ns`, `clock_source`,
    /// `uncertainty_ns`, and what the times are.
    #[must_use]
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            (
                "monotonic_to_utc_offset_ns".to_string(),
                self.ns.to_string(),
            ),
            (
                "clock_source".to_string(),
                if self.from_gateway {
                    Self::GATEWAY_SOURCE
                } else {
                    Self::SOURCE
                }
                .to_string(),
            ),
            (
                "uncertainty_ns".to_string(),
                self.uncertainty_ns.to_string(),
            ),
            (
                "times".to_string(),
                "log and publish time = the payload's header.timestamp_ns (CLOCK_MONOTONIC) + \
                 monotonic_to_utc_offset_ns: UTC ns; the payloads' stamps are unchanged"
                    .to_string(),
            ),
        ])
    }
}

struct McapOut {
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<u16>,
    path: PathBuf,
    /// Added to every log and publish time (zero unless [`McapOut::in_utc`]).
    offset: UtcOffset,
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Output(format!("{}: {e}", path.display()))
}

impl McapOut {
    fn create(path: &Path, cell: &str, topics: &[&'static str]) -> Result<McapOut, CliError> {
        let file = File::create(path).map_err(|e| file_error(path, e))?;
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(format!("cellctl {}", env!("CARGO_PKG_VERSION")));
        let mut writer = options
            .create(BufWriter::new(file))
            .map_err(|e| file_error(path, e))?;
        let mut channels = Vec::with_capacity(topics.len());
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for &name in topics {
            let (type_name, schema) = super::jsonschema::topic_schema(name)
                .ok_or_else(|| input(format!("unknown topic \"{name}\"")))?;
            let schema_id = match schemas.get(type_name) {
                Some(&id) => id,
                None => {
                    let data = serde_json::to_vec(&schema).map_err(|e| file_error(path, e))?;
                    let id = writer
                        .add_schema(type_name, "jsonschema", &data)
                        .map_err(|e| file_error(path, e))?;
                    schemas.insert(type_name, id);
                    id
                }
            };
            let info = super::check_topic(name)?;
            let metadata = BTreeMap::from([
                ("cell".to_string(), cell.to_string()),
                (
                    "service".to_string(),
                    format!("{}/{cell}/{name}", bus::SERVICE_PREFIX),
                ),
                ("type_name".to_string(), type_name.to_string()),
                (
                    "layout_hash".to_string(),
                    bus::format_hash(info.layout_hash),
                ),
            ]);
            let id = writer
                .add_channel(schema_id, &channel_topic(name), "json", &metadata)
                .map_err(|e| file_error(path, e))?;
            channels.push(id);
        }
        Ok(McapOut {
            writer,
            channels,
            path: path.to_path_buf(),
            offset: UtcOffset::default(),
        })
    }

    /// Times from now on in UTC: `offset` added to every log and publish time.
    fn in_utc(mut self, offset: UtcOffset) -> McapOut {
        self.offset = offset;
        self
    }

    /// Writes `msg` at log time `log_ns` (monotonic; `run` gives the message's own stamp) and
    /// publish time its header's stamp, both plus the offset.
    fn write(&mut self, topic: usize, log_ns: u64, msg: &dyn AnyMessage) -> Result<(), CliError> {
        let data = serde_json::to_vec(&msg.json()).map_err(|e| file_error(&self.path, e))?;
        let channel_id = *self.channels.get(topic).ok_or_else(|| {
            CliError::Output(format!("{}: no channel {topic}", self.path.display()))
        })?;
        let header = mcap::records::MessageHeader {
            channel_id,
            // the publisher's own counter (the low 32 bits), so that a reader sees the gaps
            sequence: msg.header().sequence as u32,
            log_time: self.offset.utc(log_ns),
            publish_time: self.offset.utc(msg.header().timestamp_ns),
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|e| file_error(&self.path, e))
    }

    fn finish(
        mut self,
        cell: &str,
        tallies: &[TopicTally],
        offset_ns: i128,
    ) -> Result<(), CliError> {
        let mut meta = BTreeMap::from([
            ("cell".to_string(), cell.to_string()),
            (
                "clock".to_string(),
                if self.offset.ns == 0 {
                    "CLOCK_MONOTONIC".to_string()
                } else {
                    format!(
                        "UTC: CLOCK_MONOTONIC + {} ns (metadata record \"{CLOCK_METADATA}\"); \
                         the payloads' stamps CLOCK_MONOTONIC",
                        self.offset.ns
                    )
                },
            ),
            (
                "realtime_minus_monotonic_ns".to_string(),
                offset_ns.to_string(),
            ),
            (
                "encoding".to_string(),
                "json: every field of crates/bus/src/messages.rs under its name".to_string(),
            ),
        ]);
        for t in tallies {
            meta.insert(format!("{}.written", t.name), t.written.to_string());
            meta.insert(format!("{}.sequence_gaps", t.name), t.gaps.lost.to_string());
            meta.insert(
                format!("{}.lost", t.name),
                t.lost().map_or_else(
                    || "unknown (its sequence is the servo cycle it answers)".to_string(),
                    |l| l.to_string(),
                ),
            );
            meta.insert(format!("{}.dropped", t.name), t.dropped.to_string());
            meta.insert(
                format!("{}.out_of_order", t.name),
                t.gaps.out_of_order.to_string(),
            );
        }
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "dqcell.record".to_string(),
                metadata: meta,
            })
            .map_err(|e| file_error(&self.path, e))?;
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: CLOCK_METADATA.to_string(),
                metadata: self.offset.metadata(),
            })
            .map_err(|e| file_error(&self.path, e))?;
        self.writer
            .finish()
            .map_err(|e| file_error(&self.path, e))?;
        let mut inner = self.writer.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| file_error(&self.path, e))?;
        inner
            .get_ref()
            .sync_all()
            .map_err(|e| file_error(&self.path, e))
    }
}

/// The writer thread: writes every message it is given, then the metadata, then finishes the
/// file. Returns the written count per topic.
fn writer_thread(
    mut out: McapOut,
    cell: String,
    rx: Receiver<Item>,
    offset_ns: i128,
) -> Result<Vec<u64>, CliError> {
    let mut written = vec![0u64; out.channels.len()];
    let mut first_error = None;
    for item in rx {
        match item {
            Item::Message { topic, msg } => {
                if first_error.is_some() {
                    continue;
                }
                // logged at its own stamp: log time - offset = header.timestamp_ns, exactly
                match out.write(topic, msg.header().timestamp_ns, msg.as_ref()) {
                    Ok(()) => written[topic] += 1,
                    Err(e) => first_error = Some(e),
                }
            }
            Item::Done(mut tallies) => {
                if let Some(e) = first_error {
                    return Err(e);
                }
                for (t, w) in tallies.iter_mut().zip(&written) {
                    t.written = *w;
                }
                out.finish(&cell, &tallies, offset_ns)?;
                return Ok(written);
            }
        }
    }
    Err(first_error.unwrap_or_else(|| {
        CliError::Output(format!(
            "{}: the recorder stopped before finishing the file",
            out.path.display()
        ))
    }))
}

fn progress_line(elapsed: Duration, tallies: &[TopicTally]) -> String {
    let parts: Vec<String> = tallies
        .iter()
        .map(|t| {
            let mut s = format!("{} {}", t.name, t.received);
            let mut notes = Vec::new();
            if let Some(l) = t.lost().filter(|l| *l > 0) {
                notes.push(format!("lost {l}"));
            }
            if t.dropped > 0 {
                notes.push(format!("dropped {}", t.dropped));
            }
            if !notes.is_empty() {
                s.push_str(&format!(" ({})", notes.join(", ")));
            }
            s
        })
        .collect();
    format!(
        "record: {:.1} s: {}",
        elapsed.as_secs_f64(),
        parts.join(", ")
    )
}

/// Runs `cellctl record`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &RecordArgs) -> Result<(), CliError> {
    let mut undecodable: Vec<&'static str> = Vec::new();
    let topics: Vec<&'static str> = if args.topics.is_empty() {
        // every topic this cellctl can decode; a newer bus's others are named, not guessed at
        let (known, unknown): (Vec<&'static str>, Vec<&'static str>) = bus::TOPICS
            .iter()
            .map(|t| t.name)
            .partition(|t| super::jsonschema::topic_schema(t).is_some());
        undecodable = unknown;
        known
    } else {
        let mut v = Vec::new();
        for t in &args.topics {
            let info = check_topic(t)?;
            if super::jsonschema::topic_schema(info.name).is_none() {
                return Err(input(format!(
                    "topic \"{t}\" has no decoder in this cellctl (a newer bus?)"
                )));
            }
            if v.contains(&info.name) {
                return Err(input(format!("topic \"{t}\" given twice")));
            }
            v.push(info.name);
        }
        v
    };
    let run_for = args
        .for_
        .as_deref()
        .map(|d| parse_duration("--for", d))
        .transpose()?;
    let progress = parse_duration("--progress", &args.progress)?;
    if args.output.as_os_str().is_empty() || args.output.is_dir() {
        return Err(input(format!(
            "-o {}: a file name is needed",
            args.output.display()
        )));
    }
    super::install_stop_handler();
    let name = args.cell.cell.clone();
    let cell = source(&name)?;
    if !undecodable.is_empty() {
        eprintln!(
            "cellctl record: not recorded (no decoder in this cellctl): {}",
            undecodable.join(", ")
        );
    }
    let mut subs = Vec::with_capacity(topics.len());
    for t in &topics {
        subs.push(cell.subscribe_any(t)?);
    }
    // one offset for the whole run, taken before the first message is written (the cell
    // host's, from its gateway, when the cell is remote)
    let utc = cell.utc_offset();
    let out = McapOut::create(&args.output, &name, &topics)?.in_utc(utc);
    let offset_ns = i128::from(utc.ns);
    let (tx, rx): (SyncSender<Item>, Receiver<Item>) = sync_channel(QUEUE);
    let cell_name = name.clone();
    let writer = std::thread::Builder::new()
        .name("mcap-writer".into())
        .spawn(move || writer_thread(out, cell_name, rx, offset_ns))
        .map_err(|e| CliError::Output(format!("cannot start the writer thread: {e}")))?;

    let mut tallies: Vec<TopicTally> = topics
        .iter()
        .map(|&t| TopicTally {
            name: t,
            ..TopicTally::default()
        })
        .collect();
    let start = Instant::now();
    let mut next_progress = start + progress;
    let mut pending: Vec<Box<dyn AnyMessage>> = Vec::new();
    let mut writer_gone = false;
    while !(super::stopped() || run_for.is_some_and(|d| start.elapsed() >= d) || writer_gone) {
        for (k, sub) in subs.iter_mut().enumerate() {
            pending.clear();
            sub.poll(&mut pending)?;
            if pending.is_empty() {
                continue;
            }
            let tally = &mut tallies[k];
            for msg in pending.drain(..) {
                tally.received += 1;
                tally.gaps.see(msg.stream(), msg.header().sequence);
                match tx.try_send(Item::Message { topic: k, msg }) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => tally.dropped += 1,
                    Err(TrySendError::Disconnected(_)) => writer_gone = true,
                }
            }
        }
        if Instant::now() >= next_progress {
            eprintln!("{}", progress_line(start.elapsed(), &tallies));
            next_progress += progress;
        }
        // every pass drains the queues; the next one comes a poll later, whatever this one found
        std::thread::sleep(POLL);
    }
    drop(subs);
    let elapsed = start.elapsed();
    // the last item; a writer that failed has hung up, and says why when joined
    let _ = tx.send(Item::Done(tallies.clone()));
    drop(tx);
    let written = writer
        .join()
        .map_err(|_| CliError::Output("the writer thread failed".into()))??;
    eprintln!(
        "{}",
        summary_line(elapsed, &name, &args.output, &tallies, &written)
    );
    Ok(())
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => (*one).to_string(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The closing line of a recording: messages written, losses, and, among the recorded topics
/// only, those whose sequence is the servo cycle ([`super::CYCLE_STAMPED`]).
fn summary_line(
    elapsed: Duration,
    cell: &str,
    output: &Path,
    tallies: &[TopicTally],
    written: &[u64],
) -> String {
    let total: u64 = written.iter().sum();
    let lost: u64 = tallies.iter().filter_map(TopicTally::lost).sum();
    let dropped: u64 = tallies.iter().map(|t| t.dropped).sum();
    let mut per_topic = Vec::new();
    for (t, w) in tallies.iter().zip(written) {
        let mut s = format!("{} {w}", t.name);
        if let Some(l) = t.lost().filter(|l| *l > 0) {
            s.push_str(&format!(" (lost {l})"));
        }
        per_topic.push(s);
    }
    let stamped: Vec<&str> = super::CYCLE_STAMPED
        .iter()
        .copied()
        .filter(|c| tallies.iter().any(|t| t.name == *c))
        .collect();
    let note = if stamped.is_empty() {
        String::new()
    } else {
        format!(
            "; {} stamped with the servo cycle, not counted",
            and_list(&stamped)
        )
    };
    format!(
        "recorded {total} messages in {:.1} s from cell \"{cell}\" to {}; lost {lost} (sequence \
         gaps{note}){}: {}",
        elapsed.as_secs_f64(),
        output.display(),
        if dropped > 0 {
            format!(", dropped {dropped} (the writer fell behind)")
        } else {
            String::new()
        },
        per_topic.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_names_losses() {
        let mut t = TopicTally {
            name: "state",
            received: 10,
            ..TopicTally::default()
        };
        assert_eq!(
            progress_line(Duration::from_secs(2), std::slice::from_ref(&t)),
            "record: 2.0 s: state 10"
        );
        t.gaps.see(0, 1);
        t.gaps.see(0, 4);
        t.dropped = 1;
        assert_eq!(
            progress_line(Duration::from_secs(2), &[t]),
            "record: 2.0 s: state 10 (lost 2, dropped 1)"
        );
        // the reference's sequence is the servo cycle: its gaps are no losses
        let mut r = TopicTally {
            name: "reference",
            received: 5,
            ..TopicTally::default()
        };
        r.gaps.see(0, 2);
        r.gaps.see(0, 4);
        assert_eq!(r.lost(), None);
        assert_eq!(
            progress_line(Duration::from_secs(1), &[r]),
            "record: 1.0 s: reference 5"
        );
    }

    #[test]
    fn the_closing_line_names_only_recorded_cycle_stamped_topics() {
        let tally = |name| TopicTally {
            name,
            ..TopicTally::default()
        };
        let out = Path::new("r.mcap");
        let d = Duration::from_secs(2);
        let both = summary_line(
            d,
            "c",
            out,
            &[tally("state"), tally("reference"), tally("wrench")],
            &[3, 2, 1],
        );
        assert_eq!(
            both,
            "recorded 6 messages in 2.0 s from cell \"c\" to r.mcap; lost 0 (sequence gaps; \
             reference and wrench stamped with the servo cycle, not counted): state 3, \
             reference 2, wrench 1"
        );
        let none = summary_line(d, "c", out, &[tally("status")], &[4]);
        assert_eq!(
            none,
            "recorded 4 messages in 2.0 s from cell \"c\" to r.mcap; lost 0 (sequence gaps): \
             status 4"
        );
        let energy = summary_line(d, "c", out, &[tally("admittance/energy")], &[1]);
        assert!(
            energy.contains("(sequence gaps; admittance/energy stamped"),
            "{energy}"
        );
        let all: Vec<TopicTally> = super::super::CYCLE_STAMPED
            .iter()
            .map(|n| tally(n))
            .collect();
        let three = summary_line(d, "c", out, &all, &[1, 1, 1]);
        assert!(
            three.contains("; reference, wrench and admittance/energy stamped with"),
            "{three}"
        );
    }

    #[test]
    fn times_in_utc_are_the_stamps_plus_one_offset() {
        let dir = std::env::temp_dir().join(format!("cellctl-utc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("utc.mcap");
        let utc = UtcOffset::measure();
        // the offset is UTC now minus the monotonic clock now, within the reading's uncertainty
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        let mono = bus::monotonic_ns();
        assert!(utc.uncertainty_ns < 1_000_000, "{utc:?}");
        let now = utc.utc(mono);
        assert!(now.abs_diff(wall) < 50_000_000, "{now} against {wall}");
        let mut out = McapOut::create(&path, "unit", &["state"])
            .unwrap()
            .in_utc(utc);
        let stamps = [mono - 2_000_000, mono - 1_000_000, mono];
        for (k, t) in stamps.iter().enumerate() {
            let s = bus::RobotState {
                header: bus::Header::new(k as u64 + 1, *t, true),
                ..bus::RobotState::default()
            };
            out.write(0, s.header.timestamp_ns, &s).unwrap();
        }
        let tallies = vec![TopicTally {
            name: "state",
            written: 3,
            ..TopicTally::default()
        }];
        out.finish("unit", &tallies, i128::from(utc.ns)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let idx = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == CLOCK_METADATA)
            .unwrap();
        let meta = mcap::read::metadata(&bytes, idx).unwrap().metadata;
        let offset: u64 = meta["monotonic_to_utc_offset_ns"].parse().unwrap();
        assert_eq!(offset, utc.ns);
        assert!(meta["clock_source"].contains("CLOCK_REALTIME"));
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(msgs.len(), 3);
        for (m, t) in msgs.iter().zip(stamps) {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            // the payload keeps its monotonic stamp; the times are it plus the offset, exactly
            assert_eq!(v["header"]["timestamp_ns"].as_u64().unwrap(), t);
            assert_eq!(m.log_time - offset, t);
            assert_eq!(m.publish_time - offset, t);
            // 2026 and not 1970: within a minute of UTC now
            assert!(m.log_time.abs_diff(wall) < 60_000_000_000);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_written_then_read_back() {
        let dir = std::env::temp_dir().join(format!("cellctl-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("unit.mcap");
        let mut out = McapOut::create(&path, "unit", &["state", "heartbeat"]).unwrap();
        for k in 1..=3u64 {
            let s = bus::RobotState {
                header: bus::Header::new(k, 1000 * k, true),
                ..bus::RobotState::default()
            };
            out.write(0, 1000 * k + 5, &s).unwrap();
        }
        let tallies = vec![
            TopicTally {
                name: "state",
                written: 3,
                ..TopicTally::default()
            },
            TopicTally {
                name: "heartbeat",
                ..TopicTally::default()
            },
        ];
        out.finish("unit", &tallies, 7).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.channels.len(), 2);
        assert_eq!(summary.schemas.len(), 2);
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[2].channel.topic, "/state");
        assert_eq!(msgs[2].publish_time, 3000);
        assert_eq!(msgs[2].log_time, 3005);
        assert_eq!(msgs[2].sequence, 3);
        let schema = msgs[0].channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(schema.name, "dqcell::RobotState/v1");
        let v: serde_json::Value = serde_json::from_slice(&msgs[1].data).unwrap();
        assert_eq!(v["header"]["sequence"], 2);
        let idx = &summary.metadata_indexes[0];
        let meta = mcap::read::metadata(&bytes, idx).unwrap();
        assert_eq!(meta.name, "dqcell.record");
        assert_eq!(meta.metadata["state.written"], "3");
        assert_eq!(meta.metadata["realtime_minus_monotonic_ns"], "7");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
