//! The `[f64; 8]` a DQ travels as: exact round trips, and the checked way back to a pose,
//! which refuses what is not unit within `POSE_TOLERANCE`, and where that boundary lies.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use dq::{DualQuat, NotUnitError, POSE_TOLERANCE, UnitDualQuat, Vec3};
use nalgebra::Unit;
use proptest::prelude::*;

fn unit_axis() -> impl Strategy<Value = Unit<Vec3>> {
    proptest::array::uniform3(-1.0..1.0f64)
        .prop_filter("non-zero axis", |a| Vec3::from(*a).norm() > 1e-3)
        .prop_map(|a| Unit::new_normalize(Vec3::from(a)))
}

/// A pose: any rotation, a translation up to 2 m per axis.
fn pose() -> impl Strategy<Value = UnitDualQuat> {
    (
        unit_axis(),
        0.0..(2.0 * core::f64::consts::PI),
        proptest::array::uniform3(-2.0..2.0f64),
    )
        .prop_map(|(n, phi, p)| UnitDualQuat::from_axis_angle_translation(&n, phi, &Vec3::from(p)))
}

fn finite_array() -> impl Strategy<Value = [f64; 8]> {
    proptest::array::uniform8(proptest::num::f64::NORMAL | proptest::num::f64::ZERO)
}

/// `x` with its primary part scaled by `1 + s`: `|P| - 1 = s` up to rounding, `<P, D>` scaled
/// by `1 + s` too (a few 1e-16).
fn primary_scaled(x: &UnitDualQuat, s: f64) -> [f64; 8] {
    let h = x.dual_quat();
    DualQuat::new(h.primary.scale(1.0 + s), h.dual).to_array()
}

/// `x` with `c P` added to its dual part: `<P, D>` becomes `c` up to rounding, `|P|` stays 1.
fn dual_tilted(x: &UnitDualQuat, c: f64) -> [f64; 8] {
    let h = x.dual_quat();
    DualQuat::new(h.primary, h.dual + h.primary.scale(c)).to_array()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn any_dq_round_trips_bit_for_bit(a in finite_array()) {
        let h = DualQuat::from_array(&a);
        prop_assert_eq!(h.to_array(), a);
        prop_assert_eq!(<[f64; 8]>::from(DualQuat::from(a)), a);
        // the array is vec8's order (3.6)
        let v = h.vec8();
        prop_assert_eq!(v.as_slice(), &a[..]);
        prop_assert_eq!(DualQuat::from_vec8(&h.vec8()), h);
    }

    #[test]
    fn a_pose_round_trips_exactly(x in pose()) {
        let a = x.to_array();
        prop_assert_eq!(a, x.dual_quat().to_array());
        prop_assert_eq!(<[f64; 8]>::from(x), a);
        let back = UnitDualQuat::try_from_array(&a).unwrap();
        prop_assert_eq!(back, x);
        prop_assert_eq!(back.to_array(), a);
        prop_assert_eq!(UnitDualQuat::try_from(a), Ok(x));
        // -x is the same pose, and a pose too
        prop_assert_eq!(UnitDualQuat::try_from_array(&(-x).to_array()), Ok(-x));
    }

    #[test]
    fn poses_computed_in_f64_are_well_inside_the_tolerance(
        xs in proptest::collection::vec(pose(), 1..200),
    ) {
        // a product of up to 200 poses (the cell composes some ten per cycle), far from the
        // origin: its rounding is orders of magnitude below POSE_TOLERANCE
        let x = xs.iter().fold(UnitDualQuat::IDENTITY, |acc, x| acc * *x);
        let a = x.to_array();
        let h = DualQuat::from_array(&a);
        prop_assert!((h.primary.norm() - 1.0).abs() < POSE_TOLERANCE * 1e-3);
        prop_assert!(h.primary.dot(&h.dual).abs() < POSE_TOLERANCE * 1e-3);
        prop_assert!(UnitDualQuat::try_from_array(&a).is_ok());
        // and so are log and exp
        let y = UnitDualQuat::exp(&x.log());
        prop_assert!(UnitDualQuat::try_from_array(&y.to_array()).is_ok());
    }

    #[test]
    fn a_primary_part_off_unit_is_refused_with_its_norm(
        x in pose(),
        s in prop_oneof![2.0 * POSE_TOLERANCE..1.0, -1.0..(-2.0 * POSE_TOLERANCE)],
    ) {
        match UnitDualQuat::try_from_array(&primary_scaled(&x, s)) {
            Err(NotUnitError::PrimaryNorm { norm }) => {
                prop_assert!((norm - (1.0 + s)).abs() < 1e-12, "{} vs {}", norm, 1.0 + s);
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }

    #[test]
    fn a_dual_part_not_orthogonal_is_refused_with_the_inner_product(
        x in pose(),
        c in prop_oneof![2.0 * POSE_TOLERANCE..1.0, -1.0..(-2.0 * POSE_TOLERANCE)],
    ) {
        match UnitDualQuat::try_from_array(&dual_tilted(&x, c)) {
            Err(NotUnitError::DualNotOrthogonal { dot }) => {
                prop_assert!((dot - c).abs() < 1e-12, "{} vs {}", dot, c);
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }

    #[test]
    fn a_pose_with_its_parts_swapped_is_refused(x in pose()) {
        // the dual part first: refused unless it happens to be unit as well (|p| = 2)
        let a = x.to_array();
        let swapped = [a[4], a[5], a[6], a[7], a[0], a[1], a[2], a[3]];
        if (x.translation().norm() / 2.0 - 1.0).abs() > 1e-6 {
            let read = UnitDualQuat::try_from_array(&swapped);
            prop_assert!(matches!(read, Err(NotUnitError::PrimaryNorm { .. })), "{:?}", read);
        }
    }

    #[test]
    fn a_non_finite_coefficient_is_refused_first(
        x in pose(),
        k in 0..8usize,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        s in 0.0..1.0f64,
    ) {
        // even where the rest is not unit either, non-finite is what is reported
        let mut a = primary_scaled(&x, s);
        a[k] = bad;
        prop_assert_eq!(UnitDualQuat::try_from_array(&a), Err(NotUnitError::NotFinite));
        prop_assert_eq!(UnitDualQuat::try_from(a), Err(NotUnitError::NotFinite));
        // the unchecked conversion of a non-unit quantity carries it as it is
        prop_assert!(!DualQuat::from_array(&a).is_finite());
    }

    #[test]
    fn the_tolerance_is_the_boundary(x in pose(), sign in prop_oneof![Just(1.0), Just(-1.0)]) {
        // |P| - 1 and <P, D> a hair (1e-13) inside the tolerance: accepted; a hair outside:
        // refused (the rounding of these constructions is a few 1e-16)
        let inside = sign * POSE_TOLERANCE * (1.0 - 1e-4);
        let outside = sign * POSE_TOLERANCE * (1.0 + 1e-4);
        prop_assert!(UnitDualQuat::try_from_array(&primary_scaled(&x, inside)).is_ok());
        prop_assert!(
            matches!(
                UnitDualQuat::try_from_array(&primary_scaled(&x, outside)),
                Err(NotUnitError::PrimaryNorm { .. })
            ),
            "{}",
            outside
        );
        prop_assert!(UnitDualQuat::try_from_array(&dual_tilted(&x, inside)).is_ok());
        prop_assert!(
            matches!(
                UnitDualQuat::try_from_array(&dual_tilted(&x, outside)),
                Err(NotUnitError::DualNotOrthogonal { .. })
            ),
            "{}",
            outside
        );
    }
}

#[test]
fn zeros_and_the_identity() {
    // an all-zero message (a default, never written) is no pose
    assert_eq!(
        UnitDualQuat::try_from_array(&[0.0; 8]),
        Err(NotUnitError::PrimaryNorm { norm: 0.0 })
    );
    assert_eq!(DualQuat::from_array(&[0.0; 8]), DualQuat::ZERO);
    assert_eq!(
        UnitDualQuat::try_from_array(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Ok(UnitDualQuat::IDENTITY)
    );
    assert_eq!(
        UnitDualQuat::IDENTITY.to_array(),
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(
        DualQuat::EPS.to_array(),
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    );
    // a pose printed with six digits and typed back is off by about 1e-7: no pose off the wire
    let x = UnitDualQuat::from_axis_angle_translation(
        &Unit::new_normalize(Vec3::new(1.0, 2.0, 3.0)),
        0.5,
        &Vec3::new(0.3, 0.1, 0.6),
    );
    let typed = x.to_array().map(|v| (v * 1e6).round() / 1e6);
    assert!(UnitDualQuat::try_from_array(&typed).is_err(), "{typed:?}");
    assert!(UnitDualQuat::try_new(DualQuat::from_array(&typed), 1e-6).is_ok());
    // the errors say which condition failed
    let e = UnitDualQuat::try_from_array(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(e.to_string().contains("norm 2"), "{e}");
    let e = UnitDualQuat::try_from_array(&[1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(e.to_string().contains("not orthogonal"), "{e}");
}
