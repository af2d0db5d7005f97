//! The joint-space dynamic controllers on the LBR4+ with the motor inertia in the plant
//! (`M + Mm`, (3.53)) and only `M` in the controllers' model (3.52), the setting of E3 (5.2.3).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use core::f64::consts::PI;

use control::dynamic::{
    Adaptive, AdaptiveKind, AdaptiveParams, DynamicStepError, Idfl, JointGains, JointReference,
    PidGravity,
};
use model::dynamics::{forward_dynamics, mass_matrix_condition_number};
use model::{ChainData, MotorInertia, Robot, SerialChain};

fn lbr() -> SerialChain {
    match common::load("lbr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

const Q0: [f64; 7] = [0.0, PI / 6.0, 0.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];
const QD: [f64; 7] = [0.0, PI / 2.0, -PI / 2.0, -5.0 * PI / 9.0, 0.0, 0.0, 0.0];
const A0: [f64; 7] = [0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02];

/// Runs `steps` of the plant (5.1) under `control`; returns the final error per joint and
/// calls `inspect` after every step.
fn simulate(
    chain: &SerialChain,
    dt: f64,
    steps: usize,
    mut control: impl FnMut(&[f64], &[f64], &JointReference) -> Vec<f64>,
    mut inspect: impl FnMut(usize, &[f64]),
) -> Vec<f64> {
    let mut plant = ChainData::new(chain);
    let (mut q, mut qd) = (Q0.to_vec(), vec![0.0; 7]);
    let zeros = [0.0; 7];
    let reference = JointReference {
        q: &QD,
        qd: &zeros,
        qdd: &zeros,
    };
    for k in 0..steps {
        let tau = control(&q, &qd, &reference);
        let qdd =
            forward_dynamics(chain, &mut plant, &q, &qd, &tau, MotorInertia::Include).unwrap();
        for i in 0..7 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
        inspect(k, &q);
    }
    q.iter().zip(&QD).map(|(a, b)| (a - b).abs()).collect()
}

fn gains() -> JointGains {
    JointGains::uniform(7, 9.0, 6.0, 0.0, 1.0)
}

#[test]
fn idfl_keeps_a_wrist_error_that_pid_and_the_adaptive_laws_remove() {
    let chain = lbr();
    let dt = 0.005;
    let steps = 10_000; // 50 s, E3's horizon
    let mut idfl = Idfl::new(gains(), &chain).unwrap();
    let e_idfl = simulate(
        &chain,
        dt,
        steps,
        |q, qd, r| idfl.step(&chain, q, qd, r, dt).unwrap().to_vec(),
        |_, _| {},
    );
    let mut pid = PidGravity::new(gains(), &chain).unwrap();
    let e_pid = simulate(
        &chain,
        dt,
        steps,
        |q, qd, r| pid.step(&chain, q, qd, r, dt).unwrap().to_vec(),
        |_, _| {},
    );
    let mut acm = Adaptive::new(
        AdaptiveParams {
            gains: gains(),
            alpha: 1.5,
            rates: vec![0.15; 7],
            initial: A0.to_vec(),
            kind: AdaptiveKind::Acm { beta: 0.015 },
        },
        &chain,
    )
    .unwrap();
    let e_acm = simulate(
        &chain,
        dt,
        steps,
        |q, qd, r| acm.step(&chain, q, qd, r, dt).unwrap().to_vec(),
        |_, _| {},
    );
    let wrist = |e: &[f64]| e[4..].iter().copied().fold(0.0, f64::max);
    let all = |e: &[f64]| e.iter().copied().fold(0.0, f64::max);
    eprintln!("final |q - q_d|: IDFL {e_idfl:?}\n PID {e_pid:?}\n ACM {e_acm:?}");
    assert!(all(&e_pid) < 1e-3, "PID converges: {e_pid:?}");
    assert!(all(&e_acm) < 1e-3, "ACM converges: {e_acm:?}");
    assert!(
        wrist(&e_idfl) > 10.0 * wrist(&e_pid).max(1e-6),
        "IDFL keeps a wrist error: {e_idfl:?}"
    );
}

#[test]
fn acm_keeps_every_estimate_above_beta_and_ac_does_not_have_to() {
    let chain = lbr();
    let dt = 0.005;
    let beta = 0.015;
    let run = |kind: AdaptiveKind| {
        let mut c = Adaptive::new(
            AdaptiveParams {
                gains: gains(),
                alpha: 1.5,
                rates: vec![0.15; 7],
                initial: A0.to_vec(),
                kind,
            },
            &chain,
        )
        .unwrap();
        let mut lowest = f64::INFINITY;
        let mut plant = ChainData::new(&chain);
        let (mut q, mut qd) = (Q0.to_vec(), vec![0.0; 7]);
        let zeros = [0.0; 7];
        let reference = JointReference {
            q: &QD,
            qd: &zeros,
            qdd: &zeros,
        };
        for _ in 0..4000 {
            let tau = c.step(&chain, &q, &qd, &reference, dt).unwrap().to_vec();
            lowest = c.estimates().iter().copied().fold(lowest, f64::min);
            let qdd =
                forward_dynamics(&chain, &mut plant, &q, &qd, &tau, MotorInertia::Include).unwrap();
            for i in 0..7 {
                qd[i] += dt * qdd[i];
                q[i] += dt * qd[i];
            }
        }
        lowest
    };
    let acm = run(AdaptiveKind::Acm { beta });
    let ac = run(AdaptiveKind::Ac);
    eprintln!("lowest estimate: ACM {acm:.4}, AC {ac:.4}");
    assert!(acm >= beta - 1e-15, "ACM went below beta: {acm}");
    // E2 (5.2.1): the nominal adaptation lets estimates go negative, the projected one cannot
    assert!(ac < 0.0, "AC's estimates stayed positive here: {ac}");
}

#[test]
fn acd_improves_the_conditioning_at_every_step() {
    let chain = lbr();
    let dt = 0.005;
    let mut c = Adaptive::new(
        AdaptiveParams {
            gains: gains(),
            alpha: 0.5,
            rates: vec![0.1; 7],
            initial: A0.to_vec(),
            kind: AdaptiveKind::Acd {
                return_rate: vec![50.0; 7],
            },
        },
        &chain,
    )
    .unwrap();
    let mut plant = ChainData::new(&chain);
    let mut model = ChainData::new(&chain);
    let (mut q, mut qd) = (Q0.to_vec(), vec![0.0; 7]);
    let zeros = [0.0; 7];
    let reference = JointReference {
        q: &QD,
        qd: &zeros,
        qdd: &zeros,
    };
    let mut inside_since = None;
    for k in 0..6000 {
        let tau = c.step(&chain, &q, &qd, &reference, dt).unwrap().to_vec();
        // cond(M + D) < cond(M), D = U diag(a) U^T (Theorem 4.3)
        let m = model::dynamics::mass_matrix(&chain, &mut model, &q, MotorInertia::Exclude)
            .unwrap()
            .clone();
        let cond_m =
            mass_matrix_condition_number(&chain, &mut model, &q, MotorInertia::Exclude).unwrap();
        let md = &m + c.added_matrix();
        let ev = md.symmetric_eigenvalues();
        let cond_md = ev.max() / ev.min();
        assert!(
            cond_md < cond_m,
            "step {k}: cond(M + D) = {cond_md} >= cond(M) = {cond_m}"
        );
        // once inside the region, the estimates stay ordered and (up to one step's motion of the
        // moving bounds) inside
        // each estimate in its band [eta_min_i, eta_max_i] of (4.56), within one step of the
        // nominal law (dt |nu|) and of the bounds' own motion
        let (bmin, bmax) = c.bounds();
        let a = c.estimates();
        let delta = (bmax - bmin) / 7.0;
        let tol = 2e-3;
        let ordered = a.windows(2).all(|w| w[0] >= w[1] - tol);
        let inside = a.iter().enumerate().all(|(i, x)| {
            *x >= bmax - (i + 1) as f64 * delta - tol && *x <= bmax - i as f64 * delta + tol
        });
        if inside_since.is_none() && ordered && inside {
            inside_since = Some(k);
        }
        if inside_since.is_some() {
            assert!(
                ordered && inside,
                "step {k}: left the region: {a:?} in [{bmin}, {bmax}]"
            );
        }
        let qdd =
            forward_dynamics(&chain, &mut plant, &q, &qd, &tau, MotorInertia::Include).unwrap();
        for i in 0..7 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
    }
    assert!(
        inside_since.is_some_and(|k| k < 2000),
        "entered the region at {inside_since:?}"
    );
}

type StepResult = Result<Vec<f64>, DynamicStepError>;

/// Steps a controller made for the LBR4+ once with a 6-dof chain, which must be refused naming
/// the chain, then checks the next steps equal those of a fresh controller, exactly.
fn refused_without_trace<C>(
    name: &str,
    make: impl Fn() -> C,
    step: impl Fn(&mut C, &SerialChain, &[f64], &[f64], &JointReference) -> StepResult,
) {
    let chain = lbr();
    let locked = chain.with_locked(&[(6, 0.0)]).unwrap();
    let (q6, z6, z7, qd) = ([0.1; 6], [0.0; 6], [0.0; 7], [0.01; 7]);
    let wrong = JointReference {
        q: &q6,
        qd: &z6,
        qdd: &z6,
    };
    let reference = JointReference {
        q: &QD,
        qd: &z7,
        qdd: &z7,
    };
    let (mut refused, mut fresh) = (make(), make());
    match step(&mut refused, &locked, &q6, &z6, &wrong) {
        Err(DynamicStepError::Size(s)) => {
            assert_eq!(
                (s.argument, s.expected, s.got),
                ("chain dof", 7, 6),
                "{name}"
            );
        }
        other => panic!("{name}: {other:?}"),
    }
    for _ in 0..3 {
        let a = step(&mut refused, &chain, &Q0, &qd, &reference).unwrap();
        let b = step(&mut fresh, &chain, &Q0, &qd, &reference).unwrap();
        assert_eq!(a, b, "{name}");
    }
}

#[test]
fn a_step_with_a_chain_of_another_size_is_refused_and_leaves_no_trace() {
    let chain = lbr();
    let dt = 0.005;
    let g = JointGains::uniform(7, 9.0, 6.0, 2.0, 1.0); // an integral term that would show
    refused_without_trace(
        "IDFL",
        || Idfl::new(g.clone(), &chain).unwrap(),
        |c, ch, q, qd, r| c.step(ch, q, qd, r, dt).map(<[f64]>::to_vec),
    );
    refused_without_trace(
        "PID",
        || PidGravity::new(g.clone(), &chain).unwrap(),
        |c, ch, q, qd, r| c.step(ch, q, qd, r, dt).map(<[f64]>::to_vec),
    );
    let params = AdaptiveParams {
        gains: g.clone(),
        alpha: 1.5,
        rates: vec![0.15; 7],
        initial: A0.to_vec(),
        kind: AdaptiveKind::Acm { beta: 0.015 },
    };
    refused_without_trace(
        "ACM",
        || Adaptive::new(params.clone(), &chain).unwrap(),
        |c, ch, q, qd, r| c.step(ch, q, qd, r, dt).map(<[f64]>::to_vec),
    );
}
