//! Task-space TIDFL and TPID on the LWR4+ with the motor inertia in the plant (E5's setting:
//! joint-equivalent gains K_Dq = 10, K_Pq = 25, K_Iq = 10 mapped by (5.3), T = 5 ms).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../../model/tests/common/mod.rs"]
mod common;

use core::f64::consts::PI;

use control::admittance::PoseTrajectory;
use control::dynamic::JointGains;
use control::task_space::{TaskGains, TaskLaw, TaskSpaceController};
use model::dynamics::forward_dynamics;
use model::kinematics::forward_kinematics;
use model::{ChainData, MotorInertia, Robot, SerialChain};

fn lwr() -> SerialChain {
    match common::load("lwr4plus.toml").robot {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!(),
    }
}

fn run(law: TaskLaw) -> f64 {
    let chain = lwr();
    let gains = TaskGains {
        joint: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
        integral_limits: [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06],
    };
    let mut c = TaskSpaceController::new(law, gains, &chain).unwrap();
    let q0 = [0.0, 0.5, PI / 2.0, -PI / 2.0, 0.0, 0.0, 0.0];
    let qg = [0.2, 0.7, PI / 2.0 - 0.3, -1.3, 0.2, 0.3, -0.1];
    let mut d = ChainData::new(&chain);
    let goal = PoseTrajectory::at_rest(*forward_kinematics(&chain, &mut d, &qg).unwrap());
    let mut plant = ChainData::new(&chain);
    let (mut q, mut qd) = (q0.to_vec(), vec![0.0; 7]);
    let dt = 0.005;
    for _ in 0..4000 {
        let tau = c.step(&chain, &q, &qd, &goal, dt).unwrap().to_vec();
        let qdd =
            forward_dynamics(&chain, &mut plant, &q, &qd, &tau, MotorInertia::Include).unwrap();
        for i in 0..7 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
    }
    let x = *forward_kinematics(&chain, &mut d, &q).unwrap();
    let e = x.inverse() * goal.x;
    (e.log().vec6() * 2.0).norm()
}

#[test]
fn tpid_reaches_the_pose_and_tidfl_is_worse() {
    let tpid = run(TaskLaw::Tpid);
    let tidfl = run(TaskLaw::Tidfl);
    eprintln!("pose error after 20 s: TPID {tpid:.3e}, TIDFL {tidfl:.3e}");
    assert!(tpid < 1e-3, "TPID: {tpid}");
    assert!(tidfl > tpid, "TIDFL: {tidfl}");
}

#[test]
fn tac_reaches_the_pose_with_ordered_estimates() {
    use control::dynamic::{AdaptiveKind, AdaptiveParams};
    use control::task_space::TaskAdaptive;
    let chain = lwr();
    let gains = TaskGains {
        joint: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
        integral_limits: [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06],
    };
    let adaptive = AdaptiveParams {
        gains: JointGains::uniform(7, 25.0, 10.0, 10.0, 1.0),
        alpha: 0.5,
        rates: vec![0.1; 7],
        initial: vec![0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02],
        kind: AdaptiveKind::Acd {
            return_rate: vec![50.0; 7],
        },
    };
    let mut c = TaskAdaptive::new(gains, adaptive, &chain).unwrap();
    let q0 = [0.0, 0.5, PI / 2.0, -PI / 2.0, 0.0, 0.0, 0.0];
    let qg = [0.2, 0.7, PI / 2.0 - 0.3, -1.3, 0.2, 0.3, -0.1];
    let mut d = ChainData::new(&chain);
    let goal = PoseTrajectory::at_rest(*forward_kinematics(&chain, &mut d, &qg).unwrap());
    let mut plant = ChainData::new(&chain);
    let (mut q, mut qd) = (q0.to_vec(), vec![0.0; 7]);
    let dt = 0.005;
    for _ in 0..4000 {
        let tau = c.step(&chain, &q, &qd, &goal, dt).unwrap().to_vec();
        let qdd =
            forward_dynamics(&chain, &mut plant, &q, &qd, &tau, MotorInertia::Include).unwrap();
        for i in 0..7 {
            qd[i] += dt * qdd[i];
            q[i] += dt * qd[i];
        }
    }
    let x = *forward_kinematics(&chain, &mut d, &q).unwrap();
    let err = ((x.inverse() * goal.x).log().vec6() * 2.0).norm();
    eprintln!(
        "TAC pose error after 20 s: {err:.3e}, estimates {:?}",
        c.adaptive().estimates()
    );
    assert!(err < 1e-3, "TAC: {err}");
    let a = c.adaptive().estimates();
    assert!(a.windows(2).all(|w| w[0] >= w[1] - 2e-3), "ordered: {a:?}");
}
