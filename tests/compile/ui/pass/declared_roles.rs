//! A model's position states and a barrier's role are declared, under any
//! names and in any parameter order, and reach the runtime's traits.
use dsmpc::{BarrierRole, SafetyBarrier, VehicleModel};

#[dsmpc::model(position = [x, y, z])]
pub mod drone {
    pub struct State { pub vz: f64, pub x: f64, pub y: f64, pub z: f64 }
    pub struct Input { pub ux: f64, pub uy: f64, pub uz: f64 }
    pub fn step(s: &State, u: &Input) -> State {
        State { vz: s.vz + 0.1 * u.uz, x: s.x + 0.1 * u.ux, y: s.y + 0.1 * u.uy, z: s.z + 0.1 * s.vz }
    }
}

#[dsmpc::barrier(model = drone, between_agents(other = [ox, oy, oz], distance = gap))]
pub mod apart {
    use super::drone::State;
    pub struct Params { pub gap: f64, pub ox: f64, pub oy: f64, pub oz: f64 }
    pub fn h(s: &State, o: &Params) -> f64 {
        (s.x - o.ox).powi(2) + (s.y - o.oy).powi(2) + (s.z - o.oz).powi(2) - o.gap * o.gap
    }
}

#[dsmpc::barrier(model = drone, wall(normal = [a, b, c], offset = d))]
pub mod floor {
    use super::drone::State;
    pub struct Params { pub d: f64, pub a: f64, pub b: f64, pub c: f64 }
    pub fn h(s: &State, w: &Params) -> f64 { w.a * s.x + w.b * s.y + w.c * s.z - w.d }
}

#[dsmpc::barrier(model = drone)]
pub mod ceiling {
    use super::drone::State;
    pub fn h(s: &State) -> f64 { 10.0 - s.z }
}

fn main() {
    assert_eq!(drone::Model::POSITION, [1, 2, 3]);
    assert_eq!(drone::Model.position(), &[1, 2, 3]);
    assert_eq!(apart::Barrier.role(), BarrierRole::BetweenAgents { other: &[1, 2, 3], distance: 0 });
    assert_eq!(floor::Barrier::ROLE, BarrierRole::Wall { normal: &[1, 2, 3], offset: 0 });
    assert_eq!(ceiling::Barrier::ROLE, BarrierRole::General);
    let named = apart::Params { gap: 0.5, ox: 1.0, oy: 2.0, oz: 3.0 }.named();
    assert_eq!(named, [("gap", 0.5), ("ox", 1.0), ("oy", 2.0), ("oz", 3.0)]);
}
