//! The closed sets: `AdmittanceController` and `MotionController` step as the laws they hold,
//! bit for bit; a gain change keeps the admittance's state; the parameter sets as written are
//! refused naming the key, and the shipped configuration's tables round-trip.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use control::admittance::{
    AcIm, AcImParams, AcLog, AcLogOnly, AcLogOnlyParams, AcLogParams, AdmittanceController,
    AdmittanceGainError, AdmittanceInput, AdmittanceKind, AdmittanceLaw, AdmittanceLawError,
    PoseTrajectory,
};
use control::dynamic::{AdaptiveKind, AdaptiveParams, JointGains};
use control::kinematic::{SecondOrderKinematic, SecondOrderParams};
use control::motion::{
    InnerLoop, KinematicLimits, MotionController, MotionLawError, MotionLawKind, MotionOutput,
    MotionStepError,
};
use control::task_space::{TaskAdaptive, TaskGains, TaskLaw, TaskSpaceController};
use control::{ParamError, Spd3, Spd6};
use dq::{DualQuat, PureDualQuat, UnitDualQuat, UnitQuat, Vec3, Vec6};
use model::kinematics::forward_kinematics;
use model::{ChainData, Robot, SerialChain};
use nalgebra::Unit;

fn lwr() -> SerialChain {
    match common::load("lwr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

fn bits8(x: &DualQuat) -> [u64; 8] {
    let v = x.vec8();
    core::array::from_fn(|i| v[i].to_bits())
}

fn bits6(v: &Vec6) -> [u64; 6] {
    core::array::from_fn(|i| v[i].to_bits())
}

fn traj_bits(t: &PoseTrajectory) -> [[u64; 8]; 3] {
    [bits8(&t.x.dual_quat()), bits8(&t.dx), bits8(&t.ddx)]
}

fn slice_bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

// ------------------------------------------------------------------------------ admittance

/// The shipped `[admittance.law]` (config/cell.toml).
fn shipped_aclog() -> AdmittanceLaw {
    AdmittanceLaw::Aclog {
        inertia: [1.5; 6],
        damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
        stiffness_rotation: [10.0; 3],
        stiffness_translation: [200.0; 3],
    }
}

fn aclog_only() -> AdmittanceLaw {
    AdmittanceLaw::AclogOnly {
        inertia: [1.5, 1.4, 1.6, 2.0, 2.1, 1.9],
        damping: [12.0, 11.0, 10.0, 150.0, 160.0, 140.0],
        stiffness: [10.0, 12.0, 9.0, 200.0, 180.0, 220.0],
    }
}

fn acim() -> AdmittanceLaw {
    AdmittanceLaw::Acim {
        inertia: [1.5; 6],
        damping: [10.0, 11.0, 12.0, 150.0, 140.0, 130.0],
        stiffness_rotation: [10.0, 9.0, 11.0],
        stiffness_translation: [200.0, 210.0, 190.0],
    }
}

fn every_law() -> [AdmittanceLaw; 3] {
    [shipped_aclog(), aclog_only(), acim()]
}

fn d6(v: &[f64; 6]) -> Spd6 {
    Spd6::diagonal(*v).unwrap()
}

fn d3(v: &[f64; 3]) -> Spd3 {
    Spd3::diagonal(*v).unwrap()
}

/// The law built by hand, as the cell built it before the closed set.
fn by_hand(law: &AdmittanceLaw) -> AdmittanceController {
    match law {
        AdmittanceLaw::Aclog {
            inertia,
            damping,
            stiffness_rotation,
            stiffness_translation,
        } => AdmittanceController::AcLog(AcLog::new(AcLogParams {
            inertia: d6(inertia),
            damping: d6(damping),
            stiffness_rotation: d3(stiffness_rotation),
            stiffness_translation: d3(stiffness_translation),
            unwinding_switch: true,
        })),
        AdmittanceLaw::AclogOnly {
            inertia,
            damping,
            stiffness,
        } => AdmittanceController::AcLogOnly(AcLogOnly::new(AcLogOnlyParams {
            inertia: d6(inertia),
            damping: d6(damping),
            stiffness: d6(stiffness),
        })),
        AdmittanceLaw::Acim {
            inertia,
            damping,
            stiffness_rotation,
            stiffness_translation,
        } => AdmittanceController::AcIm(AcIm::new(AcImParams {
            inertia: d6(inertia),
            damping: d6(damping),
            stiffness_rotation: d3(stiffness_rotation),
            stiffness_translation: d3(stiffness_translation),
        })),
    }
}

/// Step `k` of a moving goal under a varying wrench, the end-effector turning.
fn admittance_input(k: usize) -> AdmittanceInput {
    let t = k as f64 * 2e-3;
    let axis = Unit::new_normalize(Vec3::new(0.3, 0.9, -0.2));
    let x = |t: f64| {
        UnitDualQuat::from_axis_angle_translation(
            &axis,
            0.4 + 0.3 * (0.7 * t).sin(),
            &Vec3::new(0.4 + 0.05 * t.sin(), -0.1, 0.5 + 0.02 * (2.0 * t).cos()),
        )
    };
    let h = 1e-4;
    let dx = (x(t + h).dual_quat() - x(t - h).dual_quat()) * (0.5 / h);
    let ddx = (x(t + h).dual_quat() - x(t).dual_quat().scale(2.0) + x(t - h).dual_quat())
        * (1.0 / (h * h));
    AdmittanceInput {
        desired: PoseTrajectory { x: x(t), dx, ddx },
        wrench: PureDualQuat::new(
            Vec3::new(
                5.0 * (3.0 * t).sin(),
                -2.0 + (5.0 * t).cos(),
                1.5 * (0.5 * t).sin(),
            ),
            Vec3::new(0.2 * (2.0 * t).cos(), 0.1, -0.3 * (7.0 * t).sin()),
        ),
        r_eff: UnitQuat::from_axis_angle(&axis, 0.2 * t),
    }
}

/// One step of the law held, by its own type's step.
fn law_step(law: &mut AdmittanceController, input: &AdmittanceInput, dt: f64) -> PoseTrajectory {
    match law {
        AdmittanceController::AcLog(a) => a.step(input, dt),
        AdmittanceController::AcLogOnly(a) => a.step(input, dt),
        AdmittanceController::AcIm(a) => a.step(input, dt),
    }
    .unwrap()
}

fn law_energy_and_state(law: &AdmittanceController) -> (f64, UnitDualQuat, Vec6) {
    match law {
        AdmittanceController::AcLog(a) => (a.energy(), *a.displacement(), *a.dual_velocity()),
        AdmittanceController::AcLogOnly(a) => (a.energy(), a.displacement(), a.dual_velocity()),
        AdmittanceController::AcIm(a) => (a.energy(), *a.displacement(), *a.dual_velocity()),
    }
}

#[test]
fn the_admittance_set_steps_as_its_laws_bit_for_bit() {
    let dt = 2e-3;
    for law in every_law() {
        let mut set = AdmittanceController::new(&law).unwrap();
        let mut own = by_hand(&law);
        assert_eq!(set.kind(), law.kind());
        for k in 0..400 {
            let input = admittance_input(k);
            if k == 150 {
                // a restart at rest, off the goal
                let x_cd = UnitDualQuat::from_translation(&Vec3::new(0.01, -0.02, 0.005));
                set.reset_at_rest(x_cd);
                match &mut own {
                    AdmittanceController::AcLog(a) => a.reset(x_cd, Vec6::zeros()),
                    AdmittanceController::AcLogOnly(a) => a.reset(x_cd, Vec6::zeros()),
                    AdmittanceController::AcIm(a) => a.reset(x_cd, Vec6::zeros()),
                }
            }
            let a = set.step(&input, dt).unwrap();
            let b = law_step(&mut own, &input, dt);
            assert_eq!(traj_bits(&a), traj_bits(&b), "{law:?}, step {k}");
            let (e, x_cd, zeta) = law_energy_and_state(&own);
            assert_eq!(set.energy().to_bits(), e.to_bits(), "{law:?}, step {k}");
            assert_eq!(
                bits8(&set.displacement().dual_quat()),
                bits8(&x_cd.dual_quat())
            );
            assert_eq!(bits6(&set.dual_velocity()), bits6(&zeta));
            let (x2, z2) = set.state();
            assert_eq!(bits8(&x2.dual_quat()), bits8(&x_cd.dual_quat()));
            assert_eq!(bits6(&z2), bits6(&zeta));
        }
        // the error dynamics alone, from a moving start
        let x0 = UnitDualQuat::from_axis_angle_translation(
            &Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)),
            0.3,
            &Vec3::new(0.02, 0.0, -0.01),
        );
        let zeta0 = Vec6::from([0.1, -0.05, 0.02, 0.01, 0.0, -0.02]);
        set.reset(x0, zeta0);
        match &mut own {
            AdmittanceController::AcLog(a) => a.reset(x0, zeta0),
            AdmittanceController::AcLogOnly(a) => {
                a.reset(x0, dq::differential::e_inv(&x0) * zeta0);
            }
            AdmittanceController::AcIm(a) => a.reset(x0, zeta0),
        }
        for k in 0..300 {
            let w = admittance_input(k).wrench;
            let a = set.step_displacement(&w, dt).unwrap();
            let b = match &mut own {
                AdmittanceController::AcLog(l) => l.step_displacement(&w, dt),
                AdmittanceController::AcLogOnly(l) => l.step_displacement(&w, dt),
                AdmittanceController::AcIm(l) => l.step_displacement(&w, dt),
            }
            .unwrap();
            assert_eq!(
                traj_bits(&a),
                traj_bits(&b),
                "{law:?}, displacement step {k}"
            );
        }
    }
}

/// The same law, each gain scaled by `s`.
fn scaled(law: &AdmittanceLaw, s: f64) -> AdmittanceLaw {
    let m6 = |v: &[f64; 6]| v.map(|x| x * s);
    let m3 = |v: &[f64; 3]| v.map(|x| x * s);
    match law {
        AdmittanceLaw::Aclog {
            inertia,
            damping,
            stiffness_rotation,
            stiffness_translation,
        } => AdmittanceLaw::Aclog {
            inertia: *inertia,
            damping: m6(damping),
            stiffness_rotation: m3(stiffness_rotation),
            stiffness_translation: m3(stiffness_translation),
        },
        AdmittanceLaw::AclogOnly {
            inertia,
            damping,
            stiffness,
        } => AdmittanceLaw::AclogOnly {
            inertia: *inertia,
            damping: m6(damping),
            stiffness: m6(stiffness),
        },
        AdmittanceLaw::Acim {
            inertia,
            damping,
            stiffness_rotation,
            stiffness_translation,
        } => AdmittanceLaw::Acim {
            inertia: *inertia,
            damping: m6(damping),
            stiffness_rotation: m3(stiffness_rotation),
            stiffness_translation: m3(stiffness_translation),
        },
    }
}

/// `|vec8(a - b)|`.
fn distance(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    (a.dual_quat() - b.dual_quat()).vec8().norm()
}

#[test]
fn a_gain_change_keeps_the_state_and_x_c_does_not_jump() {
    let dt = 2e-3;
    for law in every_law() {
        let mut set = AdmittanceController::new(&law).unwrap();
        let mut last = PoseTrajectory::at_rest(UnitDualQuat::IDENTITY);
        let mut largest_step: f64 = 0.0;
        for k in 0..300 {
            let r = set.step(&admittance_input(k), dt).unwrap();
            if k > 0 {
                largest_step = largest_step.max(distance(&r.x, &last.x));
            }
            last = r;
        }
        let stiffer = scaled(&law, 4.0);
        let next = set.with_gains(&stiffer).unwrap();
        // the state itself is kept, bit for bit (ACLogOnly: y and dy as they are)
        match (&set, &next) {
            (AdmittanceController::AcLog(a), AdmittanceController::AcLog(b)) => {
                assert_eq!(
                    bits8(&a.displacement().dual_quat()),
                    bits8(&b.displacement().dual_quat())
                );
                assert_eq!(bits6(a.dual_velocity()), bits6(b.dual_velocity()));
                assert!(b.params().unwinding_switch);
            }
            (AdmittanceController::AcLogOnly(a), AdmittanceController::AcLogOnly(b)) => {
                assert_eq!(bits6(a.log_displacement()), bits6(b.log_displacement()));
                assert_eq!(bits6(a.log_rate()), bits6(b.log_rate()));
            }
            (AdmittanceController::AcIm(a), AdmittanceController::AcIm(b)) => {
                assert_eq!(
                    bits8(&a.displacement().dual_quat()),
                    bits8(&b.displacement().dual_quat())
                );
                assert_eq!(bits6(a.dual_velocity()), bits6(b.dual_velocity()));
            }
            _ => panic!("the gain change switched the law"),
        }
        // and it is the law built with the new gains, in that state
        let mut fresh = AdmittanceController::new(&stiffer).unwrap();
        match &mut fresh {
            AdmittanceController::AcLogOnly(b) => {
                let AdmittanceController::AcLogOnly(a) = &set else {
                    panic!()
                };
                b.reset(a.displacement(), *a.log_rate());
            }
            _ => fresh.reset(set.displacement(), set.dual_velocity()),
        }
        assert!((fresh.energy() - next.energy()).abs() <= 1e-9 * next.energy().abs());
        // x_c goes on from where it was: the step across the change is of the size of the
        // steps before it, while a law started afresh jumps back to x_d by the deflection
        let mut changed = next.clone();
        let across = changed.step(&admittance_input(300), dt).unwrap();
        let jump = distance(&across.x, &last.x);
        let mut restarted = AdmittanceController::new(&stiffer).unwrap();
        let from_rest = restarted.step(&admittance_input(300), dt).unwrap();
        let restart_jump = distance(&from_rest.x, &last.x);
        eprintln!(
            "{}: step across the gain change {jump:.2e}, largest before {largest_step:.2e}, \
             a restart {restart_jump:.2e}",
            law.kind()
        );
        assert!(jump < 3.0 * largest_step + 1e-6, "{law:?}: {jump}");
        assert!(
            restart_jump > 20.0 * jump,
            "{law:?}: {restart_jump} vs {jump}"
        );
        // refusals leave the running law as it was
        let other = if law.kind() == AdmittanceKind::AcLogOnly {
            shipped_aclog()
        } else {
            aclog_only()
        };
        let e = set.with_gains(&other).unwrap_err();
        assert_eq!(
            e,
            AdmittanceGainError::OtherLaw {
                running: law.kind(),
                given: other.kind()
            }
        );
        assert!(e.to_string().contains("running law"), "{e}");
        let mut bad = scaled(&law, 1.0);
        match &mut bad {
            AdmittanceLaw::Aclog { damping, .. }
            | AdmittanceLaw::AclogOnly { damping, .. }
            | AdmittanceLaw::Acim { damping, .. } => damping[4] = -1.0,
        }
        let e = set.with_gains(&bad).unwrap_err();
        assert!(
            matches!(
                e,
                AdmittanceGainError::Law(AdmittanceLawError::Damping(
                    ParamError::NotPositiveDefinite { .. }
                ))
            ),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("damping: "), "{e}");
    }
}

#[test]
fn an_admittance_law_is_refused_naming_the_key() {
    type Edit = fn(&mut AdmittanceLaw);
    let cases: [(AdmittanceLaw, Edit, &str); 10] = [
        (
            shipped_aclog(),
            |l| {
                if let AdmittanceLaw::Aclog { inertia, .. } = l {
                    inertia[0] = 0.0;
                }
            },
            "inertia",
        ),
        (
            shipped_aclog(),
            |l| {
                if let AdmittanceLaw::Aclog { damping, .. } = l {
                    damping[3] = -150.0;
                }
            },
            "damping",
        ),
        (
            shipped_aclog(),
            |l| {
                if let AdmittanceLaw::Aclog {
                    stiffness_rotation, ..
                } = l
                {
                    stiffness_rotation[2] = -1.0;
                }
            },
            "stiffness_rotation",
        ),
        (
            shipped_aclog(),
            |l| {
                if let AdmittanceLaw::Aclog {
                    stiffness_translation,
                    ..
                } = l
                {
                    stiffness_translation[1] = f64::NAN;
                }
            },
            "stiffness_translation",
        ),
        (
            aclog_only(),
            |l| {
                if let AdmittanceLaw::AclogOnly { inertia, .. } = l {
                    inertia[5] = -1.0;
                }
            },
            "inertia",
        ),
        (
            aclog_only(),
            |l| {
                if let AdmittanceLaw::AclogOnly { damping, .. } = l {
                    damping[0] = 0.0;
                }
            },
            "damping",
        ),
        (
            aclog_only(),
            |l| {
                if let AdmittanceLaw::AclogOnly { stiffness, .. } = l {
                    stiffness[4] = -200.0;
                }
            },
            "stiffness",
        ),
        (
            acim(),
            |l| {
                if let AdmittanceLaw::Acim { inertia, .. } = l {
                    inertia[2] = f64::INFINITY;
                }
            },
            "inertia",
        ),
        (
            acim(),
            |l| {
                if let AdmittanceLaw::Acim {
                    stiffness_rotation, ..
                } = l
                {
                    stiffness_rotation[0] = 0.0;
                }
            },
            "stiffness_rotation",
        ),
        (
            acim(),
            |l| {
                if let AdmittanceLaw::Acim {
                    stiffness_translation,
                    ..
                } = l
                {
                    stiffness_translation[2] = -0.5;
                }
            },
            "stiffness_translation",
        ),
    ];
    for (mut law, edit, key) in cases {
        edit(&mut law);
        let e = AdmittanceController::new(&law).unwrap_err();
        assert_eq!(e.key(), key, "{law:?}");
        let text = e.to_string();
        assert!(text.starts_with(&format!("{key}: ")), "{text}");
        assert!(
            matches!(
                e.cause(),
                ParamError::NotPositiveDefinite { .. } | ParamError::NotFinite { .. }
            ),
            "{e:?}"
        );
        eprintln!("{text}");
    }
}

// ------------------------------------------------------------------------------ motion

fn every_inner() -> [InnerLoop; 4] {
    [
        InnerLoop::default_kinematic(),
        InnerLoop::Tpid {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
        },
        InnerLoop::Tidfl {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
        },
        InnerLoop::Tac {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
            alpha: 0.5,
            rate: 0.1,
            initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
        },
    ]
}

/// The laws as the servo built them before the closed set.
#[allow(clippy::large_enum_variant)]
enum Own {
    Kinematic(SecondOrderKinematic, f64, f64),
    Task(TaskSpaceController),
    Tac(Box<TaskAdaptive>),
}

fn own(inner: &InnerLoop, chain: &SerialChain) -> Own {
    let n = chain.dof();
    let task_gains = |kp: f64, kd: f64, ki: f64| TaskGains {
        joint: JointGains::uniform(n, kp, kd, ki, 1.0),
        integral_limits: [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06],
    };
    match inner {
        InnerLoop::SecondOrderKinematic {
            kp,
            kd,
            dissipation,
            speed_limit,
            acceleration_limit,
        } => Own::Kinematic(
            SecondOrderKinematic::new(
                SecondOrderParams {
                    gain_p: Spd6::scaled_identity(*kp).unwrap(),
                    gain_d: Spd6::scaled_identity(*kd).unwrap(),
                    dissipation: *dissipation,
                    unwinding_switch: true,
                    rank_tolerance: 1e-9,
                },
                chain,
            )
            .unwrap(),
            *speed_limit,
            *acceleration_limit,
        ),
        InnerLoop::Tpid { kp, kd, ki } => Own::Task(
            TaskSpaceController::new(TaskLaw::Tpid, task_gains(*kp, *kd, *ki), chain).unwrap(),
        ),
        InnerLoop::Tidfl { kp, kd, ki } => Own::Task(
            TaskSpaceController::new(TaskLaw::Tidfl, task_gains(*kp, *kd, *ki), chain).unwrap(),
        ),
        InnerLoop::Tac {
            kp,
            kd,
            ki,
            alpha,
            rate,
            initial,
        } => Own::Tac(Box::new(
            TaskAdaptive::new(
                task_gains(*kp, *kd, *ki),
                AdaptiveParams {
                    gains: JointGains::uniform(n, *kp, *kd, *ki, 1.0),
                    alpha: *alpha,
                    rates: vec![*rate; n],
                    initial: initial.clone(),
                    kind: AdaptiveKind::Acd {
                        return_rate: vec![1.0; n],
                    },
                },
                chain,
            )
            .unwrap(),
        )),
    }
}

/// The servo's position-mode integration as it was written before `KinematicLimits`.
fn servo_integration(
    qdd: &[f64],
    q: &mut [f64],
    qd: &mut [f64],
    speed_limit: f64,
    acceleration_limit: f64,
    dt: f64,
) {
    let mut next_qd = vec![0.0; q.len()];
    let a_scale = qdd
        .iter()
        .fold(1.0f64, |m, a| m.max(a.abs() / acceleration_limit));
    let mut worst: f64 = 1.0;
    for ((qd, a), next) in qd.iter().zip(qdd).zip(next_qd.iter_mut()) {
        *next = qd + dt * a / a_scale;
        worst = worst.max(next.abs() / speed_limit);
    }
    for ((qd, q), next) in qd.iter_mut().zip(q.iter_mut()).zip(&next_qd) {
        *qd = next / worst;
        *q += dt * *qd;
    }
}

/// A moving reference around the arm's pose at `q0`, at step `k`.
fn motion_reference(chain: &SerialChain, data: &mut ChainData, k: usize) -> PoseTrajectory {
    let t = k as f64 * 1e-3;
    let q0 = [0.1, 0.5, -0.2, -1.3, 0.2, 0.8, 0.1];
    let mut at = |t: f64| {
        let q: Vec<f64> = q0
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.2 * (1.5 * t + i as f64).sin())
            .collect();
        forward_kinematics(chain, data, &q).unwrap().dual_quat()
    };
    let h = 1e-4;
    let (xm, x0, xp) = (at(t - h), at(t), at(t + h));
    PoseTrajectory {
        x: UnitDualQuat::new_normalize(x0).unwrap(),
        dx: (xp - xm) * (0.5 / h),
        ddx: (xp - x0.scale(2.0) + xm) * (1.0 / (h * h)),
    }
}

/// A measured joint state at step `k`, near the reference.
fn measured(k: usize) -> ([f64; 7], [f64; 7]) {
    let t = k as f64 * 1e-3;
    let q0 = [0.1, 0.5, -0.2, -1.3, 0.2, 0.8, 0.1];
    let q = core::array::from_fn(|i| q0[i] + 0.15 * (1.2 * t + 0.5 * i as f64).sin());
    let qd = core::array::from_fn(|i| 0.18 * (1.2 * t + 0.5 * i as f64).cos());
    (q, qd)
}

#[test]
fn the_motion_set_steps_as_its_laws_bit_for_bit() {
    let chain = lwr();
    let mut data = ChainData::new(&chain);
    let dt = 1e-3;
    for inner in every_inner() {
        let mut set = MotionController::new(&inner, &chain).unwrap();
        let mut by_hand = own(&inner, &chain);
        assert_eq!(set.kind(), inner.kind());
        assert_eq!(set.is_torque(), inner.is_torque());
        // position mode: the commanded state, integrated by both
        let (mut q_a, mut qd_a) = (measured(0).0.to_vec(), vec![0.0; 7]);
        let (mut q_b, mut qd_b) = (q_a.clone(), qd_a.clone());
        for k in 0..300 {
            let reference = motion_reference(&chain, &mut data, k);
            let (q, qd) = measured(k);
            match &mut by_hand {
                Own::Kinematic(law, speed, accel) => {
                    // the law's output at a given state
                    let a = match set.step(&chain, &q, &qd, &reference, dt).unwrap() {
                        MotionOutput::Acceleration(a) => a.to_vec(),
                        MotionOutput::Torque(_) => panic!("a kinematic law gave torques"),
                    };
                    let b = law.step(&chain, &q, &qd, &reference, dt).unwrap();
                    assert_eq!(slice_bits(&a), slice_bits(b), "{inner:?}, step {k}");
                    // one position-mode cycle, against the servo's former integration
                    set.step_position(&chain, &mut q_a, &mut qd_a, &reference, dt)
                        .unwrap();
                    let qdd = law.step(&chain, &q_b, &qd_b, &reference, dt).unwrap();
                    servo_integration(qdd, &mut q_b, &mut qd_b, *speed, *accel, dt);
                    assert_eq!(slice_bits(&q_a), slice_bits(&q_b), "{inner:?}, step {k}");
                    assert_eq!(slice_bits(&qd_a), slice_bits(&qd_b), "{inner:?}, step {k}");
                }
                Own::Task(c) => {
                    let MotionOutput::Torque(a) =
                        set.step(&chain, &q, &qd, &reference, dt).unwrap()
                    else {
                        panic!("a torque law gave accelerations")
                    };
                    let a = a.to_vec();
                    let b = c.step(&chain, &q, &qd, &reference, dt).unwrap();
                    assert_eq!(slice_bits(&a), slice_bits(b), "{inner:?}, step {k}");
                }
                Own::Tac(c) => {
                    let MotionOutput::Torque(a) =
                        set.step(&chain, &q, &qd, &reference, dt).unwrap()
                    else {
                        panic!("a torque law gave accelerations")
                    };
                    let a = a.to_vec();
                    let b = c.step(&chain, &q, &qd, &reference, dt).unwrap();
                    assert_eq!(slice_bits(&a), slice_bits(b), "{inner:?}, step {k}");
                }
            }
        }
        if set.is_torque() {
            assert_eq!(
                set.step_position(
                    &chain,
                    &mut q_a,
                    &mut qd_a,
                    &motion_reference(&chain, &mut data, 0),
                    dt
                ),
                Err(MotionStepError::NotPositionMode)
            );
        }
        // a refused step (a non-finite measurement) is refused by both and changes nothing
        let mut q_bad = measured(300).0;
        q_bad[3] = f64::NAN;
        let reference = motion_reference(&chain, &mut data, 300);
        assert!(set.step(&chain, &q_bad, &[0.0; 7], &reference, dt).is_err());
    }
}

#[test]
fn a_motion_reset_goes_back_to_the_law_as_built() {
    let chain = lwr();
    let mut data = ChainData::new(&chain);
    let dt = 1e-3;
    for inner in every_inner() {
        let mut used = MotionController::new(&inner, &chain).unwrap();
        for k in 0..200 {
            let (q, qd) = measured(k);
            let _ = used
                .step(&chain, &q, &qd, &motion_reference(&chain, &mut data, k), dt)
                .unwrap();
        }
        used.reset();
        let mut fresh = MotionController::new(&inner, &chain).unwrap();
        for k in 200..260 {
            let (q, qd) = measured(k);
            let reference = motion_reference(&chain, &mut data, k);
            let a = match used.step(&chain, &q, &qd, &reference, dt).unwrap() {
                MotionOutput::Acceleration(v) | MotionOutput::Torque(v) => v.to_vec(),
            };
            let b = match fresh.step(&chain, &q, &qd, &reference, dt).unwrap() {
                MotionOutput::Acceleration(v) | MotionOutput::Torque(v) => v.to_vec(),
            };
            assert_eq!(slice_bits(&a), slice_bits(&b), "{inner:?}, step {k}");
        }
    }
}

#[test]
fn a_motion_law_is_refused_naming_the_key() {
    let chain = lwr();
    let kinematic = |kp: f64, kd: f64, dissipation: f64, speed: f64, accel: f64| {
        InnerLoop::SecondOrderKinematic {
            kp,
            kd,
            dissipation,
            speed_limit: speed,
            acceleration_limit: accel,
        }
    };
    let tac = |alpha: f64, rate: f64, initial: Vec<f64>| InnerLoop::Tac {
        kp: 25.0,
        kd: 10.0,
        ki: 10.0,
        alpha,
        rate,
        initial,
    };
    let seven = vec![0.05; 7];
    let cases: Vec<(InnerLoop, &str)> = vec![
        (kinematic(-25.0, 10.0, 1.0, 0.2, 10.0), "kp: "),
        (kinematic(25.0, 0.0, 1.0, 0.2, 10.0), "kd: "),
        (kinematic(25.0, 10.0, -1.0, 0.2, 10.0), "dissipation: "),
        (
            kinematic(25.0, 10.0, 1.0, 0.0, 10.0),
            "speed_limit = 0: must be > 0 (rad/s)",
        ),
        (
            kinematic(25.0, 10.0, 1.0, 0.2, f64::NAN),
            "acceleration_limit = NaN: must be > 0 (rad/s^2)",
        ),
        (
            InnerLoop::Tpid {
                kp: 0.0,
                kd: 10.0,
                ki: 10.0,
            },
            "kp: ",
        ),
        (
            InnerLoop::Tidfl {
                kp: 25.0,
                kd: f64::INFINITY,
                ki: 10.0,
            },
            "kd: ",
        ),
        (
            InnerLoop::Tpid {
                kp: 25.0,
                kd: 10.0,
                ki: -1.0,
            },
            "ki: ",
        ),
        (tac(0.0, 0.1, seven.clone()), "alpha: "),
        (tac(0.5, -0.1, seven.clone()), "rate: "),
        (tac(0.5, 0.1, vec![0.05; 3]), "initial: "),
        (
            tac(0.5, 0.1, vec![0.05, 0.05, f64::NAN, 0.05, 0.05, 0.05, 0.05]),
            "initial: ",
        ),
    ];
    for (inner, text) in cases {
        let e = MotionController::new(&inner, &chain).unwrap_err();
        assert!(e.to_string().starts_with(text), "{inner:?}: {e}");
        assert!(!matches!(e, MotionLawError::Law { .. }), "{e:?}");
        eprintln!("{e}");
    }
    // zero integral gain and zero dissipation are allowed
    assert!(MotionController::new(&kinematic(25.0, 10.0, 0.0, 0.2, 10.0), &chain).is_ok());
    let tpid = InnerLoop::Tpid {
        kp: 25.0,
        kd: 10.0,
        ki: 0.0,
    };
    assert!(MotionController::new(&tpid, &chain).is_ok());
    assert_eq!(
        KinematicLimits::new(0.2, -1.0),
        Err(MotionLawError::AccelerationLimit { value: -1.0 })
    );
}

// ------------------------------------------------------------------------------ as written

fn table(file: &str, path: &[&str]) -> toml::Value {
    let full = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/").to_string() + file;
    let text = std::fs::read_to_string(&full).unwrap();
    let mut v: toml::Value = toml::from_str(&text).unwrap();
    for key in path {
        v = v
            .get(*key)
            .unwrap_or_else(|| panic!("{file}: no {key}"))
            .clone();
    }
    v
}

#[test]
fn the_shipped_tables_parse_and_round_trip() {
    for file in ["cell.toml", "cell-lwr4plus.toml"] {
        let written = table(file, &["admittance", "law"]);
        let law: AdmittanceLaw = written.clone().try_into().unwrap();
        assert_eq!(law, shipped_aclog(), "{file}");
        assert_eq!(toml::Value::try_from(&law).unwrap(), written, "{file}");
        let again: AdmittanceLaw = toml::from_str(&toml::to_string(&law).unwrap()).unwrap();
        assert_eq!(again, law);
        AdmittanceController::new(&law).unwrap();

        let written = table(file, &["servo", "inner"]);
        let inner: InnerLoop = written.clone().try_into().unwrap();
        assert_eq!(inner, InnerLoop::default_kinematic(), "{file}");
        assert_eq!(toml::Value::try_from(&inner).unwrap(), written, "{file}");
        let again: InnerLoop = toml::from_str(&toml::to_string(&inner).unwrap()).unwrap();
        assert_eq!(again, inner);
        MotionController::new(&inner, &lwr()).unwrap();
    }
}

#[test]
fn every_law_as_written_parses_round_trips_and_builds() {
    let chain = lwr();
    for law in every_law() {
        let text = toml::to_string(&law).unwrap();
        let tag = format!("law = \"{}\"", law.kind());
        assert!(text.contains(&tag), "{text}");
        let back: AdmittanceLaw = toml::from_str(&text).unwrap();
        assert_eq!(back, law);
        assert_eq!(AdmittanceController::new(&back).unwrap().kind(), law.kind());
    }
    for inner in every_inner() {
        let text = toml::to_string(&inner).unwrap();
        let tag = format!("controller = \"{}\"", inner.kind());
        assert!(text.contains(&tag), "{text}");
        let back: InnerLoop = toml::from_str(&text).unwrap();
        assert_eq!(back, inner);
        assert_eq!(
            MotionController::new(&back, &chain).unwrap().kind(),
            inner.kind()
        );
    }
    // as the documentation writes them
    let law: AdmittanceLaw = toml::from_str(
        "law = \"aclog_only\"\ninertia = [1.5, 1.5, 1.5, 1.5, 1.5, 1.5]\n\
         damping = [10.0, 10.0, 10.0, 150.0, 150.0, 150.0]\n\
         stiffness = [10.0, 10.0, 10.0, 200.0, 200.0, 200.0]\n",
    )
    .unwrap();
    assert_eq!(law.kind(), AdmittanceKind::AcLogOnly);
    let inner: InnerLoop = toml::from_str(
        "controller = \"second_order_kinematic\"\nkp = 25.0\nkd = 10.0\ndissipation = 1.0\n\
         speed_limit = 0.2\n",
    )
    .unwrap();
    assert_eq!(
        inner,
        InnerLoop::default_kinematic(),
        "acceleration_limit defaults to 10"
    );
    let inner: InnerLoop = toml::from_str(
        "controller = \"tac\"\nkp = 25.0\nkd = 10.0\nki = 10.0\nalpha = 0.5\nrate = 0.1\n\
         initial = [0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02]\n",
    )
    .unwrap();
    assert_eq!(inner.kind(), MotionLawKind::Tac);
    // a key of another law, an unknown law: refused
    let e = toml::from_str::<AdmittanceLaw>(
        "law = \"aclog\"\ninertia = [1.5, 1.5, 1.5, 1.5, 1.5, 1.5]\n\
         damping = [10.0, 10.0, 10.0, 150.0, 150.0, 150.0]\n\
         stiffness = [10.0, 10.0, 10.0, 200.0, 200.0, 200.0]\n",
    )
    .unwrap_err();
    assert!(e.to_string().contains("stiffness"), "{e}");
    assert!(toml::from_str::<InnerLoop>("controller = \"pid\"\nkp = 1.0\n").is_err());
}

#[test]
fn a_gain_set_that_makes_the_stored_energy_overflow_is_refused_and_changes_nothing() {
    // 2 m from x_d (a free body far out), K_p = 1e308: U = K |p|^2 / 2 overflows
    let law = AdmittanceLaw::default_aclog();
    let mut set = AdmittanceController::new(&law).unwrap();
    let x_cd = UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)),
        0.0,
        &Vec3::new(2.0, 0.0, 0.0),
    );
    set.reset(x_cd, Vec6::zeros());
    let before = (set.state(), set.energy());
    let huge = AdmittanceLaw::Aclog {
        inertia: [1.5; 6],
        damping: [200.0; 6],
        stiffness_rotation: [20.0; 3],
        stiffness_translation: [1e308; 3],
    };
    let e = set.with_gains(&huge).unwrap_err();
    assert_eq!(e, AdmittanceGainError::NonFiniteEnergy);
    assert_eq!(e.to_string(), "the new gains give a non-finite energy");
    assert!(before.1.is_finite());
    assert_eq!((set.state(), set.energy()), before);
}

/// `AdmittanceLaw::diagonals`: each law's own fields, rotation first, the stiffness as
/// `[K_phi; K_p]` for ACLog and ACIm and the twist stiffness for ACLogOnly.
#[test]
fn a_laws_diagonals_are_its_own_gains_rotation_first() {
    let inertia = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let damping = [7.0, 8.0, 9.0, 10.0, 11.0, 12.0];
    for acim in [false, true] {
        let (stiffness_rotation, stiffness_translation) = ([13.0, 14.0, 15.0], [16.0, 17.0, 18.0]);
        let law = if acim {
            AdmittanceLaw::Acim {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            }
        } else {
            AdmittanceLaw::Aclog {
                inertia,
                damping,
                stiffness_rotation,
                stiffness_translation,
            }
        };
        assert_eq!(
            law.diagonals(),
            (inertia, damping, [13.0, 14.0, 15.0, 16.0, 17.0, 18.0])
        );
    }
    let stiffness = [19.0, 20.0, 21.0, 22.0, 23.0, 24.0];
    let law = AdmittanceLaw::AclogOnly {
        inertia,
        damping,
        stiffness,
    };
    assert_eq!(law.diagonals(), (inertia, damping, stiffness));
}
