//! Two models declared under the same module name in one crate (here in two
//! modules, as two unit-test modules would) do not collide, and each
//! barrier finds its own model.
mod ground {
    #[dsmpc::model]
    pub mod vehicle {
        pub struct State { pub px: f64, pub py: f64 }
        pub struct Input { pub vx: f64, pub vy: f64 }
        pub fn step(x: &State, u: &Input) -> State {
            State { px: x.px + 0.1 * u.vx, py: x.py + 0.1 * u.vy }
        }
    }

    #[dsmpc::barrier(model = vehicle)]
    pub mod circle {
        use super::vehicle::State;
        pub fn h(x: &State) -> f64 { x.px * x.px + x.py * x.py - 1.0 }
    }
}

mod air {
    #[dsmpc::model]
    pub mod vehicle {
        pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
        pub struct Input { pub ax: f64, pub ay: f64 }
        pub fn step(x: &State, u: &Input) -> State {
            State { px: x.px + 0.1 * x.vx, py: x.py + 0.1 * x.vy, vx: x.vx + 0.1 * u.ax, vy: x.vy + 0.1 * u.ay }
        }
    }

    #[dsmpc::barrier(model = vehicle)]
    pub mod circle {
        use super::vehicle::State;
        pub fn h(x: &State) -> f64 { x.px * x.px + x.py * x.py - 1.0 }
    }
}

fn main() {
    assert_eq!(ground::vehicle::Model::NX, 2);
    assert_eq!(air::vehicle::Model::NX, 4);
    assert_eq!(ground::circle::Barrier::RELATIVE_DEGREE, 1);
    assert_eq!(air::circle::Barrier::RELATIVE_DEGREE, 2);
}
