//! Generated types behind the runtime's object-safe traits.
use dsmpc::{LyapunovFunction, SafetyBarrier, VehicleModel};

#[dsmpc::model]
pub mod point {
    pub struct State { pub x: f64, pub y: f64 }
    pub struct Input { pub ux: f64, pub uy: f64 }
    pub fn step(s: &State, u: &Input) -> State {
        State { x: s.x + 0.1 * u.ux, y: s.y + 0.1 * u.uy }
    }
}

#[dsmpc::lyapunov(model = point)]
pub mod distance {
    use super::point::State;
    pub fn v(y: &State) -> f64 { (y.x - 0.0).powi(2) + y.y * y.y }
}

#[dsmpc::barrier(model = point)]
pub mod disk {
    use super::point::State;
    pub fn h(s: &State) -> f64 { 1.0 - s.x * s.x - s.y * s.y }
}

fn main() {
    let m: &dyn VehicleModel = &point::Model;
    let b: &dyn SafetyBarrier = &disk::Barrier;
    let l: &dyn LyapunovFunction = &distance::Lyapunov;
    assert_eq!((m.nx(), m.nu()), (2, 2));
    assert_eq!(b.relative_degree(), 1);
    assert_eq!(l.value(&[3.0, 4.0], &[]), 25.0);
}
