//! `cellctl plot FILE.mcap -o FILE.png`: the series of a recording of `cellctl record` against
//! time, with the line plots of the experiment runner (`plot::line_plot`).

use std::path::{Path, PathBuf};

use clap::Args;
use plot::{Series, line_plot};
use serde_json::Value;

use super::input;
use crate::CliError;

/// Arguments of `cellctl plot`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  \
cellctl record -o push.mcap state reference wrench --for 10s\n  \
cellctl plot push.mcap -o push.png\n  \
cellctl plot push.mcap --series pose,reference,goal --axis z -o z.png\n\n\
Series: pose (the measured end-effector translation, /state), reference (x_c, /reference), \
goal (x_d, /reference), wrench (the compensated force and moment, /wrench), joints (q, /state). \
One PNG per quantity: pose, reference and goal share one plot (m); the first quantity goes to \
FILE.png, each further one beside it as FILE-wrench.png, FILE-joints.png. Time is the \
messages' header timestamps (CLOCK_MONOTONIC, in the payloads; not the files' UTC log times), \
from the first message plotted. The paths written are printed.\n\n\
Exit status: 0 ok, 1 a plot could not be written, 2 bad input (not an MCAP file, a topic the \
series need is not in it, an unknown series).")]
pub struct PlotArgs {
    /// The recording (`cellctl record`).
    #[arg(value_name = "FILE.mcap")]
    input: PathBuf,
    /// Series to draw, comma-separated: pose, reference, goal, wrench, joints.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "pose,reference,goal,wrench,joints"
    )]
    series: String,
    /// The translation axis of pose, reference and goal: x, y or z.
    #[arg(long, value_name = "AXIS", default_value = "x")]
    axis: String,
    /// The PNG to write (see below for several quantities).
    #[arg(short = 'o', long = "output", value_name = "FILE.png")]
    output: PathBuf,
    /// Points per curve at most (longer recordings are thinned evenly).
    #[arg(long, value_name = "N", default_value_t = 5000)]
    max_points: usize,
}

/// A series one can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesKind {
    /// The measured pose's translation (robot state).
    Pose,
    /// x_c's translation (compliant reference).
    Reference,
    /// x_d's translation (compliant reference's goal).
    Goal,
    /// The compensated wrench.
    Wrench,
    /// The joint positions.
    Joints,
}

impl SeriesKind {
    const ALL: [(&'static str, SeriesKind); 5] = [
        ("pose", SeriesKind::Pose),
        ("reference", SeriesKind::Reference),
        ("goal", SeriesKind::Goal),
        ("wrench", SeriesKind::Wrench),
        ("joints", SeriesKind::Joints),
    ];

    /// The recorded topic it is read from.
    #[must_use]
    pub fn topic(self) -> &'static str {
        match self {
            SeriesKind::Pose | SeriesKind::Joints => "state",
            SeriesKind::Reference | SeriesKind::Goal => "reference",
            SeriesKind::Wrench => "wrench",
        }
    }

    fn group(self) -> Group {
        match self {
            SeriesKind::Pose | SeriesKind::Reference | SeriesKind::Goal => Group::Pose,
            SeriesKind::Wrench => Group::Wrench,
            SeriesKind::Joints => Group::Joints,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    Pose,
    Wrench,
    Joints,
}

impl Group {
    fn name(self) -> &'static str {
        match self {
            Group::Pose => "pose",
            Group::Wrench => "wrench",
            Group::Joints => "joints",
        }
    }
}

/// Parses `--series`.
///
/// # Errors
/// An unknown or repeated name, or none.
pub fn parse_series(text: &str) -> Result<Vec<SeriesKind>, CliError> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let k = SeriesKind::ALL
            .iter()
            .find(|(n, _)| *n == part)
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                input(format!(
                    "--series: unknown series \"{part}\"; the series are: pose, reference, goal, \
                     wrench, joints"
                ))
            })?;
        if out.contains(&k) {
            return Err(input(format!("--series: \"{part}\" given twice")));
        }
        out.push(k);
    }
    if out.is_empty() {
        return Err(input("--series: no series given"));
    }
    Ok(out)
}

/// The messages of the recorded topics the plot needs: `(time ns, JSON)` per topic, the time
/// being the payload's `header.timestamp_ns` (`CLOCK_MONOTONIC`; the MCAP publish time, UTC
/// since issue 19, only for a message without one).
#[derive(Debug, Default)]
pub struct Recording {
    /// Channel topics in the file (for messages).
    pub channels: Vec<String>,
    /// `/state` messages.
    pub state: Vec<(u64, Value)>,
    /// `/reference` messages.
    pub reference: Vec<(u64, Value)>,
    /// `/wrench` messages.
    pub wrench: Vec<(u64, Value)>,
    /// Why reading stopped early, if it did (a truncated file: what was read is plotted).
    pub truncated: Option<String>,
}

/// The first bytes of every MCAP file.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Reads the messages of `/state`, `/reference` and `/wrench` from an MCAP file.
///
/// # Errors
/// The file cannot be read (2), or is not MCAP (2).
pub fn read_recording(path: &Path) -> Result<Recording, CliError> {
    let bytes = std::fs::read(path).map_err(|e| input(format!("{}: {e}", path.display())))?;
    if !bytes.starts_with(MCAP_MAGIC) {
        return Err(input(format!(
            "{}: not an MCAP file (it does not start with the MCAP magic); record one with \
             `cellctl record -o FILE.mcap`",
            path.display()
        )));
    }
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| input(format!("{}: cannot read it as MCAP: {e}", path.display())))?;
    let mut rec = Recording::default();
    for (count, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                rec.truncated = Some(format!("after {count} messages: {e}"));
                break;
            }
        };
        if !rec.channels.contains(&m.channel.topic) {
            rec.channels.push(m.channel.topic.clone());
        }
        let list = match m.channel.topic.as_str() {
            "/state" => &mut rec.state,
            "/reference" => &mut rec.reference,
            "/wrench" => &mut rec.wrench,
            _ => continue,
        };
        if m.channel.message_encoding != "json" {
            return Err(input(format!(
                "{}: channel {} has message encoding \"{}\", not json (not a recording of \
                 `cellctl record`?)",
                path.display(),
                m.channel.topic,
                m.channel.message_encoding
            )));
        }
        let v: Value = serde_json::from_slice(&m.data).map_err(|e| {
            input(format!(
                "{}: a message of {} is not JSON: {e}",
                path.display(),
                m.channel.topic
            ))
        })?;
        list.push((message_time(&v, m.publish_time, m.log_time), v));
    }
    Ok(rec)
}

/// A message's time: its payload's monotonic stamp (so that a file whose log and publish times
/// are UTC, and one of an older `cellctl` whose times were monotonic, plot alike), else its
/// publish time, else its log time.
fn message_time(v: &Value, publish_time: u64, log_time: u64) -> u64 {
    v["header"]["timestamp_ns"]
        .as_u64()
        .unwrap_or(if publish_time != 0 {
            publish_time
        } else {
            log_time
        })
}

fn translation(v: &Value, key: &str) -> Option<[f64; 3]> {
    let a = v.get(key)?.as_array()?;
    if a.len() != 8 {
        return None;
    }
    let mut x = [0.0; 8];
    for (o, i) in x.iter_mut().zip(a) {
        *o = i.as_f64()?;
    }
    // eight numbers that are no pose are no point of the curve, as an invalid message is not
    let p = dq::UnitDualQuat::try_from_array(&x).ok()?.translation();
    Some([p[0], p[1], p[2]])
}

fn valid(v: &Value) -> bool {
    v["header"]["valid"].as_u64() == Some(1)
}

fn numbers(v: &Value, key: &str) -> Option<Vec<f64>> {
    v.get(key)?.as_array()?.iter().map(Value::as_f64).collect()
}

fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if max == 0 || points.len() <= max {
        return points;
    }
    let step = points.len().div_ceil(max);
    let last = points.last().copied();
    let mut out: Vec<(f64, f64)> = points.into_iter().step_by(step).collect();
    if let Some(l) = last
        && out.last() != Some(&l)
    {
        out.push(l);
    }
    out
}

/// The file of the `k`-th quantity: `output` itself for the first, `<stem>-<name>.<ext>` for
/// the others.
fn output_for(output: &Path, k: usize, name: &str) -> PathBuf {
    if k == 0 {
        return output.to_path_buf();
    }
    let stem = output
        .file_stem()
        .map_or_else(|| "plot".to_string(), |s| s.to_string_lossy().into_owned());
    let ext = output
        .extension()
        .map_or_else(|| "png".to_string(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}-{name}.{ext}"))
}

/// One plot: title, axis label and curves.
struct Figure {
    group: Group,
    title: String,
    y_label: &'static str,
    curves: Vec<(String, Vec<(f64, f64)>)>,
}

/// The curves of `kinds` from `rec`, grouped into figures; times from `t0`.
fn figures(
    rec: &Recording,
    kinds: &[SeriesKind],
    axis: usize,
    max_points: usize,
) -> Result<Vec<Figure>, CliError> {
    let axis_name = ["x", "y", "z"][axis];
    let t0 = kinds
        .iter()
        .filter_map(|k| source(rec, *k).first().map(|(t, _)| *t))
        .min()
        .unwrap_or(0);
    let secs = |t: u64| t.saturating_sub(t0) as f64 * 1e-9;
    let mut figs: Vec<Figure> = Vec::new();
    for &k in kinds {
        let msgs = source(rec, k);
        let group = k.group();
        let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        match k {
            SeriesKind::Pose | SeriesKind::Reference | SeriesKind::Goal => {
                let (key, label) = match k {
                    SeriesKind::Pose => ("pose", "x (measured)"),
                    SeriesKind::Reference => ("x", "x_c (compliant reference)"),
                    _ => ("goal", "x_d (goal)"),
                };
                let pts = msgs
                    .iter()
                    .filter(|(_, v)| valid(v))
                    .filter_map(|(t, v)| translation(v, key).map(|p| (secs(*t), p[axis])))
                    .collect();
                curves.push((format!("{label} {axis_name}"), pts));
            }
            SeriesKind::Wrench => {
                for (i, name) in [
                    "fx (N)", "fy (N)", "fz (N)", "mx (N m)", "my (N m)", "mz (N m)",
                ]
                .iter()
                .enumerate()
                {
                    let pts = msgs
                        .iter()
                        .filter(|(_, v)| valid(v))
                        .filter_map(|(t, v)| {
                            numbers(v, "compensated").and_then(|w| w.get(i).map(|x| (secs(*t), *x)))
                        })
                        .collect();
                    curves.push(((*name).to_string(), pts));
                }
            }
            SeriesKind::Joints => {
                let n = msgs
                    .iter()
                    .filter_map(|(_, v)| v["n"].as_u64())
                    .max()
                    .unwrap_or(0) as usize;
                for i in 0..n.min(bus::MAX_JOINTS) {
                    let pts = msgs
                        .iter()
                        .filter(|(_, v)| valid(v))
                        .filter_map(|(t, v)| {
                            numbers(v, "q").and_then(|q| q.get(i).map(|x| (secs(*t), *x)))
                        })
                        .collect();
                    curves.push((format!("q{}", i + 1), pts));
                }
            }
        }
        let curves: Vec<_> = curves
            .into_iter()
            .map(|(l, p)| (l, thin(p, max_points)))
            .collect();
        if let Some(f) = figs.iter_mut().find(|f| f.group == group) {
            f.curves.extend(curves);
        } else {
            let (title, y_label) = match group {
                Group::Pose => (
                    format!("end-effector {axis_name} translation"),
                    "translation (m)",
                ),
                Group::Wrench => (
                    "compensated wrench at the control frame".to_string(),
                    "force (N), moment (N m)",
                ),
                Group::Joints => ("joint positions".to_string(), "q (rad)"),
            };
            figs.push(Figure {
                group,
                title,
                y_label,
                curves,
            });
        }
    }
    Ok(figs)
}

fn source(rec: &Recording, k: SeriesKind) -> &[(u64, Value)] {
    match k.topic() {
        "state" => &rec.state,
        "reference" => &rec.reference,
        _ => &rec.wrench,
    }
}

/// Runs `cellctl plot`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &PlotArgs) -> Result<(), CliError> {
    let kinds = parse_series(&args.series)?;
    let axis = match args.axis.as_str() {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        a => return Err(input(format!("--axis \"{a}\": x, y or z"))),
    };
    let rec = read_recording(&args.input)?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "warning: {}: the file ends early ({why}); plotting what was read (a recording that \
             was killed rather than stopped with Ctrl-C)",
            args.input.display()
        );
    }
    for k in &kinds {
        if source(&rec, *k).is_empty() {
            let channels = if rec.channels.is_empty() {
                "none".to_string()
            } else {
                rec.channels.join(", ")
            };
            let name = SeriesKind::ALL
                .iter()
                .find(|(_, s)| s == k)
                .map_or("?", |(n, _)| *n);
            return Err(input(format!(
                "{}: no messages on /{} (needed for --series {name}); the channels with messages: \
                 {channels}",
                args.input.display(),
                k.topic()
            )));
        }
    }
    let figs = figures(&rec, &kinds, axis, args.max_points)?;
    for (i, f) in figs.iter().enumerate() {
        let path = output_for(&args.output, i, f.group.name());
        let series: Vec<Series> = f
            .curves
            .iter()
            .map(|(label, points)| Series {
                label,
                points: points.clone(),
            })
            .collect();
        let title = format!(
            "{} ({})",
            f.title,
            args.input
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        );
        line_plot(&path, &title, "time (s)", f.y_label, &series, false)?;
        crate::print_line(&path.display().to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_parse_and_refuse() {
        assert_eq!(
            parse_series("pose, goal").unwrap(),
            vec![SeriesKind::Pose, SeriesKind::Goal]
        );
        assert!(parse_series("pose,nope").is_err());
        assert!(parse_series("pose,pose").is_err());
        assert!(parse_series("").is_err());
    }

    #[test]
    fn outputs_beside_the_first() {
        let o = Path::new("/tmp/a/run.png");
        assert_eq!(output_for(o, 0, "pose"), PathBuf::from("/tmp/a/run.png"));
        assert_eq!(
            output_for(o, 1, "wrench"),
            PathBuf::from("/tmp/a/run-wrench.png")
        );
    }

    #[test]
    fn thinning_keeps_the_ends() {
        let p: Vec<(f64, f64)> = (0..10_001).map(|i| (f64::from(i), 0.0)).collect();
        let t = thin(p, 1000);
        assert!(t.len() <= 1001, "{}", t.len());
        assert_eq!(t[0].0, 0.0);
        assert_eq!(t.last().unwrap().0, 10_000.0);
    }

    #[test]
    fn a_pose_translation_from_json() {
        // translation (0.2, 0, 0) with the identity rotation: d = t / 2
        let v = serde_json::json!({"pose": [1.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0]});
        let p = translation(&v, "pose").unwrap();
        assert!((p[0] - 0.2).abs() < 1e-12 && p[1].abs() < 1e-12);
        assert!(translation(&v, "x").is_none());
        // no pose: no point
        let v = serde_json::json!({"pose": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "x": [1.0, 0.0, 0.0, 0.0, 0.5, 0.1, 0.0, 0.0]});
        assert!(translation(&v, "pose").is_none());
        assert!(translation(&v, "x").is_none());
    }

    #[test]
    fn a_utc_recordings_time_axis_starts_at_0() {
        // a file as `record` writes it since issue 19: log and publish times UTC (stamp + an
        // offset of 56 years), the payloads' stamps monotonic (from 1000 s since boot)
        let dir = std::env::temp_dir().join(format!("cellctl-plot-utc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("utc.mcap");
        let offset = 1_766_000_000_000_000_000u64;
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(std::io::BufWriter::new(
                std::fs::File::create(&path).unwrap(),
            ))
            .unwrap();
        let schema = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let channel = w
            .add_channel(schema, "/state", "json", &std::collections::BTreeMap::new())
            .unwrap();
        for k in 0..5u64 {
            let stamp = 1_000_000_000_000 + k * 250_000_000;
            let s = bus::RobotState {
                header: bus::Header::new(k + 1, stamp, true),
                n: 7,
                q: [0.1 * k as f64; bus::MAX_JOINTS],
                pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.05 * k as f64, 0.0, 0.0],
                ..bus::RobotState::default()
            };
            let data = serde_json::to_vec(&super::super::decode::Decode::json(&s)).unwrap();
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: k as u32 + 1,
                log_time: stamp + offset,
                publish_time: stamp + offset,
            };
            w.write_to_known_channel(&header, &data).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let rec = read_recording(&path).unwrap();
        assert_eq!(rec.state.len(), 5);
        assert_eq!(rec.state[0].0, 1_000_000_000_000);
        let figs = figures(&rec, &[SeriesKind::Pose, SeriesKind::Joints], 0, 100).unwrap();
        for f in &figs {
            for (label, pts) in &f.curves {
                assert_eq!(pts[0].0, 0.0, "{label}");
                assert!((pts[4].0 - 1.0).abs() < 1e-12, "{label}: {:?}", pts[4]);
            }
        }
        // x = 2 * 0.05 * k along x
        assert!((figs[0].curves[0].1[4].1 - 0.4).abs() < 1e-12);
        // a message without a payload stamp falls back on its publish, then its log time
        assert_eq!(message_time(&serde_json::json!({}), 7, 9), 7);
        assert_eq!(message_time(&serde_json::json!({}), 0, 9), 9);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn not_mcap_is_refused() {
        let dir = std::env::temp_dir().join(format!("cellctl-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("not.mcap");
        std::fs::write(&p, b"hello, not a recording").unwrap();
        let e = read_recording(&p).unwrap_err();
        assert!(e.to_string().contains("not an MCAP file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
