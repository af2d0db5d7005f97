//! The cell's cores (servo, admittance, supervisor and its bookkeeping) run their cycle without
//! touching the heap once they exist, as the lower crates' controllers do.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;
#[path = "../../model/tests/common/counting_alloc.rs"]
mod counting_alloc;

use cell::admittance::{AdmittanceCore, AdmittanceCycle, AdmittanceLaw};
use cell::servo::{InnerLoop, ServoCore, ServoInput};
use cell::supervisor::{Limits, Observer, Process, ServoWatch, SupervisorCore, Watched};
use control::admittance::PoseTrajectory;
use counting_alloc::count;
use dq::{UnitDualQuat, Vec3};
use model::ChainData;
use model::kinematics::forward_kinematics;
use nalgebra::Unit;
use wrench::{RawSample, WrenchConfig, WrenchParams, WrenchPipeline};

const Q0: [f64; 7] = [0.0, 0.5, 1.2, -1.4, 0.1, 0.6, 0.0];

fn reference(x: UnitDualQuat) -> PoseTrajectory {
    PoseTrajectory::at_rest(x)
}

#[test]
fn the_counting_allocator_counts() {
    let (n, v) = count(|| vec![0u8; 10]);
    assert!(n >= 1 && v.len() == 10);
}

#[test]
fn a_servo_cycle_does_not_allocate_in_either_mode() {
    let chain = common::lwr();
    let mut data = ChainData::new(&chain);
    let x0 = *forward_kinematics(&chain, &mut data, &Q0).unwrap();
    let goal = x0
        * UnitDualQuat::from_axis_angle_translation(
            &Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)),
            0.1,
            &Vec3::new(0.02, -0.01, 0.03),
        );
    for inner in [
        InnerLoop::default_kinematic(),
        InnerLoop::Tpid {
            kp: 100.0,
            kd: 20.0,
            ki: 1.0,
        },
        InnerLoop::Tac {
            kp: 100.0,
            kd: 20.0,
            ki: 1.0,
            alpha: 5.0,
            rate: 0.1,
            initial: vec![1.0; 7],
        },
    ] {
        let mut servo = ServoCore::new(&chain, &inner, 0.5, 2.0)
            .unwrap()
            .with_hold_time(0.2)
            .unwrap();
        let mut q = Q0;
        let commanded = Q0;
        let link_hold = Q0;
        let run = |k: usize, q: &mut [f64; 7], servo: &mut ServoCore| {
            // tracking, then a stale reference, a supervisor hold, a link hold, and back
            let phase = (k / 50) % 5;
            let input = ServoInput {
                q: &q[..],
                reference: Some((reference(goal), phase != 1)),
                hold: phase == 2,
                link_hold: (phase == 3).then_some(&link_hold[..]),
                commanded: k.is_multiple_of(2).then_some(&commanded[..]),
            };
            let c = servo.step(&input, 1e-3).expect("a command");
            if !c.torque {
                q.copy_from_slice(&c.q);
            } else {
                q[0] += 1e-6;
            }
        };
        for k in 0..20 {
            run(k, &mut q, &mut servo);
        }
        let (n, ()) = count(|| {
            for k in 20..520 {
                run(k, &mut q, &mut servo);
            }
        });
        assert_eq!(n, 0, "{inner:?}: {n} allocations in 500 servo cycles");
        // the conditioning the servo publishes after its answers (issue 18)
        let mut c = control::conditioning::Conditioning::new(&chain);
        let _ = c.of(&chain, servo.inner(), &q).unwrap();
        let (n, v) = count(|| c.of(&chain, servo.inner(), &q).unwrap());
        assert_eq!(n, 0, "{inner:?}: the conditioning allocated {n} times");
        assert!(v.0 > 1.0 || v.2 > 0.0, "{inner:?}: {v:?}");
    }
}

#[test]
fn an_admittance_cycle_does_not_allocate_for_any_law() {
    let chain = common::lwr();
    let laws = [
        AdmittanceLaw::Aclog {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness_rotation: [10.0; 3],
            stiffness_translation: [200.0; 3],
        },
        AdmittanceLaw::AclogOnly {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness: [10.0, 10.0, 10.0, 200.0, 200.0, 200.0],
        },
        AdmittanceLaw::Acim {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness_rotation: [10.0; 3],
            stiffness_translation: [200.0; 3],
        },
    ];
    for law in laws {
        let pipeline =
            WrenchPipeline::new(WrenchParams::try_new(&WrenchConfig::new(1000.0)).unwrap());
        let mut adm = AdmittanceCore::new(&chain, &law, pipeline, 0.05).unwrap();
        let mut seq = 0u64;
        let mut samples = [RawSample {
            sequence: 0,
            wrench: [0.0; 6],
        }; 2];
        let mut run = |k: u64, adm: &mut AdmittanceCore| {
            for s in &mut samples {
                seq += 1;
                let push = if (k / 100).is_multiple_of(2) {
                    8.0
                } else {
                    0.0
                };
                *s = RawSample {
                    sequence: seq,
                    wrench: [push, 0.5, -1.0, 0.01, 0.0, 0.02],
                };
            }
            // the servo holds now and then: x_c re-anchored at the arm, the goal waiting
            adm.set_servo_holding(k % 150 >= 100);
            let out = adm
                .step(
                    &AdmittanceCycle {
                        q: &Q0,
                        samples: &samples,
                    },
                    2e-3,
                )
                .unwrap();
            assert!(out.energy.is_finite());
        };
        for k in 0..20 {
            run(k, &mut adm);
        }
        let (n, ()) = count(|| {
            for k in 20..520 {
                run(k, &mut adm);
            }
        });
        assert_eq!(n, 0, "{law:?}: {n} allocations in 500 admittance cycles");
    }
}

#[test]
fn a_supervisor_cycle_does_not_allocate_even_when_it_holds() {
    let limits = Limits {
        joint_position: vec![(-2.9, 2.9); 7],
        joint_speed: vec![0.3; 7],
        joint_torque: vec![100.0; 7],
        workspace: [(-1.2, 1.2), (-1.2, 1.2), (-0.5, 1.5)],
        cartesian_speed: (0.25, 1.0),
        deviation: (0.2, 0.5),
        force: 150.0,
        moment: 10.0,
        wrench_rate: (5000.0, 500.0),
        passivity: (1.0, 0.1),
    };
    let mut core = SupervisorCore::new(&[(Process::Servo, 0.1), (Process::Admittance, 0.1)])
        .with_limits(limits);
    let mut observe = Observer::new(1e-3);
    let mut servo_watch = ServoWatch::new(0.05, 0.1);
    let chain = common::lwr();
    let mut data = ChainData::new(&chain);
    let x = *forward_kinematics(&chain, &mut data, &Q0).unwrap();
    let mut run = |k: u64, core: &mut SupervisorCore, observe: &mut Observer| {
        let t = k as f64 * 0.01;
        core.heartbeat(Process::Servo, t);
        if !k.is_multiple_of(3) {
            core.heartbeat(Process::Admittance, t);
        }
        // every tenth cycle the arm jumps 1 cm (a speed breach), the force spikes
        let dx = if k.is_multiple_of(10) { 0.01 } else { 0.0 };
        let pose = UnitDualQuat::from_axis_angle_translation(
            &Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)),
            0.0,
            &Vec3::new(dx, 0.0, 0.0),
        ) * x;
        observe.state(core, 10 * k, (&Q0, &[0.0; 7], &[1.0; 7]), &pose);
        observe.reference(core, &pose, &x);
        let f = if k % 10 == 5 { 200.0 } else { 1.0 };
        observe.wrench(
            core,
            10 * k,
            true,
            &[f, 0.0, 0.0, 0.0, 0.0, 0.0],
            (k / 7, 0),
        );
        observe.raw.begin();
        for s in 0..10 {
            observe
                .raw
                .sample(10 * k + s + u64::from(k.is_multiple_of(4)));
        }
        let missing = observe.raw.end(64);
        core.sequence_gap(Watched::RawWrench, missing);
        core.check_energy(t, -(t * 0.01), 1);
        core.check_fresh(Watched::State, 0.001, 0.1);
        let v = core.verdict(t);
        // the servo's own word: holding by itself now and then
        let t_ns = k * 10_000_000;
        servo_watch.servo(&bus::ServoStatus {
            header: bus::Header::new(k, t_ns, true),
            hold: if k.is_multiple_of(7) {
                bus::ServoStatus::HOLD_LINK
            } else {
                bus::ServoStatus::TRACKING
            },
            ..bus::ServoStatus::default()
        });
        let _ = servo_watch.hold(&v, t_ns);
        if k % 50 == 49 {
            core.reset();
        }
        v
    };
    for k in 0..20 {
        run(k, &mut core, &mut observe);
    }
    let (n, held) = count(|| {
        let mut held = 0;
        for k in 20..1020 {
            if !run(k, &mut core, &mut observe).runs() {
                held += 1;
            }
        }
        held
    });
    assert!(
        held > 0,
        "the run crossed limits (it exercises the breach paths)"
    );
    assert_eq!(n, 0, "{n} allocations in 1000 supervisor cycles");
}
