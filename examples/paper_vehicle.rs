//! Declares the paper's vehicle (`docs/method.md#paper-vehicle`), an obstacle barrier and the
//! formation Lyapunov function, then prints what the macros derived at compile
//! time: the relative degree, the psi chain and the Jacobians at a point.
//!
//! Run: `cargo run --example paper_vehicle`

use dsmpc::nalgebra::{SVector, Vector2, Vector4};

#[dsmpc::model]
pub mod vehicle {
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub vx: f64,
        pub vy: f64,
    }
    pub struct Input {
        pub ux: f64,
        pub uy: f64,
    }
    pub struct Params {
        pub delta: f64,
        pub a: f64,
    }
    /// x+ = f(x, u).
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * (p.a * x.vx.powi(3) + u.ux),
            vy: x.vy + p.delta * (p.a * x.vy.powi(3) + u.uy),
        }
    }
}

/// Outside the obstacle: h >= 0. Relative degree 2, derived at compile time.
#[dsmpc::barrier(model = vehicle)]
pub mod obstacle {
    use super::vehicle::State;
    pub struct Params {
        pub cx: f64,
        pub cy: f64,
        pub r: f64,
    }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
    }
}

/// The formation function of one edge (`docs/method.md#formation-function`): v(y) = ||y||^2.
#[dsmpc::lyapunov(model = vehicle)]
pub mod formation {
    use super::vehicle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
    }
}

// Compile-time facts are constants: this line fails to build if they change.
const _: () = assert!(obstacle::Barrier::RELATIVE_DEGREE == 2 && vehicle::Model::NX == 4);

fn main() {
    let p = vehicle::Params { delta: 0.1, a: -3.0 };
    let o = obstacle::Params {
        cx: 0.0,
        cy: -0.4,
        r: 0.5,
    };
    let phi = [0.9; obstacle::Barrier::RELATIVE_DEGREE];
    let x = Vector4::new(-1.0, -0.5, 0.6, 0.2);
    let u = Vector2::new(0.3, -0.1);

    println!(
        "model `{}`: states {:?}, inputs {:?}",
        vehicle::Model::NAME,
        vehicle::Model::STATE_NAMES,
        vehicle::Model::INPUT_NAMES
    );
    println!("dynamics structure: {:?}", vehicle::Model::DYNAMICS_STRUCTURE);
    println!(
        "barrier `{}`: relative degree m = {}",
        obstacle::Barrier::NAME,
        obstacle::Barrier::RELATIVE_DEGREE
    );
    println!("at x = {:?}, u = {:?}, phi = {:?}:", x.as_slice(), u.as_slice(), phi);
    for (l, psi) in obstacle::Barrier::psi(&x, &u, &p, &o, &phi).iter().enumerate() {
        println!("  psi_{l} = {psi:+.6}");
    }
    let (psi_m, gx, gu) = obstacle::Barrier::psi_m_gradient(&x, &u, &p, &o, &phi);
    println!(
        "  psi_m = {psi_m:+.6}, d/dx = {:.6?}, d/du = {:.6?}",
        gx.as_slice(),
        gu.as_slice()
    );
    println!("x+ = {:.6?}", vehicle::Model::f(&x, &u, &p).as_slice());
    let (a, b) = vehicle::Model::jacobians(&x, &u, &p);
    println!("df/dx ={a:.6}df/du ={b:.6}");
    let y: SVector<f64, 4> = x - Vector4::new(-0.5, 0.0, 0.0, 0.0);
    let (v, grad, _) = formation::Lyapunov::derivatives(&y, &formation::Params {});
    println!("formation v(y) = {v:.6}, grad = {:.6?}", grad.as_slice());
}
