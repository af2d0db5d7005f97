//! `cellctl admittance --replay FILE.mcap`: a recording of `cellctl record` run again through an
//! admittance law of the closed set (`control::admittance::AdmittanceController`, the step the
//! admittance core runs), with the recording's own gains or other ones.
//!
//! What the core's law took each admittance cycle `k` (the reference's, the wrench state's and
//! the energy account's sequence, the servo cycle answered) is on the bus, and so in the
//! recording: the compensated wrench (`wrench`, `compensated`; zero when the reference was
//! invalid, i.e. the wrench stale, or while the servo held: the core closes the law's port
//! then), the goal `x_d` (`reference`, `goal`), the end-effector's orientation `r_eff` (`state`,
//! `pose`, of the same cycle), the law's step `dt` and its gains (`admittance/gains_in_force`:
//! `period_ns`, and the gain changes applied, from their `cycle` on). The replay starts at the
//! first cycle the servo tracks a valid reference, from the recorded `x_c` there (`x_cd = x_c^*
//! x_d`) at rest (`zeta = 0`: record from an arm at rest, before the push), and steps every
//! later cycle. The goal's derivatives do not enter `x_c` (only the reference's), so they are
//! not needed.
//!
//! Not replayed: a re-anchoring while the servo held (x_c put back at the arm: the replay keeps
//! the law's own x_c, with the port closed); such cycles are counted (`held_cycles`).

use std::collections::BTreeMap;
use std::path::Path;

use control::admittance::{AdmittanceController, AdmittanceInput, AdmittanceLaw, PoseTrajectory};
use dq::{PureDualQuat, UnitDualQuat, Vec6};
use serde_json::{Value, json};

use crate::CliError;
use crate::attach::gains_cmd::law_of;

fn input(m: impl Into<String>) -> CliError {
    CliError::Input(m.into())
}

/// One admittance cycle of a recording.
#[derive(Clone, Copy, Debug)]
pub struct RecordedCycle {
    /// The servo cycle answered (`k`).
    pub cycle: u64,
    /// The compensated wrench the law took, `[f; m]` (zero when its port was closed).
    pub wrench: [f64; 6],
    /// The goal `x_d`.
    pub x_d: UnitDualQuat,
    /// The measured pose (for `r_eff`).
    pub x: UnitDualQuat,
    /// The recorded `x_c`, if the reference of this cycle was recorded.
    pub x_c: Option<UnitDualQuat>,
    /// Whether the reference was valid and the servo tracked (the law's port open).
    pub tracking: bool,
    /// Whether the servo held (the core then closes the port and may re-anchor x_c).
    pub held: bool,
}

/// What a recording holds for a replay.
#[derive(Clone, Debug)]
pub struct RecordedRun {
    /// The law's step (s), from `period_ns`.
    pub dt: f64,
    /// The gains in force at the first cycle replayed.
    pub law: AdmittanceLaw,
    /// The gain changes applied during the recording: `(first cycle, law)`.
    pub changes: Vec<(u64, AdmittanceLaw)>,
    /// The cycles, in order, from the first the servo tracks.
    pub cycles: Vec<RecordedCycle>,
    /// Cycles whose wrench, goal or pose was not recorded (the previous one's was used).
    pub gaps: u64,
    /// The first cycle after a loss of the recorder (a message of it missing, or whole
    /// admittance cycles missing before it: a step between cycles of twice the usual one); the
    /// replay is exact (to rounding) before it, approximate after.
    pub first_gap: Option<u64>,
}

fn array<const N: usize>(v: &Value, key: &str) -> Option<[f64; N]> {
    let a = v.get(key)?.as_array()?;
    if a.len() != N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    Some(out)
}

fn pose(v: &Value, key: &str) -> Option<UnitDualQuat> {
    UnitDualQuat::try_from_array(&array::<8>(v, key)?).ok()
}

fn seq(v: &Value) -> Option<u64> {
    v["header"]["sequence"].as_u64()
}

fn valid(v: &Value) -> bool {
    v["header"]["valid"].as_u64() == Some(1)
}

/// The messages of `topics` (channel names `/<topic>`) of an MCAP file, as JSON, in file order.
///
/// # Errors
/// Not readable, not MCAP, a message that is not JSON (2).
pub fn read_topics(path: &Path, topics: &[&str]) -> Result<BTreeMap<String, Vec<Value>>, CliError> {
    let bytes = std::fs::read(path).map_err(|e| input(format!("{}: {e}", path.display())))?;
    if !bytes.starts_with(crate::attach::plot_cmd::MCAP_MAGIC) {
        return Err(input(format!(
            "{}: not an MCAP file; record one with `cellctl record -o FILE.mcap`",
            path.display()
        )));
    }
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| input(format!("{}: cannot read it as MCAP: {e}", path.display())))?;
    let mut out: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for t in topics {
        out.insert((*t).to_string(), Vec::new());
    }
    for m in stream {
        // a truncated file: what was read is replayed
        let Ok(m) = m else { break };
        let Some(name) = m.channel.topic.strip_prefix('/') else {
            continue;
        };
        let Some(list) = out.get_mut(name) else {
            continue;
        };
        let v: Value = serde_json::from_slice(&m.data).map_err(|e| {
            input(format!(
                "{}: a message of {} is not JSON: {e}",
                path.display(),
                m.channel.topic
            ))
        })?;
        list.push(v);
    }
    Ok(out)
}

/// The gains of a gains-in-force message (JSON).
fn gains_of(v: &Value) -> Option<AdmittanceLaw> {
    let g = bus::AdmittanceGainsInForce {
        law: u32::try_from(v["law"].as_u64()?).ok()?,
        inertia: array::<6>(v, "inertia")?,
        damping: array::<6>(v, "damping")?,
        stiffness: array::<6>(v, "stiffness")?,
        ..bus::AdmittanceGainsInForce::default()
    };
    law_of(&g)
}

/// The replay's input from a recording's messages.
///
/// # Errors
/// A topic the replay needs is missing or has no usable message (2).
pub fn recorded_run(path: &Path) -> Result<RecordedRun, CliError> {
    let topics = read_topics(
        path,
        &["reference", "wrench", "state", "admittance/gains_in_force"],
    )?;
    let missing = |t: &str| {
        input(format!(
            "{}: no {t} messages: record it with the topics reference, wrench, state and \
             admittance/gains_in_force (`cellctl record` takes every topic by default)",
            path.display()
        ))
    };
    let by_cycle = |name: &str| -> BTreeMap<u64, Value> {
        topics[name]
            .iter()
            .filter_map(|v| seq(v).map(|k| (k, v.clone())))
            .collect()
    };
    let references = by_cycle("reference");
    let wrenches = by_cycle("wrench");
    let states = by_cycle("state");
    for (t, m) in [
        ("reference", references.len()),
        ("wrench", wrenches.len()),
        ("state", states.len()),
        (
            "admittance/gains_in_force",
            topics["admittance/gains_in_force"].len(),
        ),
    ] {
        if m == 0 {
            return Err(missing(t));
        }
    }
    // the gains: (cycle from which in force, law), in the order published
    let mut gains: Vec<(u64, AdmittanceLaw, u64)> = Vec::new();
    let mut period_ns = None;
    for v in &topics["admittance/gains_in_force"] {
        if !valid(v) {
            continue;
        }
        let Some(law) = gains_of(v) else { continue };
        period_ns = period_ns.or(v["period_ns"].as_u64().filter(|p| *p > 0));
        let cycle = v["cycle"].as_u64().unwrap_or(0);
        let outcome = v["outcome"].as_u64().unwrap_or(0);
        gains.push((cycle, law, outcome));
    }
    let period_ns = period_ns.ok_or_else(|| missing("valid admittance/gains_in_force"))?;
    // the cycles the admittance ran: those of a reference or a wrench state
    let mut ks: Vec<u64> = references.keys().chain(wrenches.keys()).copied().collect();
    ks.sort_unstable();
    ks.dedup();
    // the usual step between admittance cycles (servo cycles per admittance cycle)
    let mut steps: Vec<u64> = ks.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_unstable();
    let usual = steps.get(steps.len() / 2).copied().unwrap_or(1);
    let mut first_gap = None;
    let mut prev_k: Option<u64> = None;
    let mut cycles = Vec::with_capacity(ks.len());
    let mut gaps = 0;
    let mut last: Option<RecordedCycle> = None;
    for k in ks {
        let r = references.get(&k);
        let w = wrenches.get(&k);
        let s = states.get(&k);
        let x_c = r.filter(|r| valid(r)).and_then(|r| pose(r, "x"));
        let x_d = r.and_then(|r| pose(r, "goal")).or(last.map(|l| l.x_d));
        let x = s.and_then(|s| pose(s, "pose")).or(last.map(|l| l.x));
        let wrench = w.and_then(|w| array::<6>(w, "compensated"));
        // (in real time the servo cycles between two admittance cycles vary by one: a loss is
        // a step of twice the usual one or more)
        let lost_before = prev_k.is_some_and(|p| k - p >= 2 * usual);
        if r.is_none() || w.is_none() || s.is_none() || lost_before {
            gaps += 1;
            if first_gap.is_none() && !cycles.is_empty() {
                first_gap = Some(k);
            }
        }
        prev_k = Some(k);
        let (Some(x_d), Some(x)) = (x_d, x) else {
            continue;
        };
        let held =
            s.is_some_and(|s| s["mode"].as_u64() == Some(u64::from(bus::RobotState::HOLDING)));
        let ref_valid = r.map_or(last.is_some_and(|l| l.tracking), valid);
        let tracking = ref_valid && !held;
        let c = RecordedCycle {
            cycle: k,
            wrench: if tracking {
                wrench.or(last.map(|l| l.wrench)).unwrap_or([0.0; 6])
            } else {
                [0.0; 6]
            },
            x_d,
            x,
            x_c,
            tracking,
            held,
        };
        last = Some(c);
        cycles.push(c);
    }
    // from the first cycle the servo tracks a valid reference (after the start-up tare)
    let start = cycles
        .iter()
        .position(|c| c.tracking && c.x_c.is_some())
        .ok_or_else(|| missing("tracking (valid reference)"))?;
    let cycles = cycles.split_off(start);
    let k0 = cycles[0].cycle;
    let first_gap = first_gap.filter(|g| *g > k0);
    let law = gains
        .iter()
        .rev()
        .find(|(c, _, _)| *c <= k0)
        .or(gains.first())
        .map(|(_, l, _)| l.clone())
        .ok_or_else(|| missing("gains"))?;
    let changes = gains
        .iter()
        .filter(|(c, _, o)| *c > k0 && *o == u64::from(bus::AdmittanceGainsInForce::APPLIED))
        .map(|(c, l, _)| (*c, l.clone()))
        .collect();
    Ok(RecordedRun {
        dt: period_ns as f64 * 1e-9,
        law,
        changes,
        cycles,
        gaps,
        first_gap,
    })
}

/// One replayed cycle.
#[derive(Clone, Copy, Debug)]
pub struct ReplayedCycle {
    /// The servo cycle.
    pub cycle: u64,
    /// Seconds since the first cycle (`dt` per admittance cycle).
    pub t: f64,
    /// The replayed x_c.
    pub x_c: UnitDualQuat,
    /// The recorded x_c.
    pub recorded: Option<UnitDualQuat>,
    /// The law's state and energy (the scenario's sample).
    pub sample: control::admittance::free_body::FreeBodySample,
}

/// The replay of a run.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The law replayed (its first gains).
    pub law: AdmittanceLaw,
    /// Every cycle, the first one (the start) included.
    pub cycles: Vec<ReplayedCycle>,
    /// The rotation the law's x_cd travelled (the integral of `|omega|`), rad.
    pub rotation_travelled: f64,
    /// The largest translation between the replayed and the recorded x_c (m).
    pub max_translation_difference: f64,
    /// The largest rotation angle between them (rad).
    pub max_rotation_difference: f64,
    /// [`Replay::max_translation_difference`] over the cycles before the recording's first
    /// loss ([`RecordedRun::first_gap`]; all of them without one).
    pub max_translation_difference_before_gap: f64,
    /// The cycles replayed before the first loss.
    pub cycles_before_gap: usize,
    /// The recorded gain changes applied (with the recording's own gains) or ignored.
    pub gain_changes: usize,
    /// Whether the recorded gain changes were applied.
    pub changes_applied: bool,
    /// Whether the recording starts at rest, as the replay assumes: the first two recorded x_c
    /// within 1e-12 (m, rad) of each other (a law at rest does not move x_c in a step; one
    /// moving at `zeta` moves it by about `|zeta| dt`).
    pub started_at_rest: bool,
    /// Cycles while the servo held.
    pub held_cycles: u64,
}

/// The distance between two poses: `(translation m, rotation angle rad)`.
#[must_use]
pub fn difference(a: &UnitDualQuat, b: &UnitDualQuat) -> (f64, f64) {
    let d = (a.translation() - b.translation()).norm();
    let phi = (a.rotation().inverse() * b.rotation()).angle();
    let angle = phi.min(2.0 * core::f64::consts::PI - phi).abs();
    (d, angle)
}

/// Replays `run` with `law` (the recording's own when `None`: its gain changes applied at their
/// cycles too).
///
/// # Errors
/// The law refused a step or a gain change (2).
pub fn replay(run: &RecordedRun, law: Option<&AdmittanceLaw>) -> Result<Replay, CliError> {
    let own = law.is_none();
    let first = law.unwrap_or(&run.law).clone();
    let mut c = AdmittanceController::new(&first).map_err(|e| input(format!("the law: {e}")))?;
    let c0 = run.cycles[0];
    let x_c0 = c0.x_c.unwrap_or(c0.x);
    c.reset(x_c0.inverse() * c0.x_d, Vec6::zeros());
    let dt = run.dt;
    let mut out = Vec::with_capacity(run.cycles.len());
    out.push(ReplayedCycle {
        cycle: c0.cycle,
        t: 0.0,
        x_c: x_c0,
        recorded: c0.x_c,
        sample: c.sample(0.0),
    });
    let started_at_rest = match (run.cycles.first(), run.cycles.get(1)) {
        (Some(a), Some(b)) => match (a.x_c, b.x_c) {
            (Some(x0), Some(x1)) => {
                let (d, a) = difference(&x0, &x1);
                d <= 1e-12 && a <= 1e-12
            }
            _ => false,
        },
        _ => false,
    };
    let mut changes = run.changes.iter().peekable();
    let (mut max_d, mut max_a, mut travelled) = (0.0f64, 0.0f64, 0.0);
    let (mut max_before, mut before) = (0.0f64, 1usize);
    let mut held_cycles = 0;
    for (i, rc) in run.cycles.iter().enumerate().skip(1) {
        if own {
            while let Some((k, l)) = changes.peek() {
                if *k > rc.cycle {
                    break;
                }
                c = c
                    .with_gains(l)
                    .map_err(|e| input(format!("the recorded gain change of cycle {k}: {e}")))?;
                changes.next();
            }
        }
        held_cycles += u64::from(rc.held);
        let w = rc.wrench;
        let input_ = AdmittanceInput {
            desired: PoseTrajectory::at_rest(rc.x_d),
            wrench: PureDualQuat::from_vec6(&Vec6::from(w)),
            r_eff: rc.x.rotation(),
        };
        let t = i as f64 * dt;
        let r = c.step(&input_, dt).map_err(|e| {
            input(format!(
                "the law refused the step of cycle {}: {e}",
                rc.cycle
            ))
        })?;
        let sample = c.sample(t);
        travelled += sample.zeta.fixed_rows::<3>(0).norm() * dt;
        if let Some(x_c) = rc.x_c {
            let (d, a) = difference(&r.x, &x_c);
            max_d = max_d.max(d);
            max_a = max_a.max(a);
            if run.first_gap.is_none_or(|g| rc.cycle < g) {
                max_before = max_before.max(d);
            }
        }
        if run.first_gap.is_none_or(|g| rc.cycle < g) {
            before += 1;
        }
        out.push(ReplayedCycle {
            cycle: rc.cycle,
            t,
            x_c: r.x,
            recorded: rc.x_c,
            sample,
        });
    }
    Ok(Replay {
        law: first,
        cycles: out,
        rotation_travelled: travelled,
        max_translation_difference: max_d,
        max_rotation_difference: max_a,
        max_translation_difference_before_gap: max_before,
        cycles_before_gap: before,
        gain_changes: run.changes.len(),
        changes_applied: own,
        started_at_rest,
        held_cycles,
    })
}

fn sample_json(c: &ReplayedCycle) -> Value {
    let s = &c.sample;
    let mut v = json!({
        "t": s.t,
        "x_cd": s.x_cd.vec8().as_slice(),
        "zeta": s.zeta.as_slice(),
        "error_norm": s.error_norm,
        "energy": s.energy,
        "cycle": c.cycle,
        "x_c": c.x_c.to_array(),
    });
    if let Some(r) = c.recorded {
        let (d, a) = difference(&c.x_c, &r);
        v["x_c_recorded"] = json!(r.to_array());
        v["translation_difference"] = json!(d);
        v["rotation_difference"] = json!(a);
    }
    v
}

/// The scenario run's JSON (`law`, `samples`, `final`, `rotation_travelled`) with the replay's
/// own fields added (`replay`).
#[must_use]
pub fn replay_json(run: &RecordedRun, r: &Replay, file: &Path) -> Value {
    let samples: Vec<Value> = r.cycles.iter().map(sample_json).collect();
    let last = r.cycles.last().map_or(Value::Null, sample_json);
    json!({
        "law": r.law.kind().name(),
        "samples": samples,
        "final": last,
        "rotation_travelled": r.rotation_travelled,
        "replay": {
            "file": file.display().to_string(),
            "dt": run.dt,
            "cycles": r.cycles.len(),
            "first_cycle": r.cycles.first().map_or(0, |c| c.cycle),
            "gains": r.law,
            "recorded_gains": run.law,
            "gain_changes": r.gain_changes,
            "gain_changes_applied": r.changes_applied,
            "started_at_rest": r.started_at_rest,
            "gaps": run.gaps,
            "first_gap_cycle": run.first_gap,
            "held_cycles": r.held_cycles,
            "max_translation_difference": r.max_translation_difference,
            "max_rotation_difference": r.max_rotation_difference,
            "max_translation_difference_before_gap": r.max_translation_difference_before_gap,
            "cycles_before_gap": r.cycles_before_gap,
        },
    })
}

/// The PNG of the recorded and the replayed x_c's translation against time.
///
/// # Errors
/// The plot could not be written (1).
pub fn replay_plot(r: &Replay, path: &Path, title: &str) -> Result<(), CliError> {
    let axes = ["x", "y", "z"];
    let mut labels = Vec::new();
    let mut points = Vec::new();
    for (i, a) in axes.iter().enumerate() {
        labels.push(format!("recorded x_c {a}"));
        points.push(
            r.cycles
                .iter()
                .filter_map(|c| c.recorded.map(|x| (c.t, x.translation()[i])))
                .collect::<Vec<_>>(),
        );
        labels.push(format!("replayed x_c {a}"));
        points.push(
            r.cycles
                .iter()
                .map(|c| (c.t, c.x_c.translation()[i]))
                .collect::<Vec<_>>(),
        );
    }
    // each axis about its own start, so that the three fit one plot
    let series: Vec<plot::Series> = labels
        .iter()
        .zip(points)
        .map(|(label, pts)| {
            let y0 = pts.first().map_or(0.0, |p| p.1);
            plot::Series {
                label,
                points: pts.into_iter().map(|(t, y)| (t, y - y0)).collect(),
            }
        })
        .collect();
    plot::line_plot(
        path,
        title,
        "t (s)",
        "x_c translation from its start (m)",
        &series,
        false,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attach::decode::Decode;
    use crate::attach::gains_cmd::in_force_of;
    use std::collections::BTreeMap as Map;

    /// An MCAP file of JSON messages per topic, as `cellctl record` writes them.
    fn write_mcap(path: &Path, topics: &[(&str, Vec<Value>)]) {
        let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(file)
            .unwrap();
        for (name, msgs) in topics {
            let ch = w
                .add_channel(0, &format!("/{name}"), "json", &Map::new())
                .unwrap();
            for (i, m) in msgs.iter().enumerate() {
                let header = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: i as u64,
                    publish_time: i as u64,
                };
                w.write_to_known_channel(&header, &serde_json::to_vec(m).unwrap())
                    .unwrap();
            }
        }
        w.finish().unwrap();
    }

    /// A cell's admittance, as its topics record it: the law stepped on a wrench that starts at
    /// cycle 40, the arm at x_c (a perfect inner loop), a stiffer spring from cycle 120.
    fn synthetic(drop_cycle: Option<u64>) -> Vec<(&'static str, Vec<Value>)> {
        let law = AdmittanceLaw::Aclog {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness_rotation: [10.0; 3],
            stiffness_translation: [200.0; 3],
        };
        let stiffer = AdmittanceLaw::Aclog {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness_rotation: [10.0; 3],
            stiffness_translation: [400.0; 3],
        };
        let x_d = UnitDualQuat::from_axis_angle_translation(
            &nalgebra::Unit::new_normalize(dq::Vec3::new(0.0, 1.0, 0.0)),
            0.4,
            &dq::Vec3::new(0.5, 0.1, 0.6),
        );
        let mut c = AdmittanceController::new(&law).unwrap();
        c.reset_at_rest(UnitDualQuat::IDENTITY);
        let mut x = x_d;
        let (mut refs, mut wrenches, mut states) = (Vec::new(), Vec::new(), Vec::new());
        let mut start = in_force_of(&law);
        start.header = bus::Header::new(1, 0, true);
        start.period_ns = 2_000_000;
        let mut changed = in_force_of(&stiffer);
        changed.header = bus::Header::new(2, 0, true);
        changed.outcome = bus::AdmittanceGainsInForce::APPLIED;
        changed.period_ns = 2_000_000;
        changed.cycle = 120;
        for i in 0..100u64 {
            let k = 2 * i;
            if k == 120 {
                c = c.with_gains(&stiffer).unwrap();
            }
            let w = if k >= 40 {
                [5.0, -2.0, 1.0, 0.1, 0.0, 0.0]
            } else {
                [0.0; 6]
            };
            let state = bus::RobotState {
                header: bus::Header::new(k, k, true),
                n: 7,
                mode: bus::RobotState::TRACKING,
                pose: x.to_array(),
                ..bus::RobotState::default()
            };
            let r = c
                .step(
                    &AdmittanceInput {
                        desired: PoseTrajectory::at_rest(x_d),
                        wrench: PureDualQuat::from_vec6(&Vec6::from(w)),
                        r_eff: x.rotation(),
                    },
                    0.002,
                )
                .unwrap();
            let reference = bus::CompliantReference {
                header: bus::Header::new(k, k, true),
                x: r.x.to_array(),
                goal: x_d.to_array(),
                ..bus::CompliantReference::default()
            };
            let wrench = bus::WrenchState {
                header: bus::Header::new(k, k, true),
                compensated: w,
                ..bus::WrenchState::default()
            };
            if drop_cycle != Some(k) {
                refs.push(reference.json());
                wrenches.push(wrench.json());
            }
            states.push(state.json());
            // the arm follows x_c exactly (it is there at the next cycle)
            x = r.x;
        }
        vec![
            ("reference", refs),
            ("wrench", wrenches),
            ("state", states),
            (
                "admittance/gains_in_force",
                vec![start.json(), changed.json()],
            ),
        ]
    }

    fn dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("cellctl-replay-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_recording_replays_to_rounding_with_its_gain_change_and_reports_a_loss() {
        let path = dir().join("synthetic.mcap");
        write_mcap(&path, &synthetic(None));
        let run = recorded_run(&path).unwrap();
        assert_eq!((run.dt, run.cycles.len(), run.gaps), (0.002, 100, 0));
        assert_eq!(run.changes.len(), 1);
        assert_eq!(run.first_gap, None);
        let r = replay(&run, None).unwrap();
        assert!(r.started_at_rest);
        assert!(
            r.max_translation_difference < 1e-12,
            "{}",
            r.max_translation_difference
        );
        assert!(r.max_rotation_difference < 1e-12);
        // it moved: the wrench bent x_c by millimetres
        let moved = difference(&r.cycles[0].x_c, &r.cycles[99].x_c).0;
        assert!(moved > 1e-3, "{moved}");
        let v = replay_json(&run, &r, &path);
        for key in ["law", "samples", "final", "rotation_travelled", "replay"] {
            assert!(v.get(key).is_some(), "{key}");
        }
        assert_eq!(v["samples"].as_array().unwrap().len(), 100);
        // other gains: the recording's change is not applied, and x_c differs
        let soft = AdmittanceLaw::Aclog {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness_rotation: [10.0; 3],
            stiffness_translation: [100.0; 3],
        };
        let other = replay(&run, Some(&soft)).unwrap();
        assert!(!other.changes_applied && other.max_translation_difference > 1e-4);
        // a cycle the recorder lost: exact before it, said where
        let lossy = dir().join("lossy.mcap");
        write_mcap(&lossy, &synthetic(Some(100)));
        let run = recorded_run(&lossy).unwrap();
        assert_eq!(run.first_gap, Some(102));
        let r = replay(&run, None).unwrap();
        assert!(r.max_translation_difference_before_gap < 1e-12);
        assert_eq!(r.cycles_before_gap, 50);
    }

    #[test]
    fn a_recording_without_the_replays_topics_is_refused_naming_them() {
        let path = dir().join("no-gains.mcap");
        let mut topics = synthetic(None);
        topics.pop();
        write_mcap(&path, &topics);
        let e = recorded_run(&path).unwrap_err();
        assert!(
            matches!(&e, CliError::Input(m) if m.contains("no admittance/gains_in_force messages")),
            "{e}"
        );
        let not = dir().join("not.mcap");
        std::fs::write(&not, b"hello").unwrap();
        assert!(matches!(recorded_run(&not), Err(CliError::Input(m)) if m.contains("not an MCAP")));
    }
}
