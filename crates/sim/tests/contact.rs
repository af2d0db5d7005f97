//! Contact environments and the F/T sensor model.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use dq::{PureDualQuat, UnitDualQuat, UnitQuat, Vec3};
use nalgebra::Unit;
use sim::{Environment, FtSensor, FtSensorParams, Rng};

const G: Vec3 = Vec3::new(0.0, 0.0, -9.81);

#[test]
fn a_carried_mass_weighs_while_it_is_carried() {
    let env = Environment::CarriedMass {
        mass: 0.44,
        gravity: G,
        placed: 2.0,
        removed: 14.0,
    };
    let x = UnitDualQuat::IDENTITY;
    assert_eq!(env.wrench(1.0, &x, &Vec3::zeros()), PureDualQuat::ZERO);
    let w = env.wrench(5.0, &x, &Vec3::zeros());
    assert!(
        (w.primary - Vec3::new(0.0, 0.0, -4.3164)).norm() < 1e-12,
        "E5: about -4.5 N in z"
    );
    assert_eq!(env.wrench(14.0, &x, &Vec3::zeros()), PureDualQuat::ZERO);
}

#[test]
fn a_wall_pushes_back_only_when_penetrated() {
    let env = Environment::Wall {
        point: Vec3::new(0.0, 0.0, 0.5),
        normal: Vec3::z(),
        stiffness: 1000.0,
        damping: 10.0,
    };
    let above = UnitDualQuat::from_translation(&Vec3::new(0.1, 0.0, 0.6));
    assert_eq!(env.wrench(0.0, &above, &Vec3::zeros()), PureDualQuat::ZERO);
    let inside = UnitDualQuat::from_translation(&Vec3::new(0.1, 0.0, 0.49));
    let w = env.wrench(0.0, &inside, &Vec3::zeros());
    assert!((w.primary - Vec3::new(0.0, 0.0, 10.0)).norm() < 1e-9);
    // moving out fast: the damping would pull, the wall never does
    let w = env.wrench(0.0, &inside, &Vec3::new(0.0, 0.0, 5.0));
    assert_eq!(w.primary, Vec3::zeros());
}

#[test]
fn a_push_profile_is_interpolated_and_sums_add() {
    let push = Environment::Push(vec![
        (1.0, [0.0; 6]),
        (2.0, [10.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
        (3.0, [10.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
    ]);
    let x = UnitDualQuat::IDENTITY;
    assert_eq!(push.wrench(0.5, &x, &Vec3::zeros()), PureDualQuat::ZERO);
    let w = push.wrench(1.5, &x, &Vec3::zeros());
    assert!((w.primary[0] - 5.0).abs() < 1e-12 && (w.dual[2] - 0.5).abs() < 1e-12);
    assert_eq!(push.wrench(3.5, &x, &Vec3::zeros()), PureDualQuat::ZERO);
    let both = Environment::Sum(vec![
        push.clone(),
        Environment::CarriedMass {
            mass: 1.0,
            gravity: G,
            placed: 0.0,
            removed: 10.0,
        },
    ]);
    let w = both.wrench(2.5, &x, &Vec3::zeros());
    assert!((w.primary - Vec3::new(10.0, 0.0, -9.81)).norm() < 1e-12);
}

fn sensor(noise: f64, resolution: f64, seed: u64) -> FtSensor {
    FtSensor::new(FtSensorParams {
        sensor_in_flange: UnitDualQuat::from_translation(&Vec3::new(0.0, 0.0, -0.05)),
        tool_mass: 0.3,
        tool_com: Vec3::new(0.0, 0.0, 0.04),
        bias: [0.5, -0.2, 1.0, 0.01, 0.0, -0.02],
        noise_std: [noise; 6],
        resolution: [resolution; 6],
        seed,
    })
}

#[test]
fn the_sensor_sees_the_tool_weight_the_lever_arm_and_its_bias() {
    let s = sensor(0.0, 0.0, 1);
    // flange turned 90 degrees about x: the sensor's z axis is horizontal
    let x_eff = UnitDualQuat::from_rotation_translation(
        &UnitQuat::from_axis_angle(
            &Unit::new_normalize(Vec3::x()),
            core::f64::consts::FRAC_PI_2,
        ),
        &Vec3::new(0.4, 0.0, 0.6),
    );
    let no_external = s.ideal(&x_eff, &PureDualQuat::ZERO, &G);
    // R_x(90 deg) maps the sensor's y to world z: the tool's 0.3 kg weight (world -z) reads
    // -2.943 N along the sensor's y, and at its centre of mass 0.04 m along the sensor's z it
    // makes 0.04 x 2.943 = 0.11772 N m about the sensor's x
    let expected = [0.5, -0.2 - 2.943, 1.0, 0.01 + 0.11772, 0.0, -0.02];
    for k in 0..6 {
        assert!(
            (no_external[k] - expected[k]).abs() < 1e-12,
            "channel {k}: {}",
            no_external[k]
        );
    }
    // 5 N along world x at the end-effector, whose point is 0.05 m from the sensor origin
    // along world -y: 0.25 N m about world z, which is the sensor's y
    let f = PureDualQuat::new(Vec3::new(5.0, 0.0, 0.0), Vec3::zeros());
    let with = s.ideal(&x_eff, &f, &G);
    let delta: Vec<f64> = (0..6).map(|k| with[k] - no_external[k]).collect();
    let expected = [5.0, 0.0, 0.0, 0.0, 0.25, 0.0];
    for k in 0..6 {
        assert!(
            (delta[k] - expected[k]).abs() < 1e-12,
            "channel {k}: {}",
            delta[k]
        );
    }
}

#[test]
fn noise_is_seeded_gaussian_and_quantized() {
    let x = UnitDualQuat::IDENTITY;
    let mut a = sensor(0.1, 0.0, 42);
    let mut b = sensor(0.1, 0.0, 42);
    let mut c = sensor(0.1, 0.0, 43);
    let ideal = a.ideal(&x, &PureDualQuat::ZERO, &G);
    let (mut sum, mut sq, n) = (0.0, 0.0, 20_000);
    let mut differs = false;
    for _ in 0..n {
        let ra = a.read(&x, &PureDualQuat::ZERO, &G);
        let rb = b.read(&x, &PureDualQuat::ZERO, &G);
        let rc = c.read(&x, &PureDualQuat::ZERO, &G);
        assert_eq!(ra, rb, "same seed, same readings");
        differs |= ra != rc;
        let e = ra[0] - ideal[0];
        sum += e;
        sq += e * e;
    }
    assert!(differs, "another seed, other readings");
    let mean = sum / n as f64;
    let std = (sq / n as f64 - mean * mean).sqrt();
    assert!(
        mean.abs() < 0.005 && (std - 0.1).abs() < 0.005,
        "mean {mean}, std {std}"
    );
    let mut q = sensor(0.0, 0.25, 1);
    for v in q.read(&x, &PureDualQuat::ZERO, &G) {
        assert!(((v / 0.25) - (v / 0.25).round()).abs() < 1e-12);
    }
    // the generator's uniform draws stay in (0, 1]
    let mut r = Rng::new(7);
    assert!((0..1000).all(|_| {
        let u = r.uniform();
        u > 0.0 && u <= 1.0
    }));
}
