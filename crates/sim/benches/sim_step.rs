//! One step of the simulated 7-joint arm with full dynamics (criterion): at 1 kHz, the speed in
//! simulated seconds per wall second is 1 ms divided by the step's time.
#![allow(missing_docs, clippy::unwrap_used, clippy::panic)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use dq::PureDualQuat;
use model::{MotorInertia, Robot};
use sim::{Integrator, TorqueArm, TorqueArmParams};

fn bench(c: &mut Criterion) {
    let chain = match common::load("lwr4plus.toml").robot {
        Robot::Serial(ch) => ch,
        Robot::BimanualMobile(_) => panic!(),
    };
    let q0 = [0.1, 0.5, -0.2, -1.3, 0.2, 0.8, 0.1];
    let tau = [0.0; 7];
    for (name, integrator) in [
        ("torque_arm_euler_step", Integrator::SemiImplicitEuler),
        ("torque_arm_rk4_step", Integrator::Rk4),
    ] {
        let mut arm = TorqueArm::new(
            &chain,
            TorqueArmParams {
                motor_inertia: MotorInertia::Include,
                friction: vec![0.1; 7],
                integrator,
            },
            &q0,
        )
        .unwrap();
        c.bench_function(name, |b| {
            b.iter(|| {
                // restart often enough that the free fall stays in range
                if arm.q()[1].abs() > 2.0 {
                    arm.set_state(&q0, &[0.0; 7]).unwrap();
                }
                arm.step(&chain, black_box(&tau), &PureDualQuat::ZERO, 1e-3)
                    .unwrap();
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
