//! The paper's vehicle declared by a user, with its obstacle barrier.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64, pub a: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * (p.a * x.vx.powi(3) + u.ux),
            vy: x.vy + p.delta * (p.a * x.vy.powi(3) + u.uy),
        }
    }
}

#[dsmpc::barrier(model = vehicle)]
pub mod obstacle {
    use super::vehicle::State;
    pub struct Params { pub cx: f64, pub cy: f64, pub r: f64 }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
    }
}

const _: () = assert!(obstacle::Barrier::RELATIVE_DEGREE == 2);

fn main() {
    let x = dsmpc::nalgebra::Vector4::new(1.0, 0.0, 0.0, 0.0);
    let u = dsmpc::nalgebra::Vector2::zeros();
    let p = vehicle::Params { delta: 0.1, a: -3.0 };
    let psi = obstacle::Barrier::psi(&x, &u, &p, &obstacle::Params { cx: 0.0, cy: 0.0, r: 0.5 }, &[0.5, 0.5]);
    assert!((psi[0] - 0.75).abs() < 1e-12);
}
