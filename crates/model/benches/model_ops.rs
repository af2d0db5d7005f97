//! Criterion benchmarks of the 7-joint arm's hot calls on the LWR4+ description.
//! `tools/bench/model_vs_references.py` runs the same calls through Pinocchio (C++) and
//! dqrobotics in the same run and prints a side-by-side table.
#![allow(missing_docs, clippy::unwrap_used, clippy::panic)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use model::dynamics::{coriolis, forward_dynamics, gravity, inverse_dynamics, mass_matrix};
use model::kinematics::pose_jacobian_derivative;
use model::{ChainData, MotorInertia, Robot};

fn bench(c: &mut Criterion) {
    let chain = match common::load("lwr4plus.toml").robot {
        Robot::Serial(ch) => ch,
        Robot::BimanualMobile(_) => panic!("lwr4plus.toml is an arm"),
    };
    let mut d = ChainData::new(&chain);
    let q = [0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2];
    let qd = [0.3, 0.1, -0.2, 0.4, -0.5, 0.2, 0.1];
    let qdd = [1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 0.05];
    let m = MotorInertia::Exclude;
    c.bench_function("pose_jacobian_and_derivative", |b| {
        b.iter(|| {
            pose_jacobian_derivative(&chain, &mut d, black_box(&q), black_box(&qd)).unwrap();
        })
    });
    c.bench_function("mass_matrix", |b| {
        b.iter(|| {
            mass_matrix(&chain, &mut d, black_box(&q), m).unwrap();
        })
    });
    c.bench_function("gravity", |b| {
        b.iter(|| {
            gravity(&chain, &mut d, black_box(&q)).unwrap();
        })
    });
    c.bench_function("coriolis_v", |b| {
        b.iter(|| {
            coriolis(
                &chain,
                &mut d,
                black_box(&q),
                black_box(&qd),
                black_box(&qdd),
            )
            .unwrap();
        })
    });
    c.bench_function("inverse_dynamics", |b| {
        b.iter(|| {
            inverse_dynamics(
                &chain,
                &mut d,
                black_box(&q),
                black_box(&qd),
                black_box(&qdd),
                m,
            )
            .unwrap();
        })
    });
    c.bench_function("forward_dynamics", |b| {
        b.iter(|| {
            forward_dynamics(
                &chain,
                &mut d,
                black_box(&q),
                black_box(&qd),
                black_box(&qdd),
                m,
            )
            .unwrap();
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
