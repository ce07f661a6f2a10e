#[dsmpc::model(position = [px, py])]
pub mod vehicle {
    pub struct State { pub px: f64, pub py: f64 }
    pub struct Input { pub vx: f64, pub vy: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { px: x.px + 0.1 * u.vx, py: x.py + 0.1 * u.vy }
    }
}

#[dsmpc::barrier(model = vehicle, circle(center = [cx, cy], radius = radius))]
pub mod disk {
    use super::vehicle::State;
    pub struct Params { pub cx: f64, pub cy: f64, pub r: f64 }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
    }
}

#[dsmpc::barrier(model = vehicle, ring(center = [cx, cy], radius = r))]
pub mod ring {
    use super::vehicle::State;
    pub struct Params { pub cx: f64, pub cy: f64, pub r: f64 }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
    }
}

fn main() {}
