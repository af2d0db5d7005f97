//! The admittance core's energy account (Theorem 4.1): under any wrench the law generates no
//! energy (`dE <= supplied work`); a gain change that stiffens a deflected spring generates
//! exactly the potential it adds, and is what the passivity monitor sees; a refused gain set
//! changes nothing.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::admittance::{AdmittanceCore, AdmittanceCycle, AdmittanceLaw};
use wrench::{RawSample, WrenchConfig, WrenchParams, WrenchPipeline};

mod common;
use common::{Q0, lwr};

fn aclog(k_p: f64) -> AdmittanceLaw {
    AdmittanceLaw::Aclog {
        inertia: [1.5; 6],
        damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
        stiffness_rotation: [10.0; 3],
        stiffness_translation: [k_p; 3],
    }
}

fn core(law: &AdmittanceLaw) -> AdmittanceCore {
    let cfg = WrenchConfig::new(500.0);
    let pipeline = WrenchPipeline::new(WrenchParams::try_new(&cfg).unwrap());
    AdmittanceCore::new(&lwr(), law, pipeline, 0.05).unwrap()
}

/// Runs `steps` cycles of 2 ms with the sensor reading `wrench` (sensor frame `[f; m]`).
fn run(
    c: &mut AdmittanceCore,
    seq: &mut u64,
    wrench: [f64; 6],
    steps: usize,
) -> cell::admittance::AdmittanceOutput {
    let mut out = None;
    for _ in 0..steps {
        *seq += 1;
        let s = [RawSample {
            sequence: *seq,
            wrench,
        }];
        out = Some(
            c.step(
                &AdmittanceCycle {
                    q: &Q0,
                    samples: &s,
                },
                2e-3,
            )
            .unwrap(),
        );
    }
    out.unwrap()
}

#[test]
fn under_pushes_and_twists_the_law_generates_no_energy() {
    for law in [
        aclog(200.0),
        AdmittanceLaw::AclogOnly {
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness: [10.0, 10.0, 10.0, 200.0, 200.0, 200.0],
        },
    ] {
        let mut c = core(&law);
        let mut seq = 0;
        let mut worst: f64 = 0.0;
        let mut supplied: f64 = 0.0;
        for w in [
            [10.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, -8.0, 5.0, 0.5, 0.0, -0.3],
            [0.0; 6],
            [-20.0, 3.0, 0.0, 0.0, 1.0, 0.0],
            [0.0; 6],
        ] {
            let out = run(&mut c, &mut seq, w, 500);
            worst = worst.max(out.generated);
            supplied = supplied.max(out.port_work.abs());
        }
        let out = run(&mut c, &mut seq, [0.0; 6], 1);
        eprintln!("{law:?}: generated at most {worst:.3e} J, |port work| up to {supplied:.3} J");
        // pushes put in about a joule; the law only stores and dissipates it
        assert!(supplied > 0.1, "the pushes did work: {supplied}");
        assert!(worst < 1e-3 * supplied, "the law generated {worst} J");
        // what went in and was not stored was dissipated
        assert!(out.energy <= out.port_work + 1e-3 * supplied);
    }
}

#[test]
fn a_stiffer_spring_while_deflected_generates_the_potential_it_adds() {
    let mut c = core(&aclog(200.0));
    let mut seq = 0;
    // deflected by 10 N / 200 N/m = 5 cm, at rest
    let before = run(&mut c, &mut seq, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0], 3000);
    let u = 0.5 * 200.0 * 0.05f64.powi(2);
    assert!(
        (before.energy - u).abs() < 0.02 * u,
        "E = {} J, U = {u} J",
        before.energy
    );
    c.set_gains(&aclog(2000.0)).unwrap();
    let after = run(&mut c, &mut seq, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1);
    // the same displacement in a spring ten times as stiff: nine times U more, generated
    let jump = after.generated - before.generated;
    // (of the energy stored just before: at rest it is all potential)
    assert!(
        (jump - 9.0 * before.energy).abs() < 0.01 * 9.0 * before.energy,
        "generated {jump} J, expected {} J",
        9.0 * before.energy
    );
    // x_c did not jump at the swap (it only starts moving back)
    let dx = (after.reference.x.translation() - before.reference.x.translation()).norm();
    assert!(dx < 1e-3, "x_c moved {dx} m in one cycle");
    // softening gives the energy back: generated falls
    let soft = {
        c.set_gains(&aclog(200.0)).unwrap();
        run(&mut c, &mut seq, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1)
    };
    assert!(soft.generated < after.generated);
}

#[test]
fn a_refused_gain_set_leaves_the_running_one() {
    let mut a = core(&aclog(200.0));
    let mut b = core(&aclog(200.0));
    let (mut sa, mut sb) = (0, 0);
    run(&mut a, &mut sa, [5.0, 0.0, 0.0, 0.0, 0.0, 0.0], 100);
    run(&mut b, &mut sb, [5.0, 0.0, 0.0, 0.0, 0.0, 0.0], 100);
    let bad = AdmittanceLaw::Aclog {
        inertia: [1.5; 6],
        damping: [-10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
        stiffness_rotation: [10.0; 3],
        stiffness_translation: [200.0; 3],
    };
    let e = a.set_gains(&bad).unwrap_err();
    assert!(e.to_string().contains("damping"), "{e}");
    let other = AdmittanceLaw::AclogOnly {
        inertia: [1.5; 6],
        damping: [10.0; 6],
        stiffness: [10.0; 6],
    };
    let e = a.set_gains(&other).unwrap_err();
    assert!(e.to_string().contains("running law"), "{e}");
    // a and b run on identically: the refused sets changed nothing
    let oa = run(&mut a, &mut sa, [5.0, 0.0, 0.0, 0.0, 0.0, 0.0], 100);
    let ob = run(&mut b, &mut sb, [5.0, 0.0, 0.0, 0.0, 0.0, 0.0], 100);
    assert_eq!(
        oa.reference.x.dual_quat().vec8(),
        ob.reference.x.dual_quat().vec8()
    );
    assert_eq!(oa.generated, ob.generated);
}
