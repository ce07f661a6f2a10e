//! A barrier and a Lyapunov function declared in another crate than their
//! model: here, for the `dsmpc-models` vehicle.

use approx::assert_relative_eq;
use dsmpc::models::paper_vehicle;
use dsmpc::nalgebra::{Vector2, Vector4};

/// Stay below a ceiling: ymax - py >= 0.
#[dsmpc::barrier(model = dsmpc::models::paper_vehicle)]
pub mod ceiling {
    use dsmpc::models::paper_vehicle::State;
    pub struct Params {
        pub ymax: f64,
    }
    pub fn h(x: &State, c: &Params) -> f64 {
        c.ymax - x.py
    }
}

/// A weighted formation function: positions count twice.
#[dsmpc::lyapunov(model = dsmpc::models::paper_vehicle)]
pub mod weighted {
    use dsmpc::models::paper_vehicle::State;
    pub fn v(y: &State) -> f64 {
        2.0 * (y.px.powi(2) + y.py.powi(2)) + y.vx.powi(2) + y.vy.powi(2)
    }
}

#[test]
fn barrier_of_another_crate_composes_with_its_model() {
    assert_eq!(ceiling::Barrier::RELATIVE_DEGREE, 2);
    assert_eq!(ceiling::Barrier::MODEL_NAME, "paper_vehicle");
    let mp = paper_vehicle::Params { delta: 0.1, a: -3.0 };
    let x = Vector4::new(0.0, 0.5, 0.0, 1.0);
    let u = Vector2::new(0.0, 0.5);
    let c = ceiling::Params { ymax: 1.0 };
    let psi = ceiling::Barrier::psi(&x, &u, &mp, &c, &[0.5, 0.5]);
    // psi_1(x) = h(fbar(x)) - 0.5 h(x) = (1 - 0.6) - 0.25
    assert_relative_eq!(psi[1], 0.15, epsilon = 1e-12);
    // psi_2 = psi_1(f(x, u)) - 0.5 psi_1(x) with vy+ = 1 + 0.1 (-3 + 0.5) = 0.75
    let next = paper_vehicle::Model::f(&x, &u, &mp);
    assert_relative_eq!(next[3], 0.75, epsilon = 1e-12);
    let psi1_next = (1.0 - (next[1] + 0.1 * next[3])) - 0.5 * (1.0 - next[1]);
    assert_relative_eq!(psi[2], psi1_next - 0.5 * psi[1], epsilon = 1e-12);
}

#[test]
fn lyapunov_of_another_crate() {
    let y = Vector4::new(1.0, -1.0, 0.5, 0.0);
    let (v, g, h) = weighted::Lyapunov::derivatives(&y, &weighted::Params {});
    assert_relative_eq!(v, 4.25);
    assert_relative_eq!(g, Vector4::new(4.0, -4.0, 1.0, 0.0));
    assert_relative_eq!(h[(0, 0)], 4.0);
    assert_relative_eq!(h[(2, 2)], 2.0);
}
