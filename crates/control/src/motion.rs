//! The motion laws (inner loops, sections 4.2-4.3) as written in the cell's configuration
//! (`[servo.inner]`): which law, with its gains.

use serde::{Deserialize, Serialize};

/// Which inner loop, and its gains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "controller", rename_all = "snake_case", deny_unknown_fields)]
pub enum InnerLoop {
    /// The second-order kinematic controller (position mode), (4.36)-(4.37).
    SecondOrderKinematic {
        /// `K_P` (1/s^2), isotropic.
        kp: f64,
        /// `K_D` (1/s), isotropic.
        kd: f64,
        /// `k_dis` of the dissipative term (1/s).
        dissipation: f64,
        /// The joint speed clamp (rad/s).
        speed_limit: f64,
        /// The joint acceleration clamp (rad/s^2): the whole acceleration is scaled down to
        /// it (its direction kept), so a reference that jumps never makes the commanded
        /// velocity jump.
        #[serde(default = "default_acceleration_limit")]
        acceleration_limit: f64,
    },
    /// TPID (4.60), torque mode, with the joint-equivalent gains of 5.4.1.
    Tpid {
        /// `K_Pq`, `K_Dq`, `K_Iq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
    },
    /// TIDFL (4.57)-(4.59), torque mode.
    Tidfl {
        /// `K_Pq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
    },
    /// TAC (4.61) with the ACD adaptation (4.56), torque mode.
    Tac {
        /// `K_Pq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
        /// `alpha` of the sliding vector.
        alpha: f64,
        /// The adaptation rate `L` (one for all joints).
        rate: f64,
        /// The initial estimates.
        initial: Vec<f64>,
    },
}

fn default_acceleration_limit() -> f64 {
    10.0
}

impl InnerLoop {
    /// The thesis's kinematic gains (5.5): `K_P = 25`, `K_D = 10`, `k_dis = 1`, 0.2 rad/s.
    #[must_use]
    pub fn default_kinematic() -> InnerLoop {
        InnerLoop::SecondOrderKinematic {
            kp: 25.0,
            kd: 10.0,
            dissipation: 1.0,
            speed_limit: 0.2,
            acceleration_limit: default_acceleration_limit(),
        }
    }

    /// Whether the loop commands torques.
    #[must_use]
    pub fn is_torque(&self) -> bool {
        !matches!(self, InnerLoop::SecondOrderKinematic { .. })
    }
}
