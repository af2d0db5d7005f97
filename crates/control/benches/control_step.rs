//! One `step` of each controller (criterion), the model evaluation included, on the LWR4+.
#![allow(missing_docs, clippy::unwrap_used, clippy::panic)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use control::admittance::{
    AcIm, AcImParams, AcLog, AcLogOnly, AcLogOnlyParams, AcLogParams, AdmittanceInput,
    PoseTrajectory,
};
use control::kinematic::{
    FirstOrderKinematic, FirstOrderParams, SecondOrderKinematic, SecondOrderParams,
};
use control::{Spd3, Spd6};
use criterion::{Criterion, criterion_group, criterion_main};
use dq::{PureDualQuat, UnitDualQuat, UnitQuat, Vec3, Vec6};
use model::kinematics::forward_kinematics;
use model::{ChainData, Robot};
use nalgebra::Unit;

fn bench(c: &mut Criterion) {
    let chain = match common::load("lwr4plus.toml").robot {
        Robot::Serial(ch) => ch,
        Robot::BimanualMobile(_) => panic!(),
    };
    let m = Spd6::scaled_identity(1.5).unwrap();
    let b = Spd6::scaled_identity(300.0).unwrap();
    let k3 = Spd3::scaled_identity(80.0).unwrap();
    let desired = PoseTrajectory::at_rest(UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(0.2, 0.9, -0.1)),
        0.7,
        &Vec3::new(0.4, -0.1, 0.5),
    ));
    let input = AdmittanceInput {
        desired,
        wrench: PureDualQuat::new(Vec3::new(1.0, -4.5, 0.3), Vec3::new(0.05, 0.1, -0.02)),
        r_eff: UnitQuat::from_axis_angle(&Unit::new_normalize(Vec3::new(1.0, 0.0, 0.3)), 0.5),
    };
    let mut aclog = AcLog::new(AcLogParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k3,
        stiffness_translation: k3,
        unwinding_switch: true,
    });
    c.bench_function("aclog_step", |bn| {
        bn.iter(|| aclog.step(black_box(&input), 1e-3).unwrap())
    });
    let mut acim = AcIm::new(AcImParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k3,
        stiffness_translation: k3,
    });
    c.bench_function("acim_step", |bn| {
        bn.iter(|| acim.step(black_box(&input), 1e-3).unwrap())
    });
    let mut only = AcLogOnly::new(AcLogOnlyParams {
        inertia: m,
        damping: b,
        stiffness: Spd6::scaled_identity(100.0).unwrap(),
    });
    c.bench_function("aclog_only_step", |bn| {
        bn.iter(|| only.step(black_box(&input), 1e-3).unwrap())
    });

    let q = [0.1, 0.5, -0.2, -1.3, 0.2, 0.8, 0.1];
    let qd = [0.05, -0.1, 0.02, 0.1, -0.05, 0.03, 0.0];
    let mut d = ChainData::new(&chain);
    let goal = PoseTrajectory::at_rest(
        *forward_kinematics(&chain, &mut d, &[0.3, 0.7, -0.2, -1.1, 0.3, 0.6, 0.4]).unwrap(),
    );
    let mut k1 = FirstOrderKinematic::new(
        FirstOrderParams {
            gain: Spd6::scaled_identity(5.0).unwrap(),
            unwinding_switch: true,
            rank_tolerance: 1e-9,
        },
        &chain,
    )
    .unwrap();
    c.bench_function("kinematic_first_order_step", |bn| {
        bn.iter(|| {
            k1.step(&chain, black_box(&q), &goal, 1e-3).unwrap();
        })
    });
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
    c.bench_function("kinematic_second_order_step", |bn| {
        bn.iter(|| {
            k2.step(&chain, black_box(&q), black_box(&qd), &goal, 1e-3)
                .unwrap();
        })
    });
    use control::dynamic::{Adaptive, AdaptiveKind, AdaptiveParams, JointGains, JointReference};
    let gains = JointGains::uniform(7, 100.0, 20.0, 50.0, 1.0);
    let mut acd = Adaptive::new(
        AdaptiveParams {
            gains,
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
            kind: AdaptiveKind::Acd {
                return_rate: vec![10.0; 7],
            },
        },
        &chain,
    )
    .unwrap();
    let zeros = [0.0; 7];
    let qdes = [0.2, 0.6, -0.1, -1.2, 0.1, 0.7, 0.0];
    let reference = JointReference {
        q: &qdes,
        qd: &zeros,
        qdd: &zeros,
    };
    c.bench_function("acd_step", |bn| {
        bn.iter(|| {
            acd.step(&chain, black_box(&q), black_box(&qd), &reference, 2e-3)
                .unwrap();
        })
    });
    use control::dynamic::{Idfl, PidGravity};
    use control::task_space::{TaskAdaptive, TaskGains, TaskLaw, TaskSpaceController};
    let jg = JointGains::uniform(7, 100.0, 20.0, 50.0, 1.0);
    let mut idfl = Idfl::new(jg.clone(), &chain).unwrap();
    c.bench_function("idfl_step", |bn| {
        bn.iter(|| {
            idfl.step(&chain, black_box(&q), black_box(&qd), &reference, 2e-3)
                .unwrap();
        })
    });
    let mut pid = PidGravity::new(jg.clone(), &chain).unwrap();
    c.bench_function("pid_gravity_step", |bn| {
        bn.iter(|| {
            pid.step(&chain, black_box(&q), black_box(&qd), &reference, 2e-3)
                .unwrap();
        })
    });
    let mut acm = Adaptive::new(
        AdaptiveParams {
            gains: jg.clone(),
            alpha: 1.5,
            rates: vec![0.15; 7],
            initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
            kind: AdaptiveKind::Acm { beta: 0.015 },
        },
        &chain,
    )
    .unwrap();
    c.bench_function("acm_step", |bn| {
        bn.iter(|| {
            acm.step(&chain, black_box(&q), black_box(&qd), &reference, 2e-3)
                .unwrap();
        })
    });
    let tg = TaskGains {
        joint: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
        integral_limits: [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06],
    };
    for (name, law) in [("tidfl_step", TaskLaw::Tidfl), ("tpid_step", TaskLaw::Tpid)] {
        let mut t = TaskSpaceController::new(law, tg.clone(), &chain).unwrap();
        c.bench_function(name, |bn| {
            bn.iter(|| {
                t.step(&chain, black_box(&q), black_box(&qd), &goal, 5e-3)
                    .unwrap();
            })
        });
    }
    let mut tac = TaskAdaptive::new(
        tg,
        AdaptiveParams {
            gains: jg,
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
            kind: AdaptiveKind::Acd {
                return_rate: vec![10.0; 7],
            },
        },
        &chain,
    )
    .unwrap();
    c.bench_function("tac_step", |bn| {
        bn.iter(|| {
            tac.step(&chain, black_box(&q), black_box(&qd), &goal, 5e-3)
                .unwrap();
        })
    });
    let mut twist = control::admittance::AcLogTwist::new(AcLogParams {
        inertia: m,
        damping: b,
        stiffness_rotation: k3,
        stiffness_translation: k3,
        unwinding_switch: true,
    });
    let twist_input = control::admittance::TwistAdmittanceInput {
        desired,
        wrench: input.wrench,
        x_eff: desired.x,
    };
    c.bench_function("aclog_twist_step", |bn| {
        bn.iter(|| twist.step(black_box(&twist_input), 1e-3).unwrap())
    });
    let _ = Vec6::zeros();
}

criterion_group!(benches, bench);
criterion_main!(benches);
