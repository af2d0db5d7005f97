//! No wind-up while the servo holds: the servo, the admittance and the simulated arm in one
//! loop, as the processes run them (servo 1 kHz, admittance 500 Hz told whether the servo holds
//! by the servo's mode, as its robot state says), without the bus.
//!
//! - the robot refusing commands (the link holds the servo) for 1 s in the middle of a 10 N
//!   push: x_c stays at the arm while it refuses, the energy account does not rise across it,
//!   commanding resumes without a lurch (|x - x_c| under 1 mm, the first commands within the
//!   servo's clamps) and the push deflects x_c on to f / K; without telling the admittance,
//!   x_c runs centimetres ahead of the standing arm;
//! - a supervisor hold in the middle of a slow goal move: the goal waits and goes on, x_c stays
//!   smooth (no re-anchor: it follows the slowing goal within the bounds of the stopped arm).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::admittance::{AdmittanceCore, AdmittanceCycle, REANCHOR_DISTANCE_M};
use cell::servo::{InnerLoop, ServoCore, ServoInput, ServoMode};
use cell::sim_robot::SimRobot;
use dq::{PureDualQuat, UnitDualQuat, Vec3};
use model::kinematics::forward_kinematics;
use model::{ChainData, SerialChain};
use sim::{Environment, FtSensorParams};
use wrench::{RawSample, WrenchConfig, WrenchParams, WrenchPipeline};

mod common;
use common::{LAW, Q0, lwr};

const DT: f64 = 1e-3;
const SPEED_LIMIT: f64 = 0.2;
const ACCELERATION_LIMIT: f64 = 10.0;

/// What the loop does to the servo this cycle.
#[derive(Clone, Copy, PartialEq)]
enum Hold {
    None,
    /// The robot does not take commands (FRI in monitor mode, drives off).
    Link,
    /// The supervisor says hold.
    Supervisor,
}

/// One cycle's numbers.
#[derive(Clone, Copy)]
struct Tick {
    x: UnitDualQuat,
    x_c: UnitDualQuat,
    x_d: UnitDualQuat,
    mode: ServoMode,
    q_cmd: [f64; 7],
    qd_cmd: [f64; 7],
    generated: f64,
    reanchored: bool,
}

struct Harness {
    chain: SerialChain,
    data: ChainData,
    sim: SimRobot,
    servo: ServoCore,
    adm: AdmittanceCore,
    pending: Vec<RawSample>,
    reference: Option<(control::admittance::PoseTrajectory, bool)>,
    generated: f64,
    reanchored: bool,
    k: u64,
    q_meas: Vec<f64>,
    /// Whether the admittance is told the servo holds (false: as before this was built).
    tell: bool,
}

impl Harness {
    fn new(tell: bool) -> Harness {
        let chain = lwr();
        let sensor = FtSensorParams {
            sensor_in_flange: UnitDualQuat::IDENTITY,
            tool_mass: 0.0,
            tool_com: Vec3::zeros(),
            bias: [0.0; 6],
            noise_std: [0.0; 6],
            resolution: [0.0; 6],
            seed: 7,
        };
        let sim = SimRobot::new(&chain, &Q0, false, 0.0, sensor, Environment::Free).unwrap();
        let servo = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 2.0)
            .unwrap()
            .with_hold_time(0.2)
            .unwrap();
        let pipeline =
            WrenchPipeline::new(WrenchParams::try_new(&WrenchConfig::new(1000.0)).unwrap());
        let adm = AdmittanceCore::new(&chain, &LAW, pipeline, 0.05).unwrap();
        Harness {
            q_meas: Q0.to_vec(),
            data: ChainData::new(&chain),
            chain,
            sim,
            servo,
            adm,
            pending: Vec::new(),
            reference: None,
            generated: 0.0,
            reanchored: false,
            k: 0,
            tell,
        }
    }

    /// One servo period; the admittance runs every second one, told whether the servo holds
    /// (its mode after the last cycle, what its robot state says).
    fn tick(&mut self, hold: Hold) -> Tick {
        if self.k.is_multiple_of(2) {
            self.adm
                .set_servo_holding(self.tell && self.servo.mode() == ServoMode::Holding);
            let out = self
                .adm
                .step(
                    &AdmittanceCycle {
                        q: &self.q_meas,
                        samples: &self.pending,
                    },
                    2.0 * DT,
                )
                .unwrap();
            self.pending.clear();
            self.reference = Some((out.reference, out.valid));
            self.generated = out.generated;
            self.reanchored = out.reanchored;
        } else {
            self.reanchored = false;
        }
        let link_hold = (hold == Hold::Link).then(|| self.q_meas.clone());
        let cmd = self
            .servo
            .step(
                &ServoInput {
                    link_hold: link_hold.as_deref(),
                    commanded: None,
                    q: &self.q_meas,
                    reference: self.reference,
                    hold: hold == Hold::Supervisor,
                },
                DT,
            )
            .unwrap()
            .clone();
        // a robot that does not take commands stands where it is
        let q_cmd = if hold == Hold::Link {
            self.q_meas.clone()
        } else {
            cmd.q.clone()
        };
        let s = self.sim.step(&q_cmd, &cmd.tau, DT).unwrap();
        self.pending.push(RawSample {
            sequence: s.sensor_sequence,
            wrench: s.wrench,
        });
        self.q_meas.copy_from_slice(s.q);
        self.k += 1;
        let x = *forward_kinematics(&self.chain, &mut self.data, &self.q_meas).unwrap();
        let mut q_c = [0.0; 7];
        let mut qd_c = [0.0; 7];
        q_c.copy_from_slice(&cmd.q);
        qd_c.copy_from_slice(&cmd.qd);
        Tick {
            x,
            x_c: self.reference.unwrap().0.x,
            x_d: self.adm.goal_mut().unwrap().sample().x,
            mode: self.servo.mode(),
            q_cmd: q_c,
            qd_cmd: qd_c,
            generated: self.generated,
            reanchored: self.reanchored,
        }
    }
}

fn dist(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    (a.translation() - b.translation()).norm()
}

/// A 10 N push along x; at 1 s the robot refuses commands for 1 s. Returns |x - x_c| at the
/// end of the refusal, the largest |x - x_c| once the admittance had seen it, the largest rise
/// of the energy account from its lowest, from the hold to 1 s after it, the deflection at the
/// end, and the commands' worst step, speed and speed change from the resume on.
fn push_refused(tell: bool) -> (f64, f64, f64, f64, [f64; 3], u64) {
    let mut h = Harness::new(tell);
    for _ in 0..200 {
        h.tick(Hold::None);
    }
    let t0 = h.tick(Hold::None);
    assert_eq!(t0.mode, ServoMode::Tracking);
    let f = 10.0;
    h.sim
        .push(
            PureDualQuat::new(Vec3::new(f, 0.0, 0.0), Vec3::zeros()),
            6.0,
        )
        .unwrap();
    for _ in 0..1000 {
        h.tick(Hold::None);
    }
    // the rise of the account from its lowest since the hold began (what the passivity monitor
    // sees)
    let mut lowest = h.generated;
    let mut rise: f64 = 0.0;
    let mut held_worst: f64 = 0.0;
    let mut last = t0;
    let mut reanchors = 0;
    for k in 0..1000 {
        last = h.tick(Hold::Link);
        lowest = lowest.min(last.generated);
        rise = rise.max(last.generated - lowest);
        assert!(
            last.generated - lowest <= 1e-12,
            "the account rose {} J while held",
            last.generated - lowest
        );
        reanchors += u64::from(last.reanchored);
        // from the admittance's second cycle of the hold on (it sees the hold a cycle late)
        if k >= 4 {
            held_worst = held_worst.max(dist(&last.x, &last.x_c));
        }
    }
    let at_resume = dist(&last.x, &last.x_c);
    let mut prev = last;
    let mut worst = [0.0f64; 3];
    for k in 0..4000 {
        let t = h.tick(Hold::None);
        if k < 1000 {
            lowest = lowest.min(t.generated);
            rise = rise.max(t.generated - lowest);
        }
        for i in 0..7 {
            if k > 0 {
                worst[0] = worst[0].max((t.q_cmd[i] - prev.q_cmd[i]).abs());
                worst[2] = worst[2].max((t.qd_cmd[i] - prev.qd_cmd[i]).abs());
            }
            worst[1] = worst[1].max(t.qd_cmd[i].abs());
        }
        prev = t;
    }
    let deflection = prev.x_c.translation()[0] - t0.x_d.translation()[0];
    (at_resume, held_worst, rise, deflection, worst, reanchors)
}

#[test]
fn a_push_while_the_robot_refuses_commands_keeps_x_c_at_the_arm_and_resumes_without_a_lurch() {
    let (at_resume, held, rise, deflection, [step, speed, dqd], reanchors) = push_refused(true);
    eprintln!(
        "held: |x - x_c| at most {:.3} mm ({reanchors} re-anchors), {:.3} mm at the resume; \
         generated rose {rise:.2e} J; first commands: step {step:.2e} rad, speed {speed:.3} \
         rad/s, speed change {dqd:.2e} rad/s; deflection {:.2} mm",
        held * 1e3,
        at_resume * 1e3,
        deflection * 1e3
    );
    assert!(reanchors > 0, "the push moved x_c while held: re-anchored");
    assert!(
        held <= REANCHOR_DISTANCE_M + 1e-4,
        "x_c left the standing arm by {held} m"
    );
    assert!(at_resume < 1e-3, "|x - x_c| at the resume: {at_resume} m");
    // (nothing while held, asserted each cycle; then the resumed push's first step from rest,
    // as at any push's start: the passivity monitor's threshold is 0.1 J)
    assert!(
        rise < 1e-4,
        "the energy account rose {rise} J across the hold"
    );
    assert!(
        step <= SPEED_LIMIT * DT + 1e-9,
        "a command stepped {step} rad"
    );
    assert!(
        speed <= SPEED_LIMIT + 1e-9,
        "a joint commanded at {speed} rad/s"
    );
    assert!(
        dqd <= 2.0 * ACCELERATION_LIMIT * DT + 1e-9,
        "a joint's speed jumped {dqd} rad/s"
    );
    // the push goes on deflecting x_c once the robot takes commands again: f / K
    let expected = LAW.static_deflection(10.0);
    assert!(
        (deflection - expected).abs() < 0.02 * expected,
        "x_c deflected {deflection} m after the resume, K_p predicts {expected} m"
    );

    // as before: the admittance not told, x_c runs ahead of the standing arm
    let (at_resume, ..) = push_refused(false);
    eprintln!(
        "not told: |x - x_c| {:.1} mm at the resume",
        at_resume * 1e3
    );
    assert!(at_resume > 5e-3, "{at_resume}");
}

#[test]
fn a_hold_in_a_slow_goal_move_lets_the_goal_wait_and_keeps_x_c_smooth() {
    let mut h = Harness::new(true);
    for _ in 0..200 {
        h.tick(Hold::None);
    }
    let x0 = h.tick(Hold::None).x_d;
    let target = UnitDualQuat::from_rotation_translation(
        &x0.rotation(),
        &(x0.translation() + Vec3::new(0.0, 0.05, 0.0)),
    );
    h.adm
        .goal_mut()
        .unwrap()
        .move_to(&target.dual_quat(), 20.0)
        .unwrap();
    let mut x_c: Vec<UnitDualQuat> = Vec::new();
    let mut x_d_held: Vec<UnitDualQuat> = Vec::new();
    let mut reanchors = 0;
    let mut worst_held: f64 = 0.0;
    for k in 0..24_000 {
        // a supervisor hold from 8 s to 9 s into the move (x_d at 4.3 mm/s)
        let hold = if (8000..9000).contains(&k) {
            Hold::Supervisor
        } else {
            Hold::None
        };
        let t = h.tick(hold);
        if k % 2 == 1 {
            // one x_c per admittance cycle
            x_c.push(t.x_c);
        }
        reanchors += u64::from(t.reanchored);
        if (8300..9000).contains(&k) {
            x_d_held.push(t.x_d);
            worst_held = worst_held.max(dist(&t.x, &t.x_c));
        }
    }
    // the goal waited: x_d still after the ramp
    let still = dist(&x_d_held[0], x_d_held.last().unwrap());
    // x_c's second difference over the admittance's cycles: a jump stands out
    let mut jump: f64 = 0.0;
    for w in x_c.windows(3) {
        let d = w[2].translation() - 2.0 * w[1].translation() + w[0].translation();
        jump = jump.max(d.norm());
    }
    let end = h.tick(Hold::None);
    let off = dist(&end.x_d, &target);
    eprintln!(
        "slow move held 1 s: x_d moved {still:.2e} m while held, |x - x_c| at most {:.3} mm, \
         {reanchors} re-anchors, worst second difference of x_c {jump:.2e} m, x_d {off:.2e} m \
         from the target at the end",
        worst_held * 1e3
    );
    assert!(still < 1e-9, "the goal moved {still} m while held");
    assert_eq!(
        reanchors, 0,
        "x_c stayed within the bounds of the stopped arm"
    );
    assert!(worst_held < REANCHOR_DISTANCE_M, "{worst_held}");
    // (the faults' end-to-end test's bound: the slowing goal's deceleration, 43 mm/s^2 here,
    // is 1.7e-7 m over two cycles)
    assert!(jump < 1e-6, "x_c jumped: second difference {jump} m");
    // the move went on after the hold and ended at the target
    assert!(off < 1e-9, "x_d ends {off} m from the target");
    assert!((h.adm.goal_rate() - 1.0).abs() < 1e-12);
}

/// The simulated robot with its drives off (`SimFault::DRIVES_OFF`): the brakes hold the arm,
/// position- or torque-actuated, where it is; time goes on and the sensor samples on, a push
/// included.
#[test]
fn the_simulated_robots_brakes_hold_the_arm_while_its_sensor_samples_on() {
    let chain = lwr();
    for torque in [false, true] {
        let sensor = FtSensorParams {
            sensor_in_flange: UnitDualQuat::IDENTITY,
            tool_mass: 0.0,
            tool_com: Vec3::zeros(),
            bias: [0.0; 6],
            noise_std: [0.0; 6],
            resolution: [0.0; 6],
            seed: 7,
        };
        let mut sim = SimRobot::new(&chain, &Q0, torque, 0.0, sensor, Environment::Free).unwrap();
        sim.push(
            PureDualQuat::new(Vec3::new(10.0, 0.0, 0.0), Vec3::zeros()),
            1.0,
        )
        .unwrap();
        let mut last = (0, [0.0; 6]);
        for _ in 0..500 {
            let s = sim.brake(DT).unwrap();
            last = (s.sensor_sequence, s.wrench);
        }
        let moved = sim
            .q()
            .iter()
            .zip(&Q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            moved == 0.0,
            "torque {torque}: the braked arm moved {moved} rad"
        );
        assert!(
            sim.qd().iter().all(|v| *v == 0.0),
            "torque {torque}: at rest"
        );
        assert_eq!(last.0, 500, "the sensor sampled every step");
        let f = last.1[..3].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            (f - 10.0).abs() < 1e-6,
            "torque {torque}: the push felt: {f} N"
        );
        assert!((sim.time() - 0.5).abs() < 1e-9);
    }
}

/// A push far beyond the supervisor's force limit (200 N) while the servo holds: x_c kept at the
/// arm, re-anchored every few cycles, and the energy account does not rise (the port is closed
/// while held; restarting the law from rest under the push each cycle would count its first
/// step's bias, about 0.3 J/s here, as generated).
#[test]
fn a_strong_push_while_held_generates_nothing_for_the_passivity_monitor() {
    let mut h = Harness::new(true);
    for _ in 0..200 {
        h.tick(Hold::None);
    }
    h.sim
        .push(
            PureDualQuat::new(Vec3::new(0.0, 0.0, -200.0), Vec3::zeros()),
            2.0,
        )
        .unwrap();
    // the push moves x_c (and the arm after it) for 20 ms before the supervisor's hold
    for _ in 0..20 {
        h.tick(Hold::None);
    }
    let mut lowest = h.generated;
    let (mut rise, mut worst): (f64, f64) = (0.0, 0.0);
    let mut reanchors = 0;
    for k in 0..2000 {
        let t = h.tick(Hold::Supervisor);
        lowest = lowest.min(t.generated);
        rise = rise.max(t.generated - lowest);
        reanchors += u64::from(t.reanchored);
        if k >= 300 {
            // once the arm has come to rest (the hold's ramp)
            worst = worst.max(dist(&t.x, &t.x_c));
        }
    }
    eprintln!(
        "200 N while held: generated rose at most {rise:.2e} J, {reanchors} re-anchors, |x - x_c| \
         at most {:.3} mm",
        worst * 1e3
    );
    assert!(rise <= 1e-9, "the account rose {rise} J while held");
    assert!(worst <= REANCHOR_DISTANCE_M + 1e-4, "{worst}");
}
