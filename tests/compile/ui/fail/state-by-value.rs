//! A state taken by value is one error at its type: the other arguments
//! and the fields it is read by add nothing.
#[dsmpc::model(position = [px, py])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: State, u: &Input, p: &Params) -> State {
        State { px: x.px + p.delta * u.ux, py: x.py + p.delta * u.uy }
    }
}

fn main() {}
