//! The cores refuse their parameters with typed errors whose text names the key; every inner
//! loop of `[servo.inner]` runs in the servo, the torque laws included.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::admittance::{AdmittanceConfigError, AdmittanceCore, AdmittanceLaw};
use cell::servo::{InnerLoop, ServoConfigError, ServoCore, ServoInput, ServoMode};
use control::admittance::{AdmittanceLawError, PoseTrajectory};
use control::motion::MotionLawError;
use model::ChainData;
use model::kinematics::forward_kinematics;
use wrench::{WrenchConfig, WrenchParams, WrenchPipeline};

mod common;
use common::lwr;

const Q0: [f64; 7] = [0.0, 0.5, 1.2, -1.4, 0.0, 0.6, 0.0];

fn kinematic(speed_limit: f64) -> InnerLoop {
    InnerLoop::SecondOrderKinematic {
        kp: 25.0,
        kd: 10.0,
        dissipation: 1.0,
        speed_limit,
        acceleration_limit: 10.0,
    }
}

#[test]
fn the_servo_names_the_key_it_refuses() {
    let chain = lwr();
    let e = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 0.0).unwrap_err();
    assert_eq!(e, ServoConfigError::HoldDeceleration { value: 0.0 });
    assert_eq!(
        e.to_string(),
        "hold_deceleration = 0: must be > 0 (rad/s^2)"
    );
    let e = ServoCore::new(&chain, &kinematic(0.0), 1.0, 2.0).unwrap_err();
    assert_eq!(
        e,
        ServoConfigError::Inner(MotionLawError::SpeedLimit { value: 0.0 })
    );
    assert_eq!(e.to_string(), "speed_limit = 0: must be > 0 (rad/s)");
    let tpid = InnerLoop::Tpid {
        kp: -25.0,
        kd: 10.0,
        ki: 10.0,
    };
    let e = ServoCore::new(&chain, &tpid, 1.0, 2.0).unwrap_err();
    assert!(
        matches!(e, ServoConfigError::Inner(MotionLawError::Kp(_))),
        "{e:?}"
    );
    assert!(e.to_string().starts_with("kp: "), "{e}");
    let e = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.5, 2.0).unwrap_err();
    assert!(matches!(e, ServoConfigError::FilterAlpha(_)), "{e:?}");
    assert!(e.to_string().starts_with("filter_alpha: "), "{e}");
    let e = ServoCore::new(&chain, &InnerLoop::default_kinematic(), 1.0, 2.0)
        .unwrap()
        .with_hold_time(-1.0)
        .unwrap_err();
    assert_eq!(e.to_string(), "hold_time_s = -1: must be > 0 (s)");
}

#[test]
fn the_admittance_names_the_key_it_refuses() {
    let pipeline =
        || WrenchPipeline::new(WrenchParams::try_new(&WrenchConfig::new(500.0)).unwrap());
    let law = AdmittanceLaw::default_aclog();
    let e = AdmittanceCore::new(&lwr(), &law, pipeline(), 0.0).unwrap_err();
    assert_eq!(e, AdmittanceConfigError::WrenchTimeout { value: 0.0 });
    assert_eq!(e.to_string(), "wrench_timeout_s = 0: must be > 0");
    let law = AdmittanceLaw::AclogOnly {
        inertia: [1.5; 6],
        damping: [10.0; 6],
        stiffness: [10.0, 10.0, 10.0, 200.0, -200.0, 200.0],
    };
    let e = AdmittanceCore::new(&lwr(), &law, pipeline(), 0.05).unwrap_err();
    assert!(
        matches!(
            e,
            AdmittanceConfigError::Law(AdmittanceLawError::Stiffness(_))
        ),
        "{e:?}"
    );
    assert!(e.to_string().starts_with("stiffness: "), "{e}");
}

#[test]
fn every_inner_loop_runs_in_the_servo() {
    let chain = lwr();
    let mut data = ChainData::new(&chain);
    let x0 = *forward_kinematics(&chain, &mut data, &Q0).unwrap();
    let reference = Some((PoseTrajectory::at_rest(x0), true));
    let gains = (25.0, 10.0, 10.0);
    for inner in [
        InnerLoop::default_kinematic(),
        InnerLoop::Tpid {
            kp: gains.0,
            kd: gains.1,
            ki: gains.2,
        },
        InnerLoop::Tidfl {
            kp: gains.0,
            kd: gains.1,
            ki: gains.2,
        },
        InnerLoop::Tac {
            kp: gains.0,
            kd: gains.1,
            ki: gains.2,
            alpha: 0.5,
            rate: 0.1,
            initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
        },
    ] {
        let mut servo = ServoCore::new(&chain, &inner, 1.0, 2.0).unwrap();
        for _ in 0..20 {
            let cmd = servo
                .step(
                    &ServoInput {
                        q: &Q0,
                        reference,
                        hold: false,
                        link_hold: None,
                        commanded: None,
                    },
                    1e-3,
                )
                .unwrap();
            assert_eq!(cmd.torque, inner.is_torque());
            assert!(
                cmd.q
                    .iter()
                    .chain(&cmd.qd)
                    .chain(&cmd.tau)
                    .all(|v| v.is_finite())
            );
        }
        assert_eq!(servo.mode(), ServoMode::Tracking, "{inner:?}");
        let cmd = servo
            .step(
                &ServoInput {
                    q: &Q0,
                    reference,
                    hold: false,
                    link_hold: None,
                    commanded: None,
                },
                1e-3,
            )
            .unwrap();
        if inner.is_torque() {
            // at the reference and at rest: the torque holds the arm against gravity
            assert!(
                cmd.tau.iter().any(|t| t.abs() > 1.0),
                "{inner:?}: {:?}",
                cmd.tau
            );
        } else {
            // at the reference: the commanded joints stay where they are
            for (q, q0) in cmd.q.iter().zip(&Q0) {
                assert!((q - q0).abs() < 1e-6, "{q} vs {q0}");
            }
        }
    }
}
