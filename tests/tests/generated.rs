//! The generated code of every built-in model, barrier and Lyapunov function,
//! checked numerically: Jacobians and gradients against central differences,
//! psi chains against the recursion of `docs/method.md#psi-chain` through the generated f.

use approx::assert_relative_eq;
use dsmpc::models::{barriers, BUILT_IN};
use dsmpc::{SafetyBarrier, Structure, VehicleModel};

/// Deterministic points in [-1, 1] (xorshift), so failures reproduce.
struct Points(u64);

impl Points {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.next()).collect()
    }
}

fn model_params(m: &dyn VehicleModel) -> Vec<f64> {
    m.param_names()
        .iter()
        .map(|&n| if n == "a" { -3.0 } else { 0.1 })
        .collect()
}

const H: f64 = 1e-6;

/// Central difference of `f` along coordinate `i` of `at`.
fn central(f: &dyn Fn(&[f64]) -> f64, at: &[f64], i: usize) -> f64 {
    let (mut lo, mut hi) = (at.to_vec(), at.to_vec());
    lo[i] -= H;
    hi[i] += H;
    (f(&hi) - f(&lo)) / (2.0 * H)
}

#[test]
fn relative_degrees_of_every_model_and_barrier() {
    let expected = [
        ("paper_vehicle", 2),
        ("double_integrator", 2),
        ("unicycle", 2),
        ("bicycle", 2),
        ("point_mass_3d", 3),
        ("single_integrator", 1),
    ];
    for (model, m) in expected {
        let found = BUILT_IN.iter().find(|v| v.model.name() == model).unwrap().barriers;
        assert_eq!(found.len(), 3, "{model}");
        for b in found {
            assert_eq!(b.relative_degree(), m, "{model}/{}", b.name());
            assert_eq!(b.model_name(), model);
        }
    }
    // Also as compile-time constants.
    const _: () = assert!(barriers::point_mass_3d::circle::Barrier::RELATIVE_DEGREE == 3);
    const _: () = assert!(barriers::single_integrator::wall::Barrier::RELATIVE_DEGREE == 1);
}

#[test]
fn structure_classes() {
    use dsmpc::models::*;
    assert_eq!(paper_vehicle::Model::DYNAMICS_STRUCTURE, Structure::General);
    assert_eq!(double_integrator::Model::DYNAMICS_STRUCTURE, Structure::Affine);
    assert_eq!(point_mass_3d::Model::DYNAMICS_STRUCTURE, Structure::Affine);
    assert_eq!(unicycle::Model::DYNAMICS_STRUCTURE, Structure::General);
    assert_eq!(bicycle::Model::DYNAMICS_STRUCTURE, Structure::General);
    assert_eq!(
        barriers::paper_vehicle::circle::Barrier::H_STRUCTURE,
        Structure::ConvexQuadratic
    );
    assert_eq!(
        barriers::double_integrator::wall::Barrier::PSI_STRUCTURE,
        Structure::Affine
    );
    assert_eq!(
        barriers::double_integrator::circle::Barrier::PSI_STRUCTURE,
        Structure::General
    );
    assert!(!barriers::paper_vehicle::circle::Barrier::PSI_STRUCTURE.le(&Structure::Affine));
}

#[test]
fn model_jacobians_match_central_differences() {
    let mut pts = Points(0x9e3779b97f4a7c15);
    for m in BUILT_IN.iter().map(|v| v.model) {
        let (nx, nu) = (m.nx(), m.nu());
        let p = model_params(m);
        for _ in 0..20 {
            let (x, u) = (pts.vec(nx), pts.vec(nu));
            let (mut fx, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
            m.linearize(&x, &u, &p, &mut fx, &mut a, &mut b);
            let mut stepped = vec![0.0; nx];
            m.step(&x, &u, &p, &mut stepped);
            assert_eq!(fx, stepped, "{}: f from linearize and step differ", m.name());
            for i in 0..nx {
                let fi_x = |xx: &[f64]| {
                    let mut o = vec![0.0; nx];
                    m.step(xx, &u, &p, &mut o);
                    o[i]
                };
                let fi_u = |uu: &[f64]| {
                    let mut o = vec![0.0; nx];
                    m.step(&x, uu, &p, &mut o);
                    o[i]
                };
                for j in 0..nx {
                    assert_relative_eq!(a[j * nx + i], central(&fi_x, &x, j), epsilon = 1e-7);
                }
                for j in 0..nu {
                    assert_relative_eq!(b[j * nx + i], central(&fi_u, &u, j), epsilon = 1e-7);
                }
            }
        }
    }
}

/// The backup of model `m` at x for the box [-1, 1] per input: (u, du/dx).
fn backup_at(m: &dyn VehicleModel, x: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = (vec![-1.0; m.nu()], vec![1.0; m.nu()]);
    let (mut u, mut dudx) = (vec![0.0; m.nu()], vec![0.0; m.nu() * m.nx()]);
    assert!(
        m.backup(x, p, &lo, &hi, &mut u, &mut dudx),
        "{} declares a backup",
        m.name()
    );
    (u, dudx)
}

#[test]
fn backup_jacobians_match_central_differences() {
    let mut pts = Points(0x2545f4914f6cdd1d);
    for m in BUILT_IN.iter().map(|v| v.model) {
        let (nx, nu) = (m.nx(), m.nu());
        let p = model_params(m);
        for _ in 0..40 {
            // Within the linear zone of the saturation and beyond it.
            let x: Vec<f64> = pts.vec(nx).iter().map(|v| 0.2 * v).collect();
            let (u, dudx) = backup_at(m, &x, &p);
            for (i, ui) in u.iter().enumerate() {
                assert!(
                    (-1.0..=1.0).contains(ui),
                    "{}: backup input {i} = {ui} leaves the box",
                    m.name()
                );
                let ui_x = |xx: &[f64]| backup_at(m, xx, &p).0[i];
                for j in 0..nx {
                    assert_relative_eq!(dudx[j * nu + i], central(&ui_x, &x, j), epsilon = 1e-6);
                }
            }
        }
    }
}

/// The backup of every built-in model brings it to a fixed point of the
/// closed loop (at rest) from speeds up to 2 per axis, within the box.
#[test]
fn every_backup_comes_to_rest() {
    let mut pts = Points(0x5851f42d4c957f2d);
    for m in BUILT_IN.iter().map(|v| v.model) {
        let nx = m.nx();
        let p = model_params(m);
        for _ in 0..20 {
            let mut x: Vec<f64> = pts.vec(nx).iter().map(|v| 2.0 * v).collect();
            let mut next = vec![0.0; nx];
            let settled = (0..400).any(|_| {
                let (u, _) = backup_at(m, &x, &p);
                m.step(&x, &u, &p, &mut next);
                let moved = x.iter().zip(&next).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                std::mem::swap(&mut x, &mut next);
                moved < 1e-9
            });
            assert!(settled, "{}: the backup does not come to rest", m.name());
        }
    }
}

/// psi_l through the generated f, straight from the recursion (`docs/method.md#psi-chain`).
#[allow(clippy::too_many_arguments)]
fn psi_by_recursion(
    m: &dyn VehicleModel,
    b: &dyn SafetyBarrier,
    x: &[f64],
    u: &[f64],
    mp: &[f64],
    p: &[f64],
    phi: &[f64],
    l: usize,
) -> f64 {
    let h = |x: &[f64]| b.h_gradient(x, p, &mut vec![0.0; x.len()]);
    if l == 0 {
        return h(x);
    }
    let next_input = if l == b.relative_degree() {
        u.to_vec()
    } else {
        vec![0.0; u.len()]
    };
    let mut next = vec![0.0; x.len()];
    m.step(x, &next_input, mp, &mut next);
    let prev_next = psi_by_recursion(m, b, &next, u, mp, p, phi, l - 1);
    let prev = psi_by_recursion(m, b, x, u, mp, p, phi, l - 1);
    prev_next - (1.0 - phi[l - 1]) * prev
}

#[test]
fn psi_chains_and_gradients_of_every_barrier() {
    let mut pts = Points(0x2545f4914f6cdd1d);
    for v in BUILT_IN {
        let m = v.model;
        let (nx, nu) = (m.nx(), m.nu());
        let mp = model_params(m);
        for b in v.barriers {
            let deg = b.relative_degree();
            for _ in 0..20 {
                let (x, u) = (pts.vec(nx), pts.vec(nu));
                let p = pts.vec(b.param_names().len());
                let phi: Vec<f64> = pts.vec(deg).iter().map(|v| 0.5 + 0.45 * v).collect();
                let mut psi = vec![0.0; deg + 1];
                b.psi(&x, &u, &mp, &p, &phi, &mut psi);
                for (l, value) in psi.iter().enumerate() {
                    let expected = psi_by_recursion(m, *b, &x, &u, &mp, &p, &phi, l);
                    assert_relative_eq!(*value, expected, epsilon = 1e-12, max_relative = 1e-12);
                }
                // psi_l, l < m, is input-free (forward invariance relies on it).
                let mut other = vec![0.0; deg + 1];
                b.psi(&x, &pts.vec(nu), &mp, &p, &phi, &mut other);
                assert_eq!(&psi[..deg], &other[..deg], "{}/{}", m.name(), b.name());

                let (mut gx, mut gu) = (vec![0.0; nx], vec![0.0; nu]);
                let v = b.psi_m_gradient(&x, &u, &mp, &p, &phi, &mut gx, &mut gu);
                assert_relative_eq!(v, psi[deg], epsilon = 1e-14);
                let psi_m_x = |xx: &[f64]| psi_by_recursion(m, *b, xx, &u, &mp, &p, &phi, deg);
                let psi_m_u = |uu: &[f64]| psi_by_recursion(m, *b, &x, uu, &mp, &p, &phi, deg);
                for (j, g) in gx.iter().enumerate() {
                    assert_relative_eq!(*g, central(&psi_m_x, &x, j), epsilon = 1e-7);
                }
                for (j, g) in gu.iter().enumerate() {
                    assert_relative_eq!(*g, central(&psi_m_u, &u, j), epsilon = 1e-7);
                }
                let mut hx = vec![0.0; nx];
                b.h_gradient(&x, &p, &mut hx);
                let h = |xx: &[f64]| b.h_gradient(xx, &p, &mut vec![0.0; nx]);
                for (j, g) in hx.iter().enumerate() {
                    assert_relative_eq!(*g, central(&h, &x, j), epsilon = 1e-7);
                }
            }
        }
    }
}

#[test]
fn lyapunov_gradients_and_hessians() {
    let mut pts = Points(0x853c49e6748fea9b);
    for v in BUILT_IN {
        let (m, l) = (v.model, v.lyapunov);
        let nx = m.nx();
        for _ in 0..10 {
            let y = pts.vec(nx);
            let (mut g, mut h) = (vec![0.0; nx], vec![0.0; nx * nx]);
            let v = l.derivatives(&y, &[], &mut g, &mut h);
            assert_relative_eq!(v, l.value(&y, &[]), epsilon = 1e-15);
            for i in 0..nx {
                assert_relative_eq!(g[i], central(&|yy: &[f64]| l.value(yy, &[]), &y, i), epsilon = 1e-7);
                for j in 0..nx {
                    let gi = |yy: &[f64]| {
                        let (mut g, mut h) = (vec![0.0; nx], vec![0.0; nx * nx]);
                        l.derivatives(yy, &[], &mut g, &mut h);
                        g[i]
                    };
                    assert_relative_eq!(h[j * nx + i], central(&gi, &y, j), epsilon = 1e-6);
                }
            }
        }
    }
}
