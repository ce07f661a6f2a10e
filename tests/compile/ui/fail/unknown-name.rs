//! A name that is neither a let binding nor an argument.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + dt * x.vy,
            vx: x.vx + p.delta * u.ux,
            vy: x.vy + p.delta * u.uy,
        }
    }
}

fn main() {}
