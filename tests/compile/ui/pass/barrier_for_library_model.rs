//! A user's barrier for a vehicle of `dsmpc-models`.
#[dsmpc::barrier(model = dsmpc::models::unicycle)]
pub mod corridor {
    use dsmpc::models::unicycle::State;
    pub struct Params { pub half_width: f64 }
    pub fn h(x: &State, c: &Params) -> f64 { c.half_width.powi(2) - x.py.powi(2) }
}

fn main() {
    assert_eq!(corridor::Barrier::RELATIVE_DEGREE, 2);
    assert_eq!(corridor::Barrier::MODEL_NAME, "unicycle");
}
