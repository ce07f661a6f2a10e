//! The DCLF cone needs a convex quadratic Lyapunov function.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State { px: x.px + p.delta * x.vx, py: x.py + p.delta * x.vy, vx: x.vx + p.delta * u.ux, vy: x.vy + p.delta * u.uy }
    }
}

#[dsmpc::lyapunov(model = vehicle)]
pub mod saddle {
    use super::vehicle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px - y.py * y.py
    }
}

fn main() {}
