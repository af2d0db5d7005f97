//! The four cores in one loop, as the processes run them (servo 1 kHz, admittance 500 Hz,
//! sim stepped once per command), without the bus: the cell's logic is deterministic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::admittance::{AdmittanceCore, AdmittanceCycle};
use cell::servo::{InnerLoop, ServoCore, ServoInput, ServoMode};
use cell::sim_robot::SimRobot;
use dq::{PureDualQuat, UnitDualQuat, Vec3};
use model::kinematics::forward_kinematics;
use model::{ChainData, SerialChain};
use sim::{Environment, FtSensorParams};
use wrench::{RawSample, ToolParams, WrenchConfig, WrenchParams, WrenchPipeline};

mod common;
use common::{LAW, Q0, lwr};

struct Harness {
    chain: SerialChain,
    sim: SimRobot,
    servo: ServoCore,
    adm: AdmittanceCore,
    pending: Vec<RawSample>,
    reference: Option<(control::admittance::PoseTrajectory, bool)>,
    k: u64,
    q_meas: Vec<f64>,
}

impl Harness {
    fn new() -> Harness {
        let chain = lwr();
        let tool = (0.3, Vec3::new(0.0, 0.0, 0.04));
        let sensor = FtSensorParams {
            sensor_in_flange: UnitDualQuat::IDENTITY,
            tool_mass: tool.0,
            tool_com: tool.1,
            bias: [1.5, -0.8, 2.0, 0.05, -0.02, 0.01],
            noise_std: [0.05, 0.05, 0.05, 0.002, 0.002, 0.002],
            resolution: [
                1.0 / 16.0,
                1.0 / 16.0,
                1.0 / 16.0,
                1.0 / 752.0,
                1.0 / 752.0,
                1.0 / 752.0,
            ],
            seed: 7,
        };
        let sim = SimRobot::new(&chain, &Q0, false, 0.0, sensor, Environment::Free).unwrap();
        let servo = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 2.0)
            .unwrap()
            .with_hold_time(0.2)
            .unwrap();
        let mut cfg = WrenchConfig::new(1000.0);
        cfg.tool = ToolParams {
            mass: tool.0,
            center_of_mass: [tool.1[0], tool.1[1], tool.1[2]],
        };
        cfg.low_pass = wrench::LowPassConfig::Butterworth2 { cutoff_hz: 30.0 };
        let pipeline = WrenchPipeline::new(WrenchParams::try_new(&cfg).unwrap());
        let mut adm = AdmittanceCore::new(&chain, &LAW, pipeline, 0.05).unwrap();
        adm.tare_at_start().unwrap();
        Harness {
            q_meas: Q0.to_vec(),
            chain,
            sim,
            servo,
            adm,
            pending: Vec::new(),
            reference: None,
            k: 0,
        }
    }

    /// One servo period (1 ms); the admittance runs every second one.
    fn tick(&mut self) -> (UnitDualQuat, UnitDualQuat, UnitDualQuat) {
        let dt = 1e-3;
        if self.k.is_multiple_of(2) {
            let out = self
                .adm
                .step(
                    &AdmittanceCycle {
                        q: &self.q_meas,
                        samples: &self.pending,
                    },
                    2.0 * dt,
                )
                .unwrap();
            self.pending.clear();
            self.reference = Some((out.reference, out.valid));
        }
        let cmd = self
            .servo
            .step(
                &ServoInput {
                    link_hold: None,
                    commanded: None,
                    q: &self.q_meas,
                    reference: self.reference,
                    hold: false,
                },
                dt,
            )
            .unwrap()
            .clone();
        let s = self.sim.step(&cmd.q, &cmd.tau, dt).unwrap();
        self.pending.push(RawSample {
            sequence: s.sensor_sequence,
            wrench: s.wrench,
        });
        self.q_meas.copy_from_slice(s.q);
        self.k += 1;
        let mut d = ChainData::new(&self.chain);
        let x = *forward_kinematics(&self.chain, &mut d, &self.q_meas).unwrap();
        let r = self.reference.unwrap().0;
        let g = self.adm.goal_mut().unwrap().sample().x;
        (x, r.x, g)
    }
}

fn angle(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    (a.inverse() * *b)
        .rotation()
        .angle()
        .min(2.0 * core::f64::consts::PI - (a.inverse() * *b).rotation().angle())
}

/// Under a constant 10 N push along x the compliant pose settles at the static deflection the
/// stiffness predicts (f less the deadband's offset, over K_p = 200 N/m); the arm tracks it;
/// after the push it returns to x_d within 1 mm and 0.5 deg.
#[test]
fn a_constant_push_deflects_x_c_by_f_over_k_and_the_arm_returns_after_it() {
    let mut h = Harness::new();
    // the start-up tare (100 samples, blended over 0.5 s), then at rest
    for _ in 0..1000 {
        h.tick();
    }
    let (x0, _, x_d) = h.tick();
    assert!((x0.translation() - x_d.translation()).norm() < 1e-3);
    assert_eq!(h.servo.mode(), ServoMode::Tracking);
    let f = 10.0;
    h.sim
        .push(
            PureDualQuat::new(Vec3::new(f, 0.0, 0.0), Vec3::zeros()),
            8.0,
        )
        .unwrap();
    let mut last = (x0, x0, x_d);
    let mut worst_track: f64 = 0.0;
    for k in 0..8000 {
        last = h.tick();
        if k > 500 {
            worst_track = worst_track.max((last.0.translation() - last.1.translation()).norm());
        }
    }
    let (x, x_c, x_d) = last;
    let deflection = x_c.translation()[0] - x_d.translation()[0];
    let expected = LAW.static_deflection(f);
    assert!(
        (deflection - expected).abs() < 0.02 * expected,
        "x_c moved {deflection} m, K_p predicts {expected} m"
    );
    assert!(
        (x.translation() - x_c.translation()).norm() < 2e-3,
        "tracks x_c"
    );
    assert!(worst_track < 0.01, "tracks x_c throughout: {worst_track}");
    for _ in 0..8000 {
        last = h.tick();
    }
    let (x, _, x_d) = last;
    let back = (x.translation() - x_d.translation()).norm();
    assert!(back < 1e-3, "returns within 1 mm: {back}");
    assert!(
        angle(&x, &x_d) < 0.5f64.to_radians(),
        "and 0.5 deg: {}",
        angle(&x, &x_d)
    );
}

/// A supervisor hold (and a stale reference) bring the commanded velocity to zero without a
/// jump, and keep the arm where it stopped.
#[test]
fn a_hold_decelerates_without_a_jump_and_keeps_the_position() {
    let mut h = Harness::new();
    for _ in 0..500 {
        h.tick();
    }
    h.sim
        .push(
            PureDualQuat::new(Vec3::new(15.0, 0.0, 0.0), Vec3::zeros()),
            5.0,
        )
        .unwrap();
    for _ in 0..300 {
        h.tick();
    }
    // moving now; hold
    let q_before = h.q_meas.clone();
    let mut prev_qd: Option<Vec<f64>> = None;
    let mut max_jump: f64 = 0.0;
    let mut first_qd: Option<Vec<f64>> = None;
    let mut worst_cos: f64 = 1.0;
    let mut at_rest_after = None;
    for step in 0..1000 {
        let cmd = h
            .servo
            .step(
                &ServoInput {
                    link_hold: None,
                    commanded: None,
                    q: &h.q_meas,
                    reference: h.reference,
                    hold: true,
                },
                1e-3,
            )
            .unwrap()
            .clone();
        if let Some(p) = &prev_qd {
            for (a, b) in p.iter().zip(&cmd.qd) {
                max_jump = max_jump.max((a - b).abs());
            }
        }
        // the direction of the joint velocity is kept while it ramps down: the arm stops
        // along its path
        let norm = cmd.qd.iter().map(|v| v * v).sum::<f64>().sqrt();
        let f = first_qd.get_or_insert_with(|| cmd.qd.clone());
        let f_norm = f.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 1e-12 && f_norm > 0.0 {
            let cos = f.iter().zip(&cmd.qd).map(|(a, b)| a * b).sum::<f64>() / (norm * f_norm);
            worst_cos = worst_cos.min(cos);
        } else if at_rest_after.is_none() {
            at_rest_after = Some(step);
        }
        prev_qd = Some(cmd.qd.clone());
        let s = h.sim.step(&cmd.q, &cmd.tau, 1e-3).unwrap();
        h.q_meas.copy_from_slice(s.q);
    }
    assert!(
        worst_cos > 1.0 - 1e-12,
        "the direction changed: cos {worst_cos}"
    );
    // at rest within the hold time (0.2 s by default here: the ramp is v / decel <= 0.1 s)
    let rest = at_rest_after.expect("comes to rest");
    assert!(rest <= 200, "at rest after {rest} ms");
    assert_eq!(h.servo.mode(), ServoMode::Holding);
    assert!(
        max_jump <= 2.0 * 1e-3 + 1e-12,
        "velocity steps at most decel * dt: {max_jump}"
    );
    assert!(prev_qd.unwrap().iter().all(|v| *v == 0.0), "at rest");
    let moved: f64 = h
        .q_meas
        .iter()
        .zip(&q_before)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved < 0.05, "stops close to where the hold began: {moved}");
}
