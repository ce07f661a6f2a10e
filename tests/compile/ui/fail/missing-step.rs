//! A model needs its dynamics map.
#[dsmpc::model]
pub mod vehicle {
    pub struct State { pub px: f64 }
    pub struct Input { pub ux: f64 }
    pub fn next(x: &State, u: &Input) -> State {
        State { px: x.px + u.ux }
    }
}

fn main() {}
