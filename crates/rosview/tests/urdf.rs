//! The URDF of a chain: byte for byte the committed one, and its forward kinematics (by
//! Pinocchio reading the XML, tools/reference/ros2_types.py) equal to `model`'s.
//!
//! `ROSVIEW_WRITE_URDF=1 cargo test -p rosview --test urdf` rewrites the committed URDFs (then
//! rerun the Python script for their kinematics).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use common::{chain, fixtures, reference};
use dq::{Quat, UnitDualQuat, UnitQuat, Vec3};
use model::{ChainData, kinematics};
use rosview::urdf::{UrdfChain, UrdfNames, rpy, urdf};
use rosview::{RosSettings, RosView};

/// The robots with a committed URDF: (description, cell).
const ROBOTS: [(&str, &str); 2] = [("lwr4plus.toml", "lwr4plus"), ("lbr4plus.toml", "lbr4plus")];

fn generated(description: &str, cell: &str) -> String {
    let view = RosView::new(RosSettings::new(cell), &chain(description)).unwrap();
    view.robot_description().to_string()
}

#[test]
fn urdf_equals_the_committed_one() {
    for (description, cell) in ROBOTS {
        let path = fixtures().join(format!("{cell}.urdf"));
        let text = generated(description, cell);
        if std::env::var_os("ROSVIEW_WRITE_URDF").is_some() {
            std::fs::write(&path, &text).unwrap();
        }
        let committed = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (ROSVIEW_WRITE_URDF=1 writes it)", path.display()));
        assert_eq!(
            text, committed,
            "{cell}: the URDF changed; ROSVIEW_WRITE_URDF=1 rewrites it"
        );
    }
}

fn rot_err(a: &Quat, b: &Quat) -> f64 {
    // q and -q are the same rotation
    let d = |s: f64| {
        ((a.w - s * b.w).powi(2)
            + (a.x - s * b.x).powi(2)
            + (a.y - s * b.y).powi(2)
            + (a.z - s * b.z).powi(2))
        .sqrt()
    };
    d(1.0).min(d(-1.0))
}

#[test]
fn pinocchio_forward_kinematics_of_the_urdf_equals_the_model() {
    let f = reference();
    let robots = f["urdf"]
        .as_array()
        .expect("the fixture has no URDF kinematics");
    assert_eq!(robots.len(), ROBOTS.len());
    for (description, cell) in ROBOTS {
        let r = robots
            .iter()
            .find(|r| {
                r["file"]
                    .as_str()
                    .unwrap()
                    .ends_with(&format!("/{cell}.urdf"))
            })
            .unwrap_or_else(|| panic!("no kinematics for {cell}"));
        assert_eq!(r["tool_frame"], format!("{cell}/tool"));
        let c = chain(description);
        let mut data = ChainData::new(&c);
        let configs = r["configs"].as_array().unwrap();
        assert!(configs.len() >= 8);
        let mut worst: f64 = 0.0;
        for cfg in configs {
            let q: Vec<f64> = cfg["q"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let t: Vec<f64> = cfg["translation"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let xyzw: Vec<f64> = cfg["quaternion_xyzw"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let x = *kinematics::forward_kinematics(&c, &mut data, &q).unwrap();
            let p = x.translation();
            let dp = (p - Vec3::new(t[0], t[1], t[2])).norm();
            let dr = rot_err(
                &x.rotation().quat(),
                &Quat::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]),
            );
            worst = worst.max(dp).max(dr);
            assert!(
                dp < 1e-9 && dr < 1e-9,
                "{cell} at {q:?}: position off by {dp}, rotation by {dr}"
            );
        }
        println!("{cell}: worst difference to Pinocchio {worst:e}");
    }
}

#[test]
fn urdf_transforms_compose_to_the_model_at_random_configurations() {
    // the transforms /tf carries (joint_transform) against model's forward kinematics, for
    // every serial description, locked joints included
    let mut seed: u64 = 0x2026_1217;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 6.0 - 3.0
    };
    for description in ["lwr4plus.toml", "lbr4plus.toml", "bazar_right_arm.toml"] {
        let full = chain(description);
        for c in [full.clone(), full.with_locked(&[(2, 0.4)]).unwrap()] {
            let fixed = UrdfChain::new(&c).unwrap();
            let mut data = ChainData::new(&c);
            for _ in 0..20 {
                let q: Vec<f64> = (0..c.dof()).map(|_| next()).collect();
                let x = *kinematics::forward_kinematics(&c, &mut data, &q).unwrap();
                let mut k = fixed.base;
                let mut free = q.iter();
                for i in 0..c.joint_count() {
                    let qi = if fixed.free[i] {
                        *free.next().unwrap()
                    } else {
                        0.0
                    };
                    k = k * fixed.joint_transform(i, qi);
                    let want = data.joint_frame(i + 1).unwrap();
                    let d = (k.vec8() - want.vec8()).norm();
                    assert!(d < 1e-12, "{description}: frame {} off by {d}", i + 1);
                }
                k = k * fixed.tool;
                let d = (k.vec8() - x.vec8()).norm();
                assert!(d < 1e-12, "{description}: tool off by {d}");
            }
        }
    }
}

#[test]
fn rpy_rebuilds_the_rotation() {
    let rot = |axis: Vec3, a: f64| UnitQuat::from_axis_angle(&nalgebra_unit(axis), a);
    for (axis, a) in [
        (Vec3::new(1.0, 0.0, 0.0), 1.2),
        (Vec3::new(0.0, 1.0, 0.0), std::f64::consts::FRAC_PI_2),
        (Vec3::new(0.0, 1.0, 0.0), -std::f64::consts::FRAC_PI_2),
        (Vec3::new(0.3, -0.5, 0.8), 2.5),
        (Vec3::new(0.0, 0.0, 1.0), 3.0),
    ] {
        let r = rot(axis, a);
        let [ro, pi, ya] = rpy(&r);
        let z = rot(Vec3::z(), ya);
        let y = rot(Vec3::y(), pi);
        let x = rot(Vec3::x(), ro);
        let back = UnitDualQuat::from_rotation(&z)
            * UnitDualQuat::from_rotation(&y)
            * UnitDualQuat::from_rotation(&x);
        let e = rot_err(&back.rotation().quat(), &r.quat());
        assert!(e < 1e-12, "axis {axis:?} angle {a}: off by {e}");
    }
}

fn nalgebra_unit(v: Vec3) -> nalgebra::Unit<Vec3> {
    nalgebra::Unit::new_normalize(v)
}

#[test]
fn urdf_names_links_joints_and_limits() {
    let c = chain("lwr4plus.toml");
    let names = UrdfNames::new("c1", c.joint_count());
    let text = urdf("c1", &c, &UrdfChain::new(&c).unwrap(), &names);
    assert!(text.starts_with("<?xml version=\"1.0\"?>"));
    assert!(text.contains("<robot name=\"c1\">"));
    assert_eq!(text.matches("type=\"revolute\"").count(), 7);
    assert_eq!(text.matches("<link name=").count(), 10); // base, link_0..7, tool
    assert!(text.contains("<joint name=\"c1/joint_7\" type=\"revolute\"><parent link=\"c1/link_6\"/><child link=\"c1/link_7\"/>"));
    // the LWR4+'s first joint: +-170 degrees, 176 N m, 110 degrees/s
    let l = &c.params().limits[0];
    assert!(text.contains(&format!(
        "<limit lower=\"{}\" upper=\"{}\" effort=\"176\" velocity=\"{}\"/>",
        l.position_min, l.position_max, l.velocity
    )));
    assert!((l.position_max - 170f64.to_radians()).abs() < 1e-12);
    // a locked joint is fixed, and its name stays
    let locked = c.with_locked(&[(2, 0.4)]).unwrap();
    let text = urdf("c1", &locked, &UrdfChain::new(&locked).unwrap(), &names);
    assert_eq!(text.matches("type=\"revolute\"").count(), 6);
    assert!(text.contains("<joint name=\"c1/joint_3\" type=\"fixed\">"));
}
