//! The unwinding problem of section 4.1.2.1 in numbers: a pose error written in the hemisphere
//! of `-1` (E7's `x_cd = cos(pi + 0.1) + k sin(pi + 0.1)`), its plain log (a rotation of almost
//! 2 pi the long way) and its switched log (4.24) (0.2 rad the short way); then the geometric
//! power (Definition 3.1) interpolating a pose, with `Q8` (3.14) and `G_log` (3.26) applied to
//! one log rate at each step.
//!
//! `cargo run --release -p dq --example unwinding`
#![allow(missing_docs)]

use core::f64::consts::PI;
use std::process::ExitCode;

use dq::differential::{g_log, q8};
use dq::unwinding::{Sheet, switched_argument, switched_log};
use dq::{Quat, UnitDualQuat, UnitQuat, Vec3, Vec6};
use nalgebra::Unit;

fn main() -> ExitCode {
    let a = PI + 0.1;
    let x_cd = UnitDualQuat::from_rotation(&UnitQuat::new_unchecked(Quat::new(
        a.cos(),
        0.0,
        0.0,
        a.sin(),
    )));
    let plain = x_cd.log();
    let switched = switched_log(&x_cd);
    let (_, sheet) = switched_argument(&x_cd);
    println!(
        "x_cd = cos(pi + 0.1) + k sin(pi + 0.1) = {:?}",
        x_cd.vec8().as_slice()
    );
    println!(
        "  plain log (Prop. 3.1): rotation {:.6} rad about {:?}",
        2.0 * plain.primary.norm(),
        plain.primary.normalize().as_slice()
    );
    println!(
        "  switched log (4.24):   rotation {:.6} rad about {:?} (sheet {:?})",
        2.0 * switched.primary.norm(),
        switched.primary.normalize().as_slice(),
        sheet
    );
    if sheet != Sheet::Negative {
        eprintln!("error: the switch should have chosen -x_cd");
        return ExitCode::FAILURE;
    }

    // A pose 1.5 rad about (1, 1, 0) and 0.4 m along x; its geometric powers interpolate it.
    let axis = Unit::new_normalize(Vec3::new(1.0, 1.0, 0.0));
    let goal = UnitDualQuat::from_axis_angle_translation(&axis, 1.5, &Vec3::new(0.4, 0.0, 0.0));
    println!("\ninterpolating x^lambda (Definition 3.1) toward a 1.5 rad, 0.4 m pose:");
    println!("  lambda  angle(rad)  |p| (m)   |Q8 dy|   |G_log dy| (twist)");
    let dy = Vec6::from([0.1, 0.0, 0.0, 0.05, 0.0, 0.0]);
    for i in 0..=5 {
        let l = i as f64 / 5.0;
        let x = goal.powf(l);
        println!(
            "  {l:6.2}  {:10.6}  {:8.5}  {:8.5}  {:10.5}",
            x.angle(),
            x.translation().norm(),
            (q8(&x) * dy).norm(),
            (g_log(&x) * dy).norm()
        );
    }
    ExitCode::SUCCESS
}
