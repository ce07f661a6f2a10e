#[dsmpc::model(position = [x, y])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub vx: f64, pub vy: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { px: x.px + 0.1 * u.vx, py: x.py + 0.1 * u.vy }
    }
}

fn main() {}
