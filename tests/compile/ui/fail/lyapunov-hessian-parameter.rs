//! A Lyapunov function whose Hessian holds a parameter names it.
#[dsmpc::model(position = [px, py])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State { px: x.px + p.delta * u.ux, py: x.py + p.delta * u.uy }
    }
}

#[dsmpc::lyapunov(model = vehicle)]
pub mod formation {
    use super::vehicle::State;
    pub struct Params { pub w: f64, pub unused: f64 }
    pub fn v(y: &State, p: &Params) -> f64 {
        p.w * y.px * y.px + y.py * y.py + p.unused
    }
}

fn main() {}
