//! A Python extension module of one's own: a vehicle declared here, with
//! its barrier and formation function, and dsmpc's whole Python API over a
//! catalogue that holds it beside the built-in models.
//!
//! Build and install it with `pip install .` (maturin); then
//! `import my_vehicles` has `load`, `build`, `run`, ... as `dsmpc` has, and
//! scenarios may say `model = "hovercraft"`.

/// A hovercraft: a planar double integrator with linear drag.
#[dsmpc::model(position = [px, py])]
pub mod hovercraft {
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub vx: f64,
        pub vy: f64,
    }
    pub struct Input {
        pub ax: f64,
        pub ay: f64,
    }
    pub struct Params {
        pub delta: f64,
        pub drag: f64,
    }

    /// x+ = f(x, u): forward Euler of p' = v, v' = u - drag v.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * (u.ax - p.drag * x.vx),
            vy: x.vy + p.delta * (u.ay - p.drag * x.vy),
        }
    }

    /// The backup: brake each axis to rest as hard as the input box allows.
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        Input {
            ax: (p.drag * x.vx - x.vx / p.delta).max(lo.ax).min(hi.ax),
            ay: (p.drag * x.vy - x.vy / p.delta).max(lo.ay).min(hi.ay),
        }
    }
}

/// Outside a disk.
#[dsmpc::barrier(model = hovercraft, circle(center = [cx, cy], radius = r))]
pub mod disk {
    use super::hovercraft::State;
    pub struct Params {
        pub cx: f64,
        pub cy: f64,
        pub r: f64,
    }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
    }
}

/// The formation function of one edge: v(y) = ||y||^2.
#[dsmpc::lyapunov(model = hovercraft)]
pub mod formation {
    use super::hovercraft::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
    }
}

/// The built-in models and the hovercraft.
pub fn catalog() -> dsmpc::Catalog {
    dsmpc::Catalog::built_in()
        .with_model(&hovercraft::Model)
        .with_barrier(&disk::Barrier)
        .with_lyapunov(&formation::Lyapunov)
}

/// The module `my_vehicles`: dsmpc's Python API over [`catalog`].
#[cfg(feature = "python")]
#[dsmpc_python::pyo3::pymodule]
#[pyo3(crate = "dsmpc_python::pyo3")]
fn my_vehicles(
    module: &dsmpc_python::pyo3::Bound<'_, dsmpc_python::pyo3::types::PyModule>,
) -> dsmpc_python::pyo3::PyResult<()> {
    dsmpc_python::init(module, catalog())
}

#[cfg(test)]
mod tests {
    /// The catalogue names the hovercraft, with its barrier and formation function.
    #[test]
    fn the_catalogue_holds_the_hovercraft() {
        let catalog = super::catalog();
        let model = catalog.model("hovercraft").expect("the hovercraft is registered");
        assert!(catalog.barrier(model, "disk").is_some());
        assert!(catalog.lyapunov(model).is_some());
    }
}
