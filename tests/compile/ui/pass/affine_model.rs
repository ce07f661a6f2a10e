//! An affine model: its structure class says one linearisation is exact.
#[dsmpc::model]
pub mod cart {
    pub struct State { pub p: f64, pub v: f64 }
    pub struct Input { pub f: f64 }
    pub struct Params { pub dt: f64, pub mass: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State { p: x.p + p.dt * x.v, v: x.v + p.dt * u.f / p.mass }
    }
}

#[dsmpc::barrier(model = cart)]
pub mod track_end {
    use super::cart::State;
    pub struct Params { pub pmax: f64 }
    pub fn h(x: &State, l: &Params) -> f64 { l.pmax - x.p }
}

fn main() {
    assert_eq!(cart::Model::DYNAMICS_STRUCTURE, dsmpc::Structure::Affine);
    assert_eq!(track_end::Barrier::PSI_STRUCTURE, dsmpc::Structure::Affine);
    assert_eq!(track_end::Barrier::RELATIVE_DEGREE, 2);
}
