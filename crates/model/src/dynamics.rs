//! Rigid-body dynamics of a serial chain, `[M(q) + Mm] qdd + C(q, qd) qd + g(q) = tau`
//! (3.52)-(3.53), with spatial vectors in the chain's reference frame.
//!
//! - Inverse dynamics: the recursive Newton-Euler algorithm (gravity as a base acceleration).
//! - `M(q)`: the composite rigid body algorithm. In the reference frame, composite inertias are
//!   plain sums, `I^c_i = I_i + I^c_{i+1}`, and `M_ij = s_j . (I^c_i s_i)` for `j <= i`.
//! - `C(q, qd) v` for any `v`, with `C` the matrix of the Christoffel symbols of the first kind,
//!   `C_kj = sum_i Gamma_ijk qd_i` (the `C` of Pinocchio's `computeCoriolisMatrix`, and the one
//!   for which `dM/dt - 2C` is skew-symmetric, which the adaptive controllers rely on). Writing
//!   `C v = (1/2) [dM(qd) v + dM(v) qd - grad_q(qd^T M v)]` with `M = sum_i J_i^T I_i J_i` and
//!   the reference-frame identities `dJ_i(u)` (columns `U_j x s_j`) and `dI_i(u) = U_i x* I_i -
//!   I_i U_i x`, the gradient cancels the `dJ^T` terms and `C v = sum_i J_i^T f_i` with
//!   `f_i = (1/2) [I_i (W_i + W'_i) + V_i x* (I_i U_i) + U_i x* (I_i V_i)]`, `V_i = J_i qd`,
//!   `U_i = J_i v`, `W_i = dJ_i(qd) v`, `W'_i = dJ_i(v) qd`: one Newton-Euler-like pass, O(n).
//!   `v = qd` gives the Coriolis and centrifugal torque of inverse dynamics.
//! - Forward dynamics: `qdd = (M + Mm)^-1 (tau - C qd - g)` by an in-place Cholesky solve.

use nalgebra::{DMatrix, DVector};

use crate::chain::{ChainData, MotorInertia, SerialChain, SizeError, expand};
use crate::kinematics::frames_at_full_q;
use crate::linalg::{
    NotPositiveDefinite, cholesky_in_place, cholesky_solve_in_place, symmetric_eigen_in_place,
};
use crate::spatial::{Force, Motion, SpatialInertia};

/// Why forward dynamics failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForwardDynamicsError {
    /// An argument has the wrong length.
    Size(SizeError),
    /// `M(q) (+ Mm)` is not numerically positive definite at this `q` (a model with massless
    /// links, or non-finite input).
    NotPositiveDefinite(NotPositiveDefinite),
}

impl From<SizeError> for ForwardDynamicsError {
    fn from(e: SizeError) -> Self {
        ForwardDynamicsError::Size(e)
    }
}

impl core::fmt::Display for ForwardDynamicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ForwardDynamicsError::Size(e) => e.fmt(f),
            ForwardDynamicsError::NotPositiveDefinite(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ForwardDynamicsError {}

/// Each link's spatial inertia in the reference frame, at the data's frames.
fn body_inertias(chain: &SerialChain, data: &mut ChainData) {
    for (i, jt) in chain.joints.iter().enumerate() {
        let r = data.frames[i + 1].rotation().rotation_matrix();
        // K_i's origin is joint i's (the rotation about z does not move it)
        let c = data.origins[i] + r * jt.com;
        let i_c = r * jt.inertia * r.transpose();
        data.inertias[i] = SpatialInertia::from_com(jt.mass, &c, &i_c);
    }
}

/// Sums `s_i . F_i` from the tip, `F_i = f_i + F_{i+1}`, into `data.tau` (free joints only).
fn backward_torques(chain: &SerialChain, data: &mut ChainData) {
    let mut total = Force::ZERO;
    let active = chain.active_joints();
    let mut col = active.len();
    for i in (0..chain.joint_count()).rev() {
        total = total.add(&data.forces[i]);
        if col > 0 && active[col - 1] == i {
            col -= 1;
            data.tau[col] = data.axes[i].dot(&total);
        }
    }
}

/// The recursive Newton-Euler pass at the data's full `q`, `qd` and `aux = qdd`.
fn rnea_full(chain: &SerialChain, data: &mut ChainData, with_gravity: bool) {
    let g = chain.gravity();
    let mut v = Motion::ZERO;
    let mut a = if with_gravity {
        Motion {
            w: dq::Vec3::zeros(),
            v: -g,
        }
    } else {
        Motion::ZERO
    };
    for i in 0..chain.joint_count() {
        let s = data.axes[i];
        v = v.add_scaled(&s, data.qd[i]);
        a = a
            .add(&v.cross(&s).scale(data.qd[i]))
            .add_scaled(&s, data.aux[i]);
        let inertia = &data.inertias[i];
        data.forces[i] = inertia.apply(&a).add(&v.cross_force(&inertia.apply(&v)));
    }
    backward_torques(chain, data);
}

fn prepare(chain: &SerialChain, data: &mut ChainData, q: &[f64]) -> Result<(), SizeError> {
    chain.check_q(data, q)?;
    expand(chain, q, &mut data.q, true);
    frames_at_full_q(chain, data);
    body_inertias(chain, data);
    Ok(())
}

fn add_motor_qdd(chain: &SerialChain, data: &mut ChainData, qdd: &[f64]) {
    for (k, mm) in chain.active_motor_inertia().enumerate() {
        data.tau[k] += mm * qdd[k];
    }
}

/// Inverse dynamics `tau = [M(q) (+ Mm)] qdd + C(q, qd) qd + g(q)` (3.52)/(3.53), by recursive
/// Newton-Euler.
pub fn inverse_dynamics<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    motor: MotorInertia,
) -> Result<&'d DVector<f64>, SizeError> {
    chain.check("qd", qd)?;
    chain.check("qdd", qdd)?;
    prepare(chain, data, q)?;
    expand(chain, qd, &mut data.qd, false);
    expand(chain, qdd, &mut data.aux, false);
    rnea_full(chain, data, true);
    if motor == MotorInertia::Include {
        add_motor_qdd(chain, data, qdd);
    }
    Ok(&data.tau)
}

/// The gravity torque `g(q)`: each link's weight `m_i g` at its centre of mass `c_i` is the
/// force `(-m_i g, -h_i x g)` (`h_i = m_i c_i`) of Newton-Euler at rest, so only the centres
/// of mass are needed, not the rotational inertias.
pub fn gravity<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
) -> Result<&'d DVector<f64>, SizeError> {
    chain.check_q(data, q)?;
    expand(chain, q, &mut data.q, true);
    frames_at_full_q(chain, data);
    let g = chain.gravity();
    for (i, jt) in chain.joints.iter().enumerate() {
        let k = &data.frames[i + 1];
        let h = (data.origins[i] + k.rotation().rotate(&jt.com)) * jt.mass;
        data.forces[i] = Force {
            f: -g * jt.mass,
            n: -h.cross(&g),
        };
    }
    backward_torques(chain, data);
    Ok(&data.tau)
}

/// `C(q, qd) qd + g(q)`, the torque that holds the arm at `qdd = 0`.
pub fn nonlinear_effects<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    qd: &[f64],
) -> Result<&'d DVector<f64>, SizeError> {
    chain.check("qd", qd)?;
    prepare(chain, data, q)?;
    expand(chain, qd, &mut data.qd, false);
    data.aux.iter_mut().for_each(|v| *v = 0.0);
    rnea_full(chain, data, true);
    Ok(&data.tau)
}

/// `C(q, qd) v` for any `v`, `C` from the Christoffel symbols (see the module documentation):
/// `dM/dt - 2C` is skew-symmetric, and `v = qd` gives the Coriolis and centrifugal torque.
pub fn coriolis<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    qd: &[f64],
    v: &[f64],
) -> Result<&'d DVector<f64>, SizeError> {
    chain.check("qd", qd)?;
    chain.check("v", v)?;
    prepare(chain, data, q)?;
    expand(chain, qd, &mut data.qd, false);
    expand(chain, v, &mut data.aux, false);
    let mut vel = Motion::ZERO; // V_i = J_i qd
    let mut u = Motion::ZERO; // J_i v
    let mut w = Motion::ZERO; // dJ_i(qd) v + dJ_i(v) qd
    for i in 0..chain.joint_count() {
        let s = data.axes[i];
        vel = vel.add_scaled(&s, data.qd[i]);
        u = u.add_scaled(&s, data.aux[i]);
        w = w
            .add(&vel.cross(&s).scale(data.aux[i]))
            .add(&u.cross(&s).scale(data.qd[i]));
        let inertia = &data.inertias[i];
        let f = inertia
            .apply(&w)
            .add(&vel.cross_force(&inertia.apply(&u)))
            .add(&u.cross_force(&inertia.apply(&vel)));
        data.forces[i] = f.scale(0.5);
    }
    backward_torques(chain, data);
    Ok(&data.tau)
}

/// The joint-space inertia matrix `M(q)` (or `M(q) + Mm`), dof x dof, by the composite rigid
/// body algorithm.
pub fn mass_matrix<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    motor: MotorInertia,
) -> Result<&'d DMatrix<f64>, SizeError> {
    prepare(chain, data, q)?;
    crba_prepared(chain, data, motor);
    Ok(&data.mass)
}

/// The composite rigid body pass at the data's frames and body inertias (which it turns into
/// composite inertias).
fn crba_prepared(chain: &SerialChain, data: &mut ChainData, motor: MotorInertia) {
    let n = chain.joint_count();
    for i in (0..n.saturating_sub(1)).rev() {
        let next = data.inertias[i + 1];
        data.inertias[i] = data.inertias[i].add(&next);
    }
    let active = chain.active_joints();
    for (ci, &i) in active.iter().enumerate() {
        let f = data.inertias[i].apply(&data.axes[i]);
        for (cj, &j) in active.iter().enumerate().take(ci + 1) {
            let m = data.axes[j].dot(&f);
            data.mass[(ci, cj)] = m;
            data.mass[(cj, ci)] = m;
        }
    }
    if motor == MotorInertia::Include {
        for (k, mm) in chain.active_motor_inertia().enumerate() {
            data.mass[(k, k)] += mm;
        }
    }
}

/// Forward dynamics `qdd = [M(q) (+ Mm)]^-1 (tau - C(q, qd) qd - g(q))`.
pub fn forward_dynamics<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    motor: MotorInertia,
) -> Result<&'d DVector<f64>, ForwardDynamicsError> {
    chain.check("tau", tau)?;
    nonlinear_effects(chain, data, q, qd)?;
    for (k, t) in tau.iter().enumerate() {
        data.out[k] = t - data.tau[k];
    }
    // the frames and body inertias are those of q already
    crba_prepared(chain, data, motor);
    data.scratch.copy_from(&data.mass);
    cholesky_in_place(&mut data.scratch).map_err(ForwardDynamicsError::NotPositiveDefinite)?;
    cholesky_solve_in_place(&data.scratch, &mut data.out);
    Ok(&data.out)
}

/// The singular values of `M(q)` (or `M(q) + Mm`), in descending order: for a symmetric
/// positive definite matrix they are its eigenvalues. Also leaves `M` in the data.
pub fn mass_matrix_singular_values<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    motor: MotorInertia,
) -> Result<&'d DVector<f64>, SizeError> {
    mass_matrix(chain, data, q, motor)?;
    data.scratch.copy_from(&data.mass);
    symmetric_eigen_in_place(&mut data.scratch, &mut data.vectors, &mut data.out);
    Ok(&data.out)
}

/// `cond(M) = sigma_max / sigma_min` (2-norm), of `M(q)` or `M(q) + Mm`.
pub fn mass_matrix_condition_number(
    chain: &SerialChain,
    data: &mut ChainData,
    q: &[f64],
    motor: MotorInertia,
) -> Result<f64, SizeError> {
    let s = mass_matrix_singular_values(chain, data, q, motor)?;
    let n = s.len();
    Ok(s[0] / s[n - 1])
}
