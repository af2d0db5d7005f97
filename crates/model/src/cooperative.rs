//! The cooperative dual task-space (section 3.6.3) and its wrenches (section 3.6.6).
//!
//! With the right and left end-effector poses `x_r`, `x_l` in a common frame:
//! `x_rel = x_r^* x_l` (3.41), `x_abs = x_r x_rel^{1/2}` (3.42), and their Jacobians over
//! `q_arms = [q_r; q_l]` (3.43). The square root is the geometric power of Definition 3.1,
//! computed through the log: it stays continuous where `x_rel` turns by pi (the tools facing each
//! other, `Re P(x_rel) ~ 0`), where flipping the sign of `x_rel` would jump.

use dq::differential::{g_log_inv, g_log_inv_dot, q8, q8_dot};
use dq::matrices::c8;
use dq::{DualQuat, Mat8, PureDualQuat, UnitDualQuat, Vec6, adjoint};
use nalgebra::{DMatrix, SMatrix};

/// `x_rel = x_r^* x_l` (3.41).
#[must_use]
pub fn relative_pose(x_right: &UnitDualQuat, x_left: &UnitDualQuat) -> UnitDualQuat {
    x_right.inverse() * *x_left
}

/// `x_abs = x_r x_rel^{1/2}` (3.42).
#[must_use]
pub fn absolute_pose(x_right: &UnitDualQuat, x_rel: &UnitDualQuat) -> UnitDualQuat {
    *x_right * x_rel.powf(0.5)
}

/// The 6 x 8 map `L(x)` from `vec8 dx` to the log rate `vec6 dy = G_log^-1(x) vec6(2 dx x^*)`.
fn log_rate_map(x: &UnitDualQuat) -> SMatrix<f64, 6, 8> {
    let h = x.conj().hamilton_minus() * 2.0;
    let mut im = SMatrix::<f64, 6, 8>::zeros();
    for (k, row) in [1usize, 2, 3, 5, 6, 7].into_iter().enumerate() {
        im.set_row(k, &h.row(row));
    }
    g_log_inv(x) * im
}

/// Its time derivative along `(x, dx)` with `dy` the log rate.
fn log_rate_map_dot(x: &UnitDualQuat, x_dot: &DualQuat, y_dot: &Vec6) -> SMatrix<f64, 6, 8> {
    let h = x.conj().hamilton_minus() * 2.0;
    let hd = x_dot.conj().hamilton_minus() * 2.0;
    let mut im = SMatrix::<f64, 6, 8>::zeros();
    let mut im_dot = SMatrix::<f64, 6, 8>::zeros();
    for (k, row) in [1usize, 2, 3, 5, 6, 7].into_iter().enumerate() {
        im.set_row(k, &h.row(row));
        im_dot.set_row(k, &hd.row(row));
    }
    g_log_inv_dot(x, y_dot) * im + g_log_inv(x) * im_dot
}

fn mat8_times(m: &Mat8, j: &DMatrix<f64>, out: &mut DMatrix<f64>, col0: usize) {
    for c in 0..j.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for k in 0..8 {
                s += m[(r, k)] * j[(k, c)];
            }
            out[(r, col0 + c)] = s;
        }
    }
}

fn add_mat8_times(m: &Mat8, j: &DMatrix<f64>, out: &mut DMatrix<f64>, col0: usize) {
    for c in 0..j.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for k in 0..8 {
                s += m[(r, k)] * j[(k, c)];
            }
            out[(r, col0 + c)] += s;
        }
    }
}

/// The relative Jacobian `J_rel = [H-8(x_l) C8 J_r | H+8(x_r^*) J_l]` (3.43) into `out`
/// (8 x (n_r + n_l)).
pub fn relative_jacobian(
    x_right: &UnitDualQuat,
    j_right: &DMatrix<f64>,
    x_left: &UnitDualQuat,
    j_left: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
) {
    let a = x_left.hamilton_minus() * c8();
    let b = x_right.conj().hamilton_plus();
    mat8_times(&a, j_right, out, 0);
    mat8_times(&b, j_left, out, j_right.ncols());
}

/// The time derivative of [`relative_jacobian`] into `out`.
#[allow(clippy::too_many_arguments)]
pub fn relative_jacobian_derivative(
    x_right: &UnitDualQuat,
    dx_right: &DualQuat,
    j_right: &DMatrix<f64>,
    dj_right: &DMatrix<f64>,
    x_left: &UnitDualQuat,
    dx_left: &DualQuat,
    j_left: &DMatrix<f64>,
    dj_left: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
) {
    let nr = j_right.ncols();
    mat8_times(&(dx_left.hamilton_minus() * c8()), j_right, out, 0);
    add_mat8_times(&(x_left.hamilton_minus() * c8()), dj_right, out, 0);
    mat8_times(&dx_right.conj().hamilton_plus(), j_left, out, nr);
    add_mat8_times(&x_right.conj().hamilton_plus(), dj_left, out, nr);
}

/// The absolute Jacobian `d vec8 x_abs / d q_arms` into `out`, from the relative one:
/// `J_abs = H-8(x_rel^{1/2}) [J_r 0] + H+8(x_r) (1/2) Q8(x_rel^{1/2}) L(x_rel) J_rel`, with
/// `L` the map from `vec8 dx_rel` to its log rate.
pub fn absolute_jacobian(
    x_right: &UnitDualQuat,
    j_right: &DMatrix<f64>,
    x_rel: &UnitDualQuat,
    j_rel: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
) {
    let half = x_rel.powf(0.5);
    let k = x_right.hamilton_plus() * q8(&half) * log_rate_map(x_rel) * 0.5;
    let hm = half.hamilton_minus();
    let nr = j_right.ncols();
    for c in 0..j_rel.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for i in 0..8 {
                s += k[(r, i)] * j_rel[(i, c)];
                if c < nr {
                    s += hm[(r, i)] * j_right[(i, c)];
                }
            }
            out[(r, c)] = s;
        }
    }
}

/// The time derivative of [`absolute_jacobian`] into `out`, given the arms' velocities through
/// `dx_right`, `dx_rel` (DQ derivatives) and the Jacobians' derivatives.
#[allow(clippy::too_many_arguments)]
pub fn absolute_jacobian_derivative(
    x_right: &UnitDualQuat,
    dx_right: &DualQuat,
    j_right: &DMatrix<f64>,
    dj_right: &DMatrix<f64>,
    x_rel: &UnitDualQuat,
    dx_rel: &DualQuat,
    j_rel: &DMatrix<f64>,
    dj_rel: &DMatrix<f64>,
    out: &mut DMatrix<f64>,
) {
    let half = x_rel.powf(0.5);
    let l = log_rate_map(x_rel);
    let y_dot_rel = l * dx_rel.vec8();
    let y_dot_half = y_dot_rel * 0.5;
    let dhalf = DualQuat::from_vec8(&(q8(&half) * y_dot_half));
    let l_dot = log_rate_map_dot(x_rel, dx_rel, &y_dot_rel);
    // K = H+8(x_r) Q8(h) L / 2, and its derivative
    let hp = x_right.hamilton_plus();
    let hp_dot = dx_right.hamilton_plus();
    let q = q8(&half);
    let q_dot = q8_dot(&half, &y_dot_half);
    let k = hp * q * l * 0.5;
    let k_dot = (hp_dot * q * l + hp * q_dot * l + hp * q * l_dot) * 0.5;
    let hm = half.hamilton_minus();
    let hm_dot = dhalf.hamilton_minus();
    let nr = j_right.ncols();
    for c in 0..j_rel.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for i in 0..8 {
                s += k_dot[(r, i)] * j_rel[(i, c)] + k[(r, i)] * dj_rel[(i, c)];
                if c < nr {
                    s += hm_dot[(r, i)] * j_right[(i, c)] + hm[(r, i)] * dj_right[(i, c)];
                }
            }
            out[(r, c)] = s;
        }
    }
}

/// The external and internal wrenches of a bimanual task (3.49)-(3.51), observed in and acting
/// at the reference frame `F0` the poses are given in.
///
/// `wrench_right` and `wrench_left` are each end-effector's wrench in its own frame (`varsigma^
/// {eff_i}_{eff_i, eff_i}`, vec6 `[f; m]`). Each is moved to the absolute frame with its lever
/// arm, `psi^abs = Ad(x^abs_eff_i) varsigma` (3.49), then to `F0`,
/// `psi^0 = Ad(x^0_abs) psi^abs` (together `Ad(x^0_eff_i)`); `psi_ext = psi_1 + psi_2` (3.50),
/// `psi_int = (psi_1 - psi_2) / 2` (3.51). Returns `(psi_ext, psi_int)`.
#[must_use]
pub fn external_internal_wrenches(
    x_abs: &UnitDualQuat,
    x_right: &UnitDualQuat,
    x_left: &UnitDualQuat,
    wrench_right: &PureDualQuat,
    wrench_left: &PureDualQuat,
) -> (PureDualQuat, PureDualQuat) {
    let to_ref = |x_eff: &UnitDualQuat, w: &PureDualQuat| {
        let at_abs = adjoint::ad_pose(&(x_abs.inverse() * *x_eff), w);
        adjoint::ad_pose(x_abs, &at_abs)
    };
    let p1 = to_ref(x_right, wrench_right);
    let p2 = to_ref(x_left, wrench_left);
    (p1 + p2, (p1 - p2).scale(0.5))
}
