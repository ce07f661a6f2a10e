//! A state and an input with the same name.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub vx: f64 }
    pub struct Input { pub vx: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { px: x.px + 0.1 * x.vx, vx: x.vx + 0.1 * u.vx }
    }
}

fn main() {}
