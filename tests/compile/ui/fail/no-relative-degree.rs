//! A barrier on a state the inputs never reach has no relative degree.
#[dsmpc::model]
pub mod drifting {
    pub struct State { pub px: f64, pub vx: f64, pub temperature: f64 }
    pub struct Input { pub ux: f64 }
    pub struct Params { pub delta: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State { px: x.px + p.delta * x.vx, vx: x.vx + p.delta * u.ux, temperature: 0.99 * x.temperature }
    }
}

#[dsmpc::barrier(model = drifting)]
pub mod not_too_cold {
    use super::drifting::State;
    pub fn h(x: &State) -> f64 {
        x.temperature - 1.0
    }
}

fn main() {}
