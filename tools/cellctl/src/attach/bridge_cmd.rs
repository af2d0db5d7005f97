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
//! - `/log` (`foxglove.Log`): the supervisor's status, when it changes.
//!
//! Timestamps (`log time` and the transforms' own) are the messages' header timestamps,
//! `CLOCK_MONOTONIC` in ns, as in `cellctl record`.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus::Layout as _;
use bus::{CellStatus, CompliantReference, Heartbeat, Process, RobotState, WrenchState};
use clap::Args;
use dq::UnitDualQuat;
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3};
use foxglove::{Channel, Context, RawChannel, Schema};
use serde_json::{Value, json};

use super::decode::Decode;
use super::{AnyMessage, CellArg, POLL, attach, input};
use crate::CliError;

/// Arguments of `cellctl bridge`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  \
cellctl bridge                      # then in Foxglove: Open connection, ws://localhost:8765\n  \
cellctl bridge --port 9000 --rate 30 --cell test1\n\n\
Channels: /tf (x, x_c, x_d and the arm's joint frames link0..link7, parent frame world), \
/state, /reference, /wrench (the bus messages as JSON, as `cellctl record` writes them), \
/joints, /errors, /stats (plottable JSON), /log (the supervisor's status when it changes). \
Timestamps are the messages' header timestamps (CLOCK_MONOTONIC, ns). The bridge only \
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

struct Channels {
    tf: Channel<FrameTransforms>,
    log: Channel<Log>,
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
        use super::jsonschema::{message_schema, schema_of};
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
        let state = RobotState {
            n: 1,
            ..RobotState::default()
        };
        json.insert(
            "/joints",
            json_channel(
                ctx,
                "/joints",
                "dqcell.bridge.Joints",
                &schema_of(&joints(&state)),
            )?,
        );
        let x = UnitDualQuat::IDENTITY;
        json.insert(
            "/errors",
            json_channel(
                ctx,
                "/errors",
                "dqcell.bridge.Errors",
                &schema_of(&errors(&x, &x, &x, 0, 0)),
            )?,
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
            json_channel(
                ctx,
                "/stats",
                "dqcell.bridge.Stats",
                &json!({"type": "object"}),
            )?,
        );
        Ok(Channels {
            tf: ctx.channel_builder("/tf").build::<FrameTransforms>(),
            log: ctx.channel_builder("/log").build::<Log>(),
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

fn status_log(s: &CellStatus) -> Log {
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
        timestamp: Some(stamp(s.header.timestamp_ns)),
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
    /// `world` to `link<i>` for every joint frame at the joints of `s` (none if they do not fit
    /// the description; said once).
    fn frames(&mut self, s: &RobotState, out: &mut Vec<FrameTransform>) {
        let n = (s.n as usize).min(bus::MAX_JOINTS);
        match model::kinematics::forward_kinematics(&self.chain, &mut self.data, &s.q[..n]) {
            Ok(_) => {
                let mut i = 0;
                while let Some(k) = self.data.joint_frame(i) {
                    out.push(transform(&format!("link{i}"), k, s.header.timestamp_ns));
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
    let min_interval = if args.rate > 0.0 {
        Duration::from_secs_f64(1.0 / args.rate)
    } else {
        Duration::ZERO
    };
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
    let (cell, _) = attach(&name)?;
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
        subs.push(super::subscribe_any(&cell, t)?);
    }

    let ctx = Context::new();
    let channels = Channels::new(&ctx)?;
    let server = foxglove::WebSocketServer::new()
        .name(format!("dqcell cell {name}"))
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
    let mut next_pub: HashMap<&'static str, Instant> = HashMap::new();
    let mut next_stats = Instant::now();
    let mut pending: Vec<Box<dyn AnyMessage>> = Vec::new();
    let mut frames: Vec<FrameTransform> = Vec::new();
    let mut warned_pose = false;
    let mut due = |key: &'static str| {
        let now = Instant::now();
        match next_pub.get(key) {
            Some(t) if now < *t => false,
            _ => {
                next_pub.insert(key, now + min_interval);
                true
            }
        }
    };
    while !super::stopped() {
        for sub in &mut subs {
            pending.clear();
            sub.poll(&mut pending)?;
            for m in &pending {
                let any_msg = m.as_any();
                if let Some(s) = any_msg.downcast_ref::<RobotState>() {
                    last_state = Some(*s);
                    stats.insert("servo".into(), cycle_us(&s.cycle));
                    if !s.header.is_valid() || !due("state") {
                        continue;
                    }
                    let ns = s.header.timestamp_ns;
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
                            a.frames(s, &mut frames);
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
                    if due("reference") {
                        channels.json("/reference", &Decode::json(r), r.header.timestamp_ns);
                    }
                } else if let Some(w) = any_msg.downcast_ref::<WrenchState>() {
                    if due("wrench") {
                        channels.json("/wrench", &Decode::json(w), w.header.timestamp_ns);
                    }
                } else if let Some(s) = any_msg.downcast_ref::<CellStatus>() {
                    let key = (s.state, s.cause, s.text().to_string());
                    if last_status.as_ref() != Some(&key) {
                        // logged once per change; a client that connects later sees the next
                        channels
                            .log
                            .log_with_time(&status_log(s), s.header.timestamp_ns);
                        if channels.log.has_sinks() {
                            last_status = Some(key);
                        }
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
            channels.json("/stats", &Value::Object(stats.clone()), ns);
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
        let l = status_log(&s);
        assert_eq!(l.level, foxglove::messages::log::Level::Warning as i32);
        assert!(
            l.message.contains("force limit") && l.message.contains("limit 150"),
            "{}",
            l.message
        );
    }
}
