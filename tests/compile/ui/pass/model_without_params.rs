//! A model without run-time parameters gets an empty `Params`.
#[dsmpc::model]
pub mod integrator {
    pub struct State { pub x: f64 }
    pub struct Input { pub u: f64 }
    pub fn step(x: &State, u: &Input) -> State {
        State { x: x.x + 0.1 * u.u }
    }
}

#[dsmpc::barrier(model = integrator)]
pub mod positive {
    use super::integrator::State;
    pub fn h(x: &State) -> f64 { x.x }
}

fn main() {
    assert_eq!(integrator::Model::NP, 0);
    assert_eq!(positive::Barrier::RELATIVE_DEGREE, 1);
    let x = dsmpc::nalgebra::Vector1::new(1.0);
    let u = dsmpc::nalgebra::Vector1::new(-1.0);
    let psi = positive::Barrier::psi(&x, &u, &integrator::Params {}, &positive::Params {}, &[0.5]);
    assert!((psi[1] - (0.9 - 0.5)).abs() < 1e-12);
}
