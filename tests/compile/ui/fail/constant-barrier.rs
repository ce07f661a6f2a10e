//! A barrier that no state moves says so plainly.
#[dsmpc::model(position = [px, py])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State { px: x.px + p.delta * u.ux, py: x.py + p.delta * u.uy }
    }
}

#[dsmpc::barrier(model = vehicle)]
pub mod nothing {
    use super::vehicle::State;
    pub struct Params { pub c: f64 }
    pub fn h(_x: &State, o: &Params) -> f64 {
        o.c * o.c - 1.0
    }
}

fn main() {}
