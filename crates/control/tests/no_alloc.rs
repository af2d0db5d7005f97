//! Every controller's `step` runs without touching the heap once the controller exists.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;
#[path = "../../model/tests/common/counting_alloc.rs"]
mod counting_alloc;

use control::admittance::{
    AcIm, AcImParams, AcLog, AcLogOnly, AcLogOnlyParams, AcLogParams, AdmittanceInput,
    PoseTrajectory,
};
use control::dynamic::{
    Adaptive, AdaptiveKind, AdaptiveParams, Idfl, JointGains, JointReference, PidGravity,
};
use control::kinematic::{
    FirstOrderKinematic, FirstOrderParams, SecondOrderKinematic, SecondOrderParams,
};
use control::{Spd3, Spd6};
use counting_alloc::count;
use dq::{PureDualQuat, UnitDualQuat, UnitQuat, Vec3};
use model::Robot;
use nalgebra::Unit;

#[test]
fn no_controller_step_allocates() {
    let (n, v) = count(|| vec![0u8; 10]);
    assert!(
        n >= 1 && v.len() == 10,
        "the counting allocator is in place"
    );
    let chain = match common::load("lwr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    };
    let m = Spd6::scaled_identity(1.5).unwrap();
    let b = Spd6::scaled_identity(300.0).unwrap();
    let k = Spd3::scaled_identity(80.0).unwrap();
    let desired = PoseTrajectory::at_rest(UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(0.2, 0.9, -0.1)),
        0.7,
        &Vec3::new(0.4, -0.1, 0.5),
    ));
    let input = AdmittanceInput {
        desired,
        wrench: PureDualQuat::new(Vec3::new(1.0, -4.5, 0.3), Vec3::new(0.05, 0.1, -0.02)),
        r_eff: UnitQuat::IDENTITY,
    };
    let mut aclog = AcLog::new(AcLogParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k,
        stiffness_translation: k,
        unwinding_switch: true,
    });
    let mut acim = AcIm::new(AcImParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k,
        stiffness_translation: k,
    });
    let mut only = AcLogOnly::new(AcLogOnlyParams {
        inertia: m,
        damping: b,
        stiffness: Spd6::scaled_identity(100.0).unwrap(),
    });
    let q = [0.1, 0.5, -0.2, -1.3, 0.2, 0.8, 0.1];
    let qd = [0.05, -0.1, 0.02, 0.1, -0.05, 0.03, 0.0];
    let mut k1 = FirstOrderKinematic::new(
        FirstOrderParams {
            gain: Spd6::scaled_identity(5.0).unwrap(),
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    let mut k2 = SecondOrderKinematic::new(
        SecondOrderParams {
            gain_p: Spd6::scaled_identity(25.0).unwrap(),
            gain_d: Spd6::scaled_identity(10.0).unwrap(),
            dissipation: 1.0,
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    let gains = JointGains::uniform(7, 100.0, 20.0, 50.0, 1.0);
    let mut idfl = Idfl::new(gains.clone(), &chain).unwrap();
    let mut pid = PidGravity::new(gains.clone(), &chain).unwrap();
    let mut acm = Adaptive::new(
        AdaptiveParams {
            gains: gains.clone(),
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: vec![0.05; 7],
            kind: AdaptiveKind::Acm { beta: 0.01 },
        },
        &chain,
    )
    .unwrap();
    let mut acd = Adaptive::new(
        AdaptiveParams {
            gains,
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: vec![0.05; 7],
            kind: AdaptiveKind::Acd {
                return_rate: vec![10.0; 7],
            },
        },
        &chain,
    )
    .unwrap();
    let tgains = control::task_space::TaskGains {
        joint: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
        integral_limits: [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06],
    };
    let mut tpid = control::task_space::TaskSpaceController::new(
        control::task_space::TaskLaw::Tpid,
        tgains.clone(),
        &chain,
    )
    .unwrap();
    let mut tidfl = control::task_space::TaskSpaceController::new(
        control::task_space::TaskLaw::Tidfl,
        tgains.clone(),
        &chain,
    )
    .unwrap();
    let mut tac = control::task_space::TaskAdaptive::new(
        tgains,
        AdaptiveParams {
            gains: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: vec![0.05; 7],
            kind: AdaptiveKind::Acd {
                return_rate: vec![10.0; 7],
            },
        },
        &chain,
    )
    .unwrap();
    let mut filter = control::filter::JointFilter::new(7, 0.3).unwrap();
    let mut twist = control::admittance::AcLogTwist::new(AcLogParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k,
        stiffness_translation: k,
        unwinding_switch: true,
    });
    let twist_input = control::admittance::TwistAdmittanceInput {
        desired,
        wrench: input.wrench,
        x_eff: desired.x,
    };
    let wb_params = AcLogParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k,
        stiffness_translation: k,
        unwinding_switch: true,
    };
    let mut wb_adm = control::admittance::WholeBodyAdmittance::new(wb_params, wb_params);
    let wb_input = control::admittance::WholeBodyAdmittanceInput {
        absolute: desired,
        relative: desired,
        external: input.wrench,
        internal: input.wrench,
    };
    let bazar = match common::load("bazar.toml").robot {
        Robot::BimanualMobile(b) => b,
        Robot::Serial(_) => panic!(),
    };
    let mut wb_kin = control::kinematic::WholeBodyKinematic::new(
        SecondOrderParams {
            gain_p: Spd6::scaled_identity(25.0).unwrap(),
            gain_d: Spd6::scaled_identity(10.0).unwrap(),
            dissipation: 1.0,
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &bazar,
    )
    .unwrap();
    let q_wb: Vec<f64> = (0..17).map(|i| (i as f64 * 0.3).sin()).collect();
    let qd_wb: Vec<f64> = (0..17).map(|i| (i as f64 * 0.2).cos() * 0.1).collect();
    let qref = [0.0; 7];
    let reference = JointReference {
        q: &qref,
        qd: &qref,
        qdd: &qref,
    };
    // the closed sets, every variant
    let mut set_aclog = control::admittance::AdmittanceController::AcLog(aclog.clone());
    let mut set_only = control::admittance::AdmittanceController::AcLogOnly(only.clone());
    let mut set_acim = control::admittance::AdmittanceController::AcIm(acim.clone());
    let set_wrench = input.wrench;
    let mut motion: Vec<control::motion::MotionController> = [
        control::motion::InnerLoop::default_kinematic(),
        control::motion::InnerLoop::Tpid {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
        },
        control::motion::InnerLoop::Tidfl {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
        },
        control::motion::InnerLoop::Tac {
            kp: 25.0,
            kd: 10.0,
            ki: 10.0,
            alpha: 0.5,
            rate: 0.1,
            initial: vec![0.05; 7],
        },
    ]
    .iter()
    .map(|inner| control::motion::MotionController::new(inner, &chain).unwrap())
    .collect();
    let (mut q_cmd, mut qd_cmd) = (q, qd);
    let dt = 1e-3;
    type Call<'a> = Box<dyn FnMut() + 'a>;
    let mut calls: Vec<(&str, Call)> = vec![
        (
            "aclog",
            Box::new(|| {
                aclog.step(&input, dt).unwrap();
            }),
        ),
        (
            "acim",
            Box::new(|| {
                acim.step(&input, dt).unwrap();
            }),
        ),
        (
            "aclog_only",
            Box::new(|| {
                only.step(&input, dt).unwrap();
            }),
        ),
        (
            "kinematic first order",
            Box::new(|| {
                k1.step(&chain, &q, &desired, dt).unwrap();
            }),
        ),
        (
            "kinematic second order",
            Box::new(|| {
                k2.step(&chain, &q, &qd, &desired, dt).unwrap();
            }),
        ),
        (
            "idfl",
            Box::new(|| {
                idfl.step(&chain, &q, &qd, &reference, dt).unwrap();
            }),
        ),
        (
            "pid",
            Box::new(|| {
                pid.step(&chain, &q, &qd, &reference, dt).unwrap();
            }),
        ),
        (
            "acm",
            Box::new(|| {
                acm.step(&chain, &q, &qd, &reference, dt).unwrap();
            }),
        ),
        (
            "acd",
            Box::new(|| {
                acd.step(&chain, &q, &qd, &reference, dt).unwrap();
            }),
        ),
        (
            "tpid",
            Box::new(|| {
                tpid.step(&chain, &q, &qd, &desired, dt).unwrap();
            }),
        ),
        (
            "tidfl",
            Box::new(|| {
                tidfl.step(&chain, &q, &qd, &desired, dt).unwrap();
            }),
        ),
        (
            "tac",
            Box::new(|| {
                tac.step(&chain, &q, &qd, &desired, dt).unwrap();
            }),
        ),
        (
            "filter",
            Box::new(|| {
                filter.update(&q, dt);
            }),
        ),
        (
            "aclog twist",
            Box::new(|| {
                twist.step(&twist_input, dt).unwrap();
            }),
        ),
        (
            "whole-body admittance",
            Box::new(|| {
                wb_adm.step(&wb_input, dt).unwrap();
            }),
        ),
        (
            "whole-body kinematic",
            Box::new(|| {
                wb_kin
                    .step(&bazar, &q_wb, &qd_wb, &desired, &desired, dt)
                    .unwrap();
            }),
        ),
        (
            "admittance set: aclog",
            Box::new(|| {
                set_aclog.step(&input, dt).unwrap();
                set_aclog.step_displacement(&set_wrench, dt).unwrap();
                let _ = (set_aclog.energy(), set_aclog.state());
            }),
        ),
        (
            "admittance set: aclog_only",
            Box::new(|| {
                set_only.step(&input, dt).unwrap();
                set_only.step_displacement(&set_wrench, dt).unwrap();
                let _ = (set_only.energy(), set_only.state());
            }),
        ),
        (
            "admittance set: acim",
            Box::new(|| {
                set_acim.step(&input, dt).unwrap();
                set_acim.step_displacement(&set_wrench, dt).unwrap();
                let _ = (set_acim.energy(), set_acim.state());
            }),
        ),
        (
            "motion set: every law",
            Box::new(|| {
                for m in motion.iter_mut() {
                    m.step(&chain, &q, &qd, &desired, dt).unwrap();
                    if !m.is_torque() {
                        m.step_position(&chain, &mut q_cmd, &mut qd_cmd, &desired, dt)
                            .unwrap();
                    }
                }
            }),
        ),
    ];
    for (name, call) in calls.iter_mut() {
        call();
        let (n, ()) = count(call);
        assert_eq!(n, 0, "{name} allocated {n} times in one step");
    }
}
