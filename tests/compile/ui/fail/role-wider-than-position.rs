//! A circle's centre has as many parameters as the model has position
//! states: three on a planar model is an error, not a circle that the
//! metrics would measure in the plane.
#[dsmpc::model(position = [px, py])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { px: x.px + 0.1 * u.ux, py: x.py + 0.1 * u.uy }
    }
}

#[dsmpc::barrier(model = vehicle, circle(center = [cx, cy, cz], radius = r))]
pub mod ball {
    use super::vehicle::State;
    pub struct Params { pub cx: f64, pub cy: f64, pub cz: f64, pub r: f64 }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) + o.cz * o.cz - o.r * o.r
    }
}

fn main() {}
