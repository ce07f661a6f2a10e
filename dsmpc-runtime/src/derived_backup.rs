//! A brake for a model that declares no backup, derived from its dynamics
//! where they allow one (`docs/method.md#derived-backup`): every plan then
//! ends at rest, and the agent keeps plans of record and commitments like
//! one whose model declares its brake.
//!
//! Where the inputs move the position within one or two steps (they set a
//! velocity, or an acceleration or a speed through a state), the brake is
//! the input in the box that moves the position least over the step it
//! first acts on: with r the position's relative degree to the inputs and
//! x_k the rollout of a constant input u from x,
//!
//! ```text
//! pi(x) = argmin over lo <= u <= hi of ||P (x_r - x_(r-1))||^2 + eps ||u||^2,
//! ```
//!
//! P the position rows. For velocity inputs that is standing still; for
//! accelerations (a double integrator, a unicycle's speed) the hardest
//! braking the box allows, exactly to rest where it suffices: the declared
//! brakes of the built-in models. eps (1e-8 of the curvature) only picks
//! zero for inputs the position does not see (a steering angle at rest).
//! It is solved by Gauss-Newton on the free inputs of the box (exact in one
//! step for linear models), du/dx by central differences of the solution.
//! A position of relative degree three or more (a jerk input) has no such
//! brake: one step of braking overshoots it.

use crate::declarations::VehicleModel;

/// The largest model a brake is derived for (its work lives on the stack,
/// so that a step stays allocation-free).
const MAX_STATES: usize = 16;
const MAX_INPUTS: usize = 8;
const MAX_POSITION: usize = 3;
/// Gauss-Newton iterations at most (a linear model needs one per change
/// of the active bounds).
const ITERATIONS: usize = 20;

/// The position's relative degree to the inputs when a brake can be
/// derived (1 or 2, the same for every position coordinate), by the
/// Jacobians' sparsity: degree 1 where an input enters a position row,
/// 2 where a position row depends on states that inputs enter.
pub fn position_degree(model: &dyn VehicleModel) -> Option<usize> {
    let (nx, nu, position) = (model.nx(), model.nu(), model.position());
    if nx > MAX_STATES || nu > MAX_INPUTS || position.is_empty() || position.len() > MAX_POSITION {
        return None;
    }
    let (dfdx, dfdu) = model.jacobian_pattern();
    let driven = |row: usize| (0..nu).any(|c| dfdu[c * nx + row]);
    let degree = |row: usize| match driven(row) {
        true => Some(1),
        false => (0..nx)
            .any(|s| s != row && dfdx[s * nx + row] && driven(s))
            .then_some(2),
    };
    let first = degree(position[0])?;
    position.iter().all(|&p| degree(p) == Some(first)).then_some(first)
}

/// The position's movement over the r-th step of constant `u` from `x`,
/// with its Jacobian in u.
struct Movement {
    /// P (x_r - x_(r-1)).
    residual: [f64; MAX_POSITION],
    /// Its Jacobian in u (npos x nu, column-major).
    du: [f64; MAX_POSITION * MAX_INPUTS],
}

fn movement(model: &dyn VehicleModel, degree: usize, x: &[f64], u: &[f64], p: &[f64]) -> Movement {
    let (nx, nu, position) = (model.nx(), model.nu(), model.position());
    let mut first = (
        [0.0; MAX_STATES],
        [0.0; MAX_STATES * MAX_STATES],
        [0.0; MAX_STATES * MAX_INPUTS],
    );
    model.linearize(
        x,
        u,
        p,
        &mut first.0[..nx],
        &mut first.1[..nx * nx],
        &mut first.2[..nx * nu],
    );
    let mut m = Movement {
        residual: [0.0; MAX_POSITION],
        du: [0.0; MAX_POSITION * MAX_INPUTS],
    };
    let npos = position.len();
    if degree == 1 {
        // x_1 - x_0: d/du = B.
        for (k, &row) in position.iter().enumerate() {
            m.residual[k] = first.0[row] - x[row];
            for c in 0..nu {
                m.du[c * npos + k] = first.2[c * nx + row];
            }
        }
        return m;
    }
    // x_2 - x_1 with x_2 = f(x_1, u): d/du = (A_1 - I) B_0 + B_1.
    let mut second = (
        [0.0; MAX_STATES],
        [0.0; MAX_STATES * MAX_STATES],
        [0.0; MAX_STATES * MAX_INPUTS],
    );
    let x1 = first.0;
    model.linearize(
        &x1[..nx],
        u,
        p,
        &mut second.0[..nx],
        &mut second.1[..nx * nx],
        &mut second.2[..nx * nu],
    );
    for (k, &row) in position.iter().enumerate() {
        m.residual[k] = second.0[row] - x1[row];
        let a1 = |s: usize| second.1[s * nx + row] - if s == row { 1.0 } else { 0.0 };
        for c in 0..nu {
            m.du[c * npos + k] = (0..nx).map(|s| a1(s) * first.2[c * nx + s]).sum::<f64>() + second.2[c * nx + row];
        }
    }
    m
}

/// The derived brake pi(x) into `u` and du/dx (nu x nx, column-major) into
/// `dudx`, for a model whose [`position_degree`] is `degree`. du/dx is
/// taken by central differences of pi: where the box holds an input and
/// the position still moves, the minimiser depends on the movement's
/// curvature, which the Gauss-Newton model of it leaves out.
#[allow(clippy::too_many_arguments)]
pub fn brake(
    model: &dyn VehicleModel,
    degree: usize,
    x: &[f64],
    p: &[f64],
    lo: &[f64],
    hi: &[f64],
    u: &mut [f64],
    dudx: &mut [f64],
) {
    let (nx, nu) = (model.nx(), model.nu());
    minimiser(model, degree, x, p, lo, hi, u);
    let mut shifted = [0.0; MAX_STATES];
    shifted[..nx].copy_from_slice(x);
    let (mut up, mut down) = ([0.0; MAX_INPUTS], [0.0; MAX_INPUTS]);
    for j in 0..nx {
        let h = 1e-6 * (1.0 + x[j].abs());
        shifted[j] = x[j] + h;
        minimiser(model, degree, &shifted[..nx], p, lo, hi, &mut up[..nu]);
        shifted[j] = x[j] - h;
        minimiser(model, degree, &shifted[..nx], p, lo, hi, &mut down[..nu]);
        shifted[j] = x[j];
        for c in 0..nu {
            dudx[j * nu + c] = (up[c] - down[c]) / (2.0 * h);
        }
    }
}

/// pi(x) into `u`: Gauss-Newton on the inputs free to move, from the box's
/// point nearest zero.
fn minimiser(model: &dyn VehicleModel, degree: usize, x: &[f64], p: &[f64], lo: &[f64], hi: &[f64], u: &mut [f64]) {
    let (nu, npos) = (model.nu(), model.position().len());
    for c in 0..nu {
        u[c] = 0.0_f64.clamp(lo[c], hi[c]);
    }
    let mut free = [false; MAX_INPUTS];
    let mut work = [0.0; MAX_INPUTS * MAX_INPUTS];
    for _ in 0..ITERATIONS {
        let m = movement(model, degree, x, u, p);
        // H = J'J + eps I, g = J'r + eps u, on the inputs free to move.
        let jtj = |a: usize, b: usize| (0..npos).map(|k| m.du[a * npos + k] * m.du[b * npos + k]).sum::<f64>();
        let curvature = (0..nu).map(|c| jtj(c, c)).sum::<f64>() / nu as f64;
        let eps = 1e-8 * curvature.max(1e-12);
        let mut gradient = [0.0; MAX_INPUTS];
        for c in 0..nu {
            gradient[c] = (0..npos).map(|k| m.du[c * npos + k] * m.residual[k]).sum::<f64>() + eps * u[c];
            free[c] = !(u[c] <= lo[c] && gradient[c] > 0.0) && !(u[c] >= hi[c] && gradient[c] < 0.0);
        }
        let hessian = |a: usize, b: usize| jtj(a, b) + if a == b { eps } else { 0.0 };
        let mut step = [0.0; MAX_INPUTS];
        if !solve_free(nu, &free, hessian, &mut work, &gradient, &mut step) {
            return;
        }
        let mut moved = 0.0_f64;
        for c in (0..nu).filter(|&c| free[c]) {
            let next = (u[c] - step[c]).clamp(lo[c], hi[c]);
            moved = moved.max((next - u[c]).abs());
            u[c] = next;
        }
        if moved <= 1e-14 * (1.0 + u.iter().fold(0.0_f64, |a, v| a.max(v.abs()))) {
            return;
        }
    }
}

/// Solves H_ff s_f = g_f for the entries marked free (Cholesky of the free
/// block of H, given entry by entry); false where that block is not
/// positive definite or no entry is free.
fn solve_free(
    n: usize,
    free: &[bool],
    h: impl Fn(usize, usize) -> f64,
    work: &mut [f64; MAX_INPUTS * MAX_INPUTS],
    g: &[f64],
    out: &mut [f64],
) -> bool {
    let mut index = [0usize; MAX_INPUTS];
    let mut f = 0;
    for c in (0..n).filter(|&c| free[c]) {
        index[f] = c;
        f += 1;
    }
    if f == 0 {
        return false;
    }
    // Lower-triangular L with H_ff = L L', row-major in `work`.
    for i in 0..f {
        for j in 0..=i {
            let mut s = h(index[i], index[j]);
            for k in 0..j {
                s -= work[i * f + k] * work[j * f + k];
            }
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                work[i * f + i] = s.sqrt();
            } else {
                work[i * f + j] = s / work[j * f + j];
            }
        }
    }
    let mut y = [0.0; MAX_INPUTS];
    for i in 0..f {
        let s = g[index[i]] - (0..i).map(|k| work[i * f + k] * y[k]).sum::<f64>();
        y[i] = s / work[i * f + i];
    }
    for i in (0..f).rev() {
        let s = y[i] - (i + 1..f).map(|k| work[k * f + i] * out[index[k]]).sum::<f64>();
        out[index[i]] = s / work[i * f + i];
    }
    true
}
