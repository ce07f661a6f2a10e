//! States are f64.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64, pub mode: u8 }
    pub struct Input { pub ux: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { px: x.px + u.ux, mode: x.mode }
    }
}

fn main() {}
