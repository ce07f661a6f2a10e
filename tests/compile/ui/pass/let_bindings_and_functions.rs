//! `let` bindings and every supported function in a model.
#[dsmpc::model]
pub mod odd {
    pub struct State { pub a: f64, pub b: f64, pub c: f64 }
    pub struct Input { pub u: f64 }
    pub struct Params { pub k: f64 }
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        let s = x.a.sin() * x.b.cos() + x.c.tan() - x.a.exp().ln();
        let r = (x.a * x.a + 1.0).sqrt() + x.b.tanh() + x.c.abs();
        let t = x.a.atan2(x.b + 3.0) + x.b.min(x.c) + x.c.max(x.a) + (x.a + 2.0).powf(p.k);
        let pi = std::f64::consts::PI;
        State { a: x.a + 0.1 * s, b: x.b + 0.1 * (r - t) / pi, c: x.c + f64::sqrt(1.0 + u.u * u.u) }
    }
}

fn main() {
    assert!(!odd::Model::SMOOTH);
    assert_eq!(odd::Model::DYNAMICS_STRUCTURE, dsmpc::Structure::General);
    let x = dsmpc::nalgebra::Vector3::new(0.2, 0.3, 0.4);
    let u = dsmpc::nalgebra::Vector1::new(0.5);
    let next = odd::Model::f(&x, &u, &odd::Params { k: 1.5 });
    assert!(next.iter().all(|v| v.is_finite()));
}
