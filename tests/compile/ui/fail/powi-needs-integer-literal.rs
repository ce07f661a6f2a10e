//! powi's exponent must be an integer literal.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        let n = 3.0;
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * (x.vx.powi(n) + u.ux),
            vy: x.vy + p.delta * u.uy,
        }
    }
}

fn main() {}
