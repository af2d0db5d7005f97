//! `cellctl bridge`: the running cell live in Foxglove, through the WebSocket server of
//! Foxglove's SDK (`foxglove` crate, protocol `foxglove.sdk.v1`).
//!
//! Channels:
//! - `/tf` (`foxglove.FrameTransforms`): `world` to `x` (measured end-effector), `x_c`
//!   (compliant reference), `x_d` (goal), and the arm's joint frames `link0` ... `link<n>` from
//!   the robot description's forward kinematics at the measured joints;
//! - `/state`, `/reference`, `/wrench` (JSON, as `cellctl record` writes them, so that one
//!   Foxglove layout serves a recording and the live cell);
//! - `/joints` (`q`, `qd`, `tau` of the joints used), `/errors` (x against x_c, x_c against
//!   x_d: translation in m, rotation angle in rad), `/stats` (every loop's cycle statistics in
//!   us) as plottable JSON;
//! - `/log` (`foxglove.Log`): the supervisor's status, when it changes, and the current one to
//!   a client when it subscribes.
//!
//! Timestamps (`log time`, the transforms' and the logs' own) are UTC ns: the messages' header
//! timestamps (`CLOCK_MONOTONIC`) plus one offset per run ([`UtcOffset`](super::record_cmd::UtcOffset), in the server info's
//! metadata), as in `cellctl record`; the JSON payloads keep their monotonic stamps.
//!
//! `--rate` paces each channel in the messages' own time ([`Pacer`]): the next send is due one
//! period after the previous due time, so the delivered rate is the requested one whenever the
//! topic publishes faster, whatever the 4 ms poll's phase.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::Layout as _;
use bus::{CellStatus, CompliantReference, Heartbeat, Process, RobotState, WrenchState};
use clap::Args;
use dq::UnitDualQuat;
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};
use serde_json::{Value, json};

use super::decode::Decode;
use super::{AnyMessage, CellArg, POLL, input, source};
use crate::CliError;

/// Arguments of `cellctl bridge`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  \
cellctl bridge                      # then in Foxglove: Open connection, ws://localhost:8765\n  \
cellctl bridge --port 9000 --rate 30 --cell test1\n\n\
Channels: /tf (x, x_c, x_d and the arm's joint frames link0..link7, parent frame world), \
/state, /reference, /wrench (the bus messages as JSON, as `cellctl record` writes them), \
/joints, /errors, /stats (plottable JSON), /log (the supervisor's status when it changes). \
Timestamps are UTC ns: the messages' header timestamps (CLOCK_MONOTONIC, kept in the JSON \
payloads) plus one offset per run, given in the server info's metadata \
(monotonic_to_utc_offset_ns). --rate paces in the messages' own time. A client that subscribes \
to /log gets the current status at once. The bridge only \
subscribes: a slow bridge or client loses samples, the cell never waits for it.\n\n\
Exit status: 0 ok (Ctrl-C), 1 the server or shared memory failed (the port is taken), 2 bad \
input, 3 no such cell.")]
pub struct BridgeArgs {
    /// The TCP port of the WebSocket server (0: any free one, printed).
    #[arg(long, value_name = "PORT", default_value_t = 8765)]
    port: u16,
    /// The address to listen on (0.0.0.0 for other machines; there is no authentication).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    host: String,
    /// Messages per second at most on each channel from the state, reference and wrench
    /// topics (0: every message).
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    rate: f64,
    /// The cell's configuration, for the robot description (the joint frames).
    #[arg(long, value_name = "FILE", default_value = "config/cell.toml")]
    config: String,
    #[command(flatten)]
    cell: CellArg,
}

/// The pose of a message's `[f64; 8]`, or none (said on stderr the first time, with the
/// topic and why) when it is not one.
fn pose(v: &[f64; 8], what: &str, warned: &mut bool) -> Option<UnitDualQuat> {
    match UnitDualQuat::try_from_array(v) {
        Ok(x) => Some(x),
        Err(e) => {
            if !*warned {
                eprintln!(
                    "cellctl bridge: {what} is not a pose ({e}): its frames and errors are                      skipped (said once)"
                );
                *warned = true;
            }
            None
        }
    }
}

fn stamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    // below 10^9: fits
    let nsec = (ns % 1_000_000_000) as u32;
    Timestamp::new(sec, nsec)
}

/// A frame transform from `world` to `child` at pose `x`.
#[must_use]
pub fn transform(child: &str, x: &UnitDualQuat, ns: u64) -> FrameTransform {
    let p = x.translation();
    let r = x.rotation().vec4();
    FrameTransform {
        timestamp: Some(stamp(ns)),
        parent_frame_id: "world".to_string(),
        child_frame_id: child.to_string(),
        translation: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }),
        rotation: Some(Quaternion {
            w: r[0],
            x: r[1],
            y: r[2],
            z: r[3],
        }),
    }
}

/// The error from `b` to `a`: translation `p_a - p_b` (m), its norm, and the rotation angle
/// of `b^* a` in [0, pi] (q and -q are the same rotation).
#[must_use]
pub fn pose_error(a: &UnitDualQuat, b: &UnitDualQuat) -> Value {
    let d = a.translation() - b.translation();
    let r = b.rotation().conj() * a.rotation();
    let w = r.vec4()[0].abs().min(1.0);
    let angle = 2.0 * w.acos();
    json!({"xyz_m": [d[0], d[1], d[2]], "norm_m": d.norm(), "angle_rad": angle})
}

/// Paces one channel at a rate in the messages' own time (their header stamps, ns): a message
/// is sent when its stamp reaches the due time, and the next due time is the previous one plus
/// the period (not the send's time plus the period, which loses up to a poll per period). After
/// a stall of more than one period the schedule is re-anchored at the message that ends it (no
/// burst to catch up), and a stamp more than a period before the due time (the stamps went back:
/// a restarted publisher) re-anchors it too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pacer {
    period_ns: u64,
    next_ns: Option<u64>,
}

impl Pacer {
    /// At most `rate_hz` messages a second; 0 (or not a positive finite number): every message.
    #[must_use]
    pub fn new(rate_hz: f64) -> Pacer {
        let period_ns = if rate_hz.is_finite() && rate_hz > 0.0 {
            // saturates for rates below 1e-10 Hz: one message, then none for 584 years
            (1e9 / rate_hz).round() as u64
        } else {
            0
        };
        Pacer {
            period_ns,
            next_ns: None,
        }
    }

    /// True iff the message stamped `t_ns` is to be sent (and then the schedule moves on).
    pub fn due(&mut self, t_ns: u64) -> bool {
        let period = self.period_ns;
        if period == 0 {
            return true;
        }
        let next = match self.next_ns {
            Some(next) if t_ns < next => {
                if next - t_ns <= period {
                    return false;
                }
                // the stamps went back
                t_ns.saturating_add(period)
            }
            Some(next) => {
                let after = next.saturating_add(period);
                if t_ns >= after {
                    t_ns.saturating_add(period)
                } else {
                    after
                }
            }
            None => t_ns.saturating_add(period),
        };
        self.next_ns = Some(next);
        true
    }
}

/// The supervisor's last status as logged, for a client that subscribes to `/log` later.
type LastLog = Arc<Mutex<Option<(Log, u64)>>>;

/// Sends the current status to each client as it subscribes to `/log`, so that a late client's
/// Log panel shows the cell's state at once, not only from its next change.
struct LateJoiner {
    log: Arc<Channel<Log>>,
    last: LastLog,
}

impl ServerListener for LateJoiner {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() != "/log" {
            return;
        }
        let (Some(sink), Ok(last)) = (client.sink_id(), self.last.lock()) else {
            return;
        };
        if let Some((log, t)) = last.as_ref() {
            self.log
                .log_with_meta_to_sink(log, PartialMetadata::with_log_time(*t), Some(sink));
        }
    }
}

struct Channels {
    tf: Channel<FrameTransforms>,
    log: Arc<Channel<Log>>,
    json: HashMap<&'static str, Arc<RawChannel>>,
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &'static str,
    schema_name: &str,
    schema: &Value,
) -> Result<Arc<RawChannel>, CliError> {
    let data = serde_json::to_vec(schema)
        .map_err(|e| CliError::Output(format!("the schema of {topic}: {e}")))?;
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(schema_name, "jsonschema", data))
        .build_raw()
        .map_err(|e| CliError::Output(format!("the channel {topic}: {e}")))
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Channels, CliError> {
        use super::jsonschema::message_schema;
        let mut json = HashMap::new();
        json.insert(
            "/state",
            json_channel(
                ctx,
                "/state",
                RobotState::TYPE_NAME,
                &message_schema::<RobotState>(),
            )?,
        );
        json.insert(
            "/reference",
            json_channel(
                ctx,
                "/reference",
                CompliantReference::TYPE_NAME,
                &message_schema::<CompliantReference>(),
            )?,
        );
        json.insert(
            "/wrench",
            json_channel(
                ctx,
                "/wrench",
                WrenchState::TYPE_NAME,
                &message_schema::<WrenchState>(),
            )?,
        );
        json.insert(
            "/joints",
            json_channel(ctx, "/joints", "dqcell.bridge.Joints", &joints_schema())?,
        );
        json.insert(
            "/errors",
            json_channel(ctx, "/errors", "dqcell.bridge.Errors", &errors_schema())?,
        );
        json.insert(
            "/gains",
            json_channel(
                ctx,
                "/gains",
                bus::AdmittanceGainsInForce::TYPE_NAME,
                &message_schema::<bus::AdmittanceGainsInForce>(),
            )?,
        );
        json.insert(
            "/conditioning",
            json_channel(
                ctx,
                "/conditioning",
                bus::InnerLoopConditioning::TYPE_NAME,
                &message_schema::<bus::InnerLoopConditioning>(),
            )?,
        );
        json.insert(
            "/stats",
            json_channel(ctx, "/stats", "dqcell.bridge.Stats", &stats_schema())?,
        );
        Ok(Channels {
            tf: ctx.channel_builder("/tf").build::<FrameTransforms>(),
            log: Arc::new(ctx.channel_builder("/log").build::<Log>()),
            json,
        })
    }

    fn json(&self, topic: &str, v: &Value, ns: u64) {
        if let Some(c) = self.json.get(topic)
            && c.has_sinks()
            && let Ok(bytes) = serde_json::to_vec(v)
        {
            c.log_with_meta(&bytes, foxglove::PartialMetadata::with_log_time(ns));
        }
    }
}

/// The schema of `/joints`: `q`, `qd`, `tau` of 0 up to [`bus::MAX_JOINTS`] joints (as many as
/// the state's `n` says, at most the capacity), and the state's sequence.
#[must_use]
pub fn joints_schema() -> Value {
    let fullest = RobotState {
        n: bus::MAX_JOINTS as u32,
        ..RobotState::default()
    };
    titled(
        super::jsonschema::schema_up_to(&joints(&fullest)),
        "dqcell.bridge.Joints",
        "q, qd, tau of the joints the state uses (rad, rad/s, N m), and its sequence",
    )
}

/// The schema of `/stats`: per loop (`servo`, `admittance`, `supervisor`, `sim`; a loop not
/// heard from yet is left out) its cycle statistics in us, as [`cycle_us`] writes them.
#[must_use]
pub fn stats_schema() -> Value {
    let one = super::jsonschema::schema_of(&cycle_us(&bus::CycleStats::default()));
    let mut props = serde_json::Map::new();
    for p in Process::ALL {
        props.insert(p.name().to_string(), one.clone());
    }
    titled(
        json!({"type": "object", "properties": props, "additionalProperties": false}),
        "dqcell.bridge.Stats",
        "once a second, every loop's cycle statistics (lateness and compute percentiles in us)",
    )
}

/// The schema of `/errors`.
#[must_use]
pub fn errors_schema() -> Value {
    let x = UnitDualQuat::IDENTITY;
    titled(
        super::jsonschema::schema_of(&errors(&x, &x, &x, 0, 0)),
        "dqcell.bridge.Errors",
        "x against x_c (tracking) and x_c against x_d (compliance): translation in m, rotation \
         angle in rad",
    )
}

fn titled(mut s: Value, title: &str, description: &str) -> Value {
    if let Value::Object(m) = &mut s {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(title));
        m.insert("description".into(), json!(description));
    }
    s
}

fn joints(s: &RobotState) -> Value {
    let n = (s.n as usize).min(bus::MAX_JOINTS);
    json!({
        "sequence": s.header.sequence,
        "q": &s.q[..n],
        "qd": &s.qd[..n],
        "tau": &s.tau[..n],
    })
}

fn errors(
    x: &UnitDualQuat,
    x_c: &UnitDualQuat,
    x_d: &UnitDualQuat,
    state: u64,
    reference: u64,
) -> Value {
    json!({
        "state_sequence": state,
        "reference_sequence": reference,
        "tracking": pose_error(x, x_c),
        "compliance": pose_error(x_c, x_d),
    })
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

fn cycle_us(c: &bus::CycleStats) -> Value {
    json!({
        "cycles": c.cycles,
        "overruns": c.overruns,
        "lateness_p50_us": us(c.lateness_p50_ns),
        "lateness_p99_us": us(c.lateness_p99_ns),
        "lateness_max_us": us(c.lateness_max_ns),
        "compute_p50_us": us(c.compute_p50_ns),
        "compute_p99_us": us(c.compute_p99_ns),
        "compute_max_us": us(c.compute_max_ns),
    })
}

/// The status as a log entry stamped `t_ns` (UTC).
fn status_log(s: &CellStatus, t_ns: u64) -> Log {
    use foxglove::messages::log::Level;
    let level = match s.state {
        CellStatus::RUNNING => Level::Info,
        CellStatus::HOLDING => Level::Warning,
        CellStatus::STOPPED => Level::Error,
        _ => Level::Debug,
    };
    let mut message = format!(
        "{}: {} (cause {})",
        super::decode::cell_state(s.state),
        s.text(),
        s.cause
    );
    if s.cause != 0 {
        message.push_str(&format!(", limit {} value {}", s.limit, s.value));
    }
    message.push_str(&format!(
        "; alive: {}",
        super::decode::processes(s.alive).join(", ")
    ));
    Log {
        timestamp: Some(stamp(t_ns)),
        level: level as i32,
        message,
        name: "supervisor".to_string(),
        file: String::new(),
        line: 0,
    }
}

/// The arm's forward kinematics, for the joint frames.
struct Arm {
    chain: model::SerialChain,
    data: model::ChainData,
    warned: bool,
}

impl Arm {
    /// `world` to `link<i>` for every joint frame at the joints of `s`, stamped `t_ns` (none if
    /// they do not fit the description; said once).
    fn frames(&mut self, s: &RobotState, t_ns: u64, out: &mut Vec<FrameTransform>) {
        let n = (s.n as usize).min(bus::MAX_JOINTS);
        match model::kinematics::forward_kinematics(&self.chain, &mut self.data, &s.q[..n]) {
            Ok(_) => {
                let mut i = 0;
                while let Some(k) = self.data.joint_frame(i) {
                    out.push(transform(&format!("link{i}"), k, t_ns));
                    i += 1;
                }
            }
            Err(e) => {
                if !self.warned {
                    eprintln!(
                        "cellctl bridge: no joint frames: the state's {n} joints do not fit the \
                         robot description ({e})"
                    );
                    self.warned = true;
                }
            }
        }
    }
}

/// Runs `cellctl bridge`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &BridgeArgs) -> Result<(), CliError> {
    if !args.rate.is_finite() || args.rate < 0.0 {
        return Err(input(format!(
            "--rate {}: must be a number >= 0",
            args.rate
        )));
    }
    let pacer = Pacer::new(args.rate);
    let mut arm = match super::goal_cmd::serial_chain_of(&args.config) {
        Ok(chain) => {
            let data = model::ChainData::new(&chain);
            Some(Arm {
                chain,
                data,
                warned: false,
            })
        }
        Err(why) => {
            eprintln!("cellctl bridge: no joint frames (no robot description: {why})");
            None
        }
    };
    super::install_stop_handler();
    let name = args.cell.cell.clone();
    let cell = source(&name)?;
    // the reference before the state: each pass drains up to a queue of states (64), whose
    // frames then carry the newest x_c and x_d, from the first pass on
    let topics = [
        "reference",
        "state",
        "wrench",
        "status",
        "heartbeat",
        "admittance/gains_in_force",
        "servo/conditioning",
    ];
    let mut subs = Vec::with_capacity(topics.len());
    for t in topics {
        subs.push(cell.subscribe_any(t)?);
    }

    let ctx = Context::new();
    let channels = Channels::new(&ctx)?;
    // one offset for the whole run, taken before the first message is sent (the cell host's,
    // from its gateway, when the cell is remote)
    let utc = cell.utc_offset();
    let last_log: LastLog = Arc::new(Mutex::new(None));
    let server = foxglove::WebSocketServer::new()
        .name(format!("dqcell cell {name}"))
        .server_info(utc.metadata().into_iter().collect())
        .listener(Arc::new(LateJoiner {
            log: Arc::clone(&channels.log),
            last: Arc::clone(&last_log),
        }))
        .bind(args.host.clone(), args.port)
        .context(&ctx)
        .start_blocking()
        .map_err(|e| {
            CliError::Output(format!(
                "cannot start the WebSocket server on {}:{}: {e}",
                args.host, args.port
            ))
        })?;
    crate::print_line(&format!(
        "bridge: cell \"{name}\" on ws://{}:{} (Foxglove: Open connection, Foxglove WebSocket); \
         Ctrl-C stops",
        args.host,
        server.port()
    ))?;

    let mut last_state: Option<RobotState> = None;
    let mut last_ref: Option<CompliantReference> = None;
    let mut last_status: Option<(u32, u32, String)> = None;
    let mut stats: serde_json::Map<String, Value> = serde_json::Map::new();
    let mut pacers: HashMap<&'static str, Pacer> = HashMap::new();
    let mut next_stats = Instant::now();
    let mut pending: Vec<Box<dyn AnyMessage>> = Vec::new();
    let mut frames: Vec<FrameTransform> = Vec::new();
    let mut warned_pose = false;
    let mut due = |key: &'static str, t_ns: u64| pacers.entry(key).or_insert(pacer).due(t_ns);
    while !super::stopped() {
        for sub in &mut subs {
            pending.clear();
            sub.poll(&mut pending)?;
            for m in &pending {
                let any_msg = m.as_any();
                if let Some(s) = any_msg.downcast_ref::<RobotState>() {
                    last_state = Some(*s);
                    stats.insert("servo".into(), cycle_us(&s.cycle));
                    if !s.header.is_valid() || !due("state", s.header.timestamp_ns) {
                        continue;
                    }
                    let ns = utc.utc(s.header.timestamp_ns);
                    channels.json("/state", &Decode::json(s), ns);
                    channels.json("/joints", &joints(s), ns);
                    // a state whose pose is no pose has no frames and no errors; a reference
                    // whose x_c or x_d is none, no x_c, x_d and errors
                    let Some(x) = pose(&s.pose, "the state's pose", &mut warned_pose) else {
                        continue;
                    };
                    let reference = last_ref.filter(|r| r.header.is_valid()).and_then(|r| {
                        let x_c = pose(&r.x, "the reference's x_c", &mut warned_pose)?;
                        let x_d = pose(&r.goal, "the reference's x_d", &mut warned_pose)?;
                        Some((r.header.sequence, x_c, x_d))
                    });
                    if channels.tf.has_sinks() {
                        frames.clear();
                        frames.push(transform("x", &x, ns));
                        if let Some((_, x_c, x_d)) = &reference {
                            frames.push(transform("x_c", x_c, ns));
                            frames.push(transform("x_d", x_d, ns));
                        }
                        if let Some(a) = arm.as_mut() {
                            a.frames(s, ns, &mut frames);
                        }
                        channels.tf.log_with_time(
                            &FrameTransforms {
                                transforms: std::mem::take(&mut frames),
                            },
                            ns,
                        );
                    }
                    if let Some((sequence, x_c, x_d)) = &reference {
                        channels.json(
                            "/errors",
                            &errors(&x, x_c, x_d, s.header.sequence, *sequence),
                            ns,
                        );
                    }
                } else if let Some(r) = any_msg.downcast_ref::<CompliantReference>() {
                    last_ref = Some(*r);
                    if due("reference", r.header.timestamp_ns) {
                        let ns = utc.utc(r.header.timestamp_ns);
                        channels.json("/reference", &Decode::json(r), ns);
                    }
                } else if let Some(w) = any_msg.downcast_ref::<WrenchState>() {
                    if due("wrench", w.header.timestamp_ns) {
                        let ns = utc.utc(w.header.timestamp_ns);
                        channels.json("/wrench", &Decode::json(w), ns);
                    }
                } else if let Some(s) = any_msg.downcast_ref::<CellStatus>() {
                    let key = (s.state, s.cause, s.text().to_string());
                    if last_status.as_ref() != Some(&key) {
                        // logged once per change; a client that subscribes later gets the last
                        // one then (LateJoiner)
                        let ns = utc.utc(s.header.timestamp_ns);
                        let log = status_log(s, ns);
                        channels.log.log_with_time(&log, ns);
                        if let Ok(mut last) = last_log.lock() {
                            *last = Some((log, ns));
                        }
                        last_status = Some(key);
                    }
                } else if let Some(g) = any_msg.downcast_ref::<bus::AdmittanceGainsInForce>() {
                    // every one: a change of gains is rare and each answer matters
                    channels.json("/gains", &Decode::json(g), g.header.timestamp_ns);
                } else if let Some(c) = any_msg.downcast_ref::<bus::InnerLoopConditioning>() {
                    channels.json("/conditioning", &Decode::json(c), c.header.timestamp_ns);
                } else if let Some(h) = any_msg.downcast_ref::<Heartbeat>()
                    && let Some(p) = h.sender().filter(|p| *p != Process::Servo)
                {
                    stats.insert(p.name().into(), cycle_us(&h.cycle));
                }
            }
        }
        if Instant::now() >= next_stats && !stats.is_empty() {
            let ns = last_state.map_or_else(bus::monotonic_ns, |s| s.header.timestamp_ns);
            channels.json("/stats", &Value::Object(stats.clone()), utc.utc(ns));
            next_stats = Instant::now() + Duration::from_secs(1);
        }
        // every pass drains the queues; the next one comes a poll later, whatever this one found
        std::thread::sleep(POLL);
    }
    drop(subs);
    server.stop().wait_blocking();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dq::{UnitQuat, Vec3};

    #[test]
    fn a_transform_carries_the_pose() {
        let r = UnitQuat::exp(&Vec3::new(0.0, 0.0, 0.3));
        let x = UnitDualQuat::from_rotation_translation(&r, &Vec3::new(0.1, -0.2, 0.5));
        let t = transform("x", &x, 3_000_000_007);
        let p = t.translation.unwrap();
        assert!(
            (p.x - 0.1).abs() < 1e-12 && (p.y + 0.2).abs() < 1e-12 && (p.z - 0.5).abs() < 1e-12
        );
        let q = t.rotation.unwrap();
        assert!((q.w - 0.3f64.cos()).abs() < 1e-12 && (q.z - 0.3f64.sin()).abs() < 1e-12);
        assert_eq!(t.timestamp.unwrap(), Timestamp::new(3, 7));
        assert_eq!(t.parent_frame_id, "world");
    }

    #[test]
    fn pose_errors() {
        let a = UnitDualQuat::from_rotation_translation(
            &UnitQuat::exp(&Vec3::new(0.1, 0.0, 0.0)),
            &Vec3::new(0.0, 0.0, 0.01),
        );
        let e = pose_error(&a, &UnitDualQuat::IDENTITY);
        assert!((e["norm_m"].as_f64().unwrap() - 0.01).abs() < 1e-12);
        assert!((e["angle_rad"].as_f64().unwrap() - 0.2).abs() < 1e-9);
        let z = pose_error(&a, &a);
        assert!(z["norm_m"].as_f64().unwrap() < 1e-12);
        assert!(z["angle_rad"].as_f64().unwrap() < 1e-6);
    }

    /// The messages a pacer at `rate` lets through of a topic stamped `stamps` (ns), and the
    /// rate they make over the stamps' span.
    fn paced(rate: f64, stamps: &[u64]) -> (Vec<u64>, f64) {
        let mut p = Pacer::new(rate);
        let sent: Vec<u64> = stamps.iter().copied().filter(|t| p.due(*t)).collect();
        let span = (stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9;
        let hz = sent.len() as f64 / span;
        (sent, hz)
    }

    /// A pseudo-random sequence in [0, 1) (xorshift), for jittered stamps.
    fn jitter(n: usize) -> Vec<f64> {
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect()
    }

    #[test]
    fn the_pacer_keeps_the_rate_of_a_faster_topic() {
        // a 1 kHz topic with up to 0.3 ms of jitter, 20 s; and a lockstep-like one of uneven
        // intervals (0.1 to 0.5 ms)
        let j = jitter(20_000);
        let steady: Vec<u64> = (0..20_000u64)
            .map(|k| 1_000_000_000 + k * 1_000_000 + (j[k as usize] * 300_000.0) as u64)
            .collect();
        let mut t = 5_000_000_000u64;
        let uneven: Vec<u64> = j
            .iter()
            .map(|u| {
                t += 100_000 + (u * 400_000.0) as u64;
                t
            })
            .collect();
        for stamps in [&steady, &uneven] {
            for rate in [50.0, 100.0, 200.0, 333.0] {
                let (sent, hz) = paced(rate, stamps);
                assert!((hz / rate - 1.0).abs() < 0.005, "{rate} Hz: {hz} Hz");
                // evenly: no interval below a period less the topic's own spacing
                let min = sent.windows(2).map(|w| w[1] - w[0]).min().unwrap();
                assert!(min as f64 >= 1e9 / rate - 1.3e6, "{rate} Hz: {min} ns");
            }
        }
        // the old schedule (next = the send's time + the period, checked at 4 ms polls) is what
        // the issue measured: 200 Hz gave about 125
        let mut next = 0u64;
        let mut old = 0;
        for poll in (0..20_000_000_000u64).step_by(4_300_000) {
            if poll >= next {
                old += 1;
                next = poll + 5_000_000;
            }
        }
        let old_hz = old as f64 / 20.0;
        assert!(old_hz < 130.0, "{old_hz}");
    }

    #[test]
    fn the_pacer_sends_all_of_a_slower_topic_and_does_not_burst_after_a_stall() {
        // 50 Hz asked of a 20 Hz topic: every message
        let slow: Vec<u64> = (0..100u64).map(|k| k * 50_000_000).collect();
        let (sent, _) = paced(50.0, &slow);
        assert_eq!(sent.len(), slow.len());
        // 100 Hz of a 1 kHz topic that stalls for 0.5 s: after the stall the first message
        // goes, then one per 10 ms again (no catching up)
        let mut stamps: Vec<u64> = (0..1000u64).map(|k| k * 1_000_000).collect();
        stamps.extend((1500..2500u64).map(|k| k * 1_000_000));
        let (sent, _) = paced(100.0, &stamps);
        let after: Vec<u64> = sent
            .iter()
            .copied()
            .filter(|t| *t >= 1_500_000_000)
            .collect();
        assert_eq!(after[0], 1_500_000_000);
        assert!(
            after.windows(2).all(|w| w[1] - w[0] == 10_000_000),
            "{after:?}"
        );
        assert_eq!(after.len(), 100);
        // stamps that go back (a restarted publisher) start a new schedule
        let mut p = Pacer::new(10.0);
        assert!(p.due(5_000_000_000));
        assert!(!p.due(5_050_000_000));
        assert!(p.due(1_000_000_000));
        assert!(!p.due(1_050_000_000));
        assert!(p.due(1_100_000_000));
        // 0: every message
        let mut all = Pacer::new(0.0);
        assert!((0..10).all(|k| all.due(k)));
    }

    fn violations(schema: &Value, v: &Value) -> Vec<String> {
        let validator = ::jsonschema::validator_for(schema).unwrap();
        validator.iter_errors(v).map(|e| e.to_string()).collect()
    }

    #[test]
    fn the_bridges_own_channels_validate_against_their_schemas() {
        let joints_s = joints_schema();
        for n in [0u32, 1, 6, 7, 8, 1_000_000] {
            let s = RobotState {
                n,
                q: [0.5; bus::MAX_JOINTS],
                ..RobotState::default()
            };
            let v = joints(&s);
            let e = violations(&joints_s, &v);
            assert!(e.is_empty(), "n = {n}: {e:?}");
            let want = (n as usize).min(bus::MAX_JOINTS);
            assert_eq!(v["q"].as_array().unwrap().len(), want);
        }
        let mut eight = joints(&RobotState::default());
        eight["q"] = json!(vec![0.0; 8]);
        assert!(!violations(&joints_s, &eight).is_empty());

        let stats_s = stats_schema();
        let c = bus::CycleStats {
            cycles: 1000,
            overruns: 2,
            lateness_p50_ns: 12_000,
            lateness_p99_ns: 40_000,
            lateness_max_ns: 90_000,
            compute_p50_ns: 3_000,
            compute_p99_ns: 8_000,
            compute_max_ns: 20_000,
        };
        let mut stats = serde_json::Map::new();
        assert!(violations(&stats_s, &Value::Object(stats.clone())).is_empty());
        for p in ["servo", "admittance", "supervisor", "sim"] {
            stats.insert(p.into(), cycle_us(&c));
            assert!(violations(&stats_s, &Value::Object(stats.clone())).is_empty());
        }
        assert_eq!(
            stats_s["properties"]["servo"]["properties"]["lateness_p99_us"]["type"],
            "number"
        );
        stats.insert("nobody".into(), cycle_us(&c));
        assert!(!violations(&stats_s, &Value::Object(stats)).is_empty());

        let x = UnitDualQuat::from_rotation_translation(
            &UnitQuat::exp(&Vec3::new(0.1, 0.2, 0.0)),
            &Vec3::new(0.3, 0.0, 0.1),
        );
        let e = errors(&x, &UnitDualQuat::IDENTITY, &x, 4, 5);
        assert!(violations(&errors_schema(), &e).is_empty());
    }

    #[test]
    fn a_hold_is_a_warning() {
        let mut s = CellStatus {
            state: CellStatus::HOLDING,
            cause: 431,
            limit: 150.0,
            value: 200.0,
            ..CellStatus::default()
        };
        s.set_text("force limit");
        let l = status_log(&s, 0);
        assert_eq!(l.level, foxglove::messages::log::Level::Warning as i32);
        assert!(
            l.message.contains("force limit") && l.message.contains("limit 150"),
            "{}",
            l.message
        );
    }
}
