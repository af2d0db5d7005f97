//! Criterion benchmarks of the hot DQ operations. `tools/bench/dq_vs_dqrobotics.py` runs this
//! and the same operations through dqrobotics in one go and prints both with their ratio.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use dq::differential::{g_log_inv, q8, q8_dot};
use dq::{PureDualQuat, UnitDualQuat, Vec3, Vec6};
use nalgebra::Unit;

fn poses() -> (UnitDualQuat, UnitDualQuat) {
    let a = UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(0.3, -0.5, 0.8)),
        1.234,
        &Vec3::new(0.1, -0.4, 0.7),
    );
    let b = UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(-0.9, 0.2, 0.1)),
        2.5,
        &Vec3::new(-0.3, 0.2, 0.05),
    );
    (a, b)
}

fn bench(c: &mut Criterion) {
    let (a, b) = poses();
    let g: PureDualQuat = a.log();
    let yd = Vec6::from([0.1, -0.2, 0.3, 0.01, 0.02, -0.03]);
    c.bench_function("product", |bn| bn.iter(|| black_box(a) * black_box(b)));
    c.bench_function("log", |bn| bn.iter(|| black_box(a).log()));
    c.bench_function("exp", |bn| bn.iter(|| UnitDualQuat::exp(black_box(&g))));
    c.bench_function("pow", |bn| bn.iter(|| black_box(a).powf(black_box(0.37))));
    c.bench_function("q8", |bn| bn.iter(|| q8(black_box(&a))));
    c.bench_function("g_log_inv", |bn| bn.iter(|| g_log_inv(black_box(&a))));
    c.bench_function("q8_dot", |bn| {
        bn.iter(|| q8_dot(black_box(&a), black_box(&yd)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
