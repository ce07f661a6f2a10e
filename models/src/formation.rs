//! Formation Lyapunov functions (`docs/method.md#formation-function`): v(y) = ||y||^2 of one edge's error
//! y_ij = x_i - x_j^a - d_ij (the runtime sums over neighbours).
#![allow(missing_docs)]

/// v(y) = ||y||^2 for [`crate::paper_vehicle`].
#[dsmpc::lyapunov(model = crate::paper_vehicle)]
pub mod paper_vehicle {
    use crate::paper_vehicle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
    }
}

/// v(y) = ||y||^2 for [`crate::double_integrator`].
#[dsmpc::lyapunov(model = crate::double_integrator)]
pub mod double_integrator {
    use crate::double_integrator::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
    }
}

/// v(y) = ||y||^2 in position and speed for [`crate::unicycle`]; the heading
/// is not part of the formation error.
#[dsmpc::lyapunov(model = crate::unicycle)]
pub mod unicycle {
    use crate::unicycle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.v * y.v
    }
}

/// v(y) = ||y||^2 in position and speed for [`crate::bicycle`]; the heading
/// is not part of the formation error.
#[dsmpc::lyapunov(model = crate::bicycle)]
pub mod bicycle {
    use crate::bicycle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.v * y.v
    }
}

/// v(y) = ||y||^2 for [`crate::point_mass_3d`].
#[dsmpc::lyapunov(model = crate::point_mass_3d)]
pub mod point_mass_3d {
    use crate::point_mass_3d::State;
    pub fn v(y: &State) -> f64 {
        let p = y.px * y.px + y.py * y.py + y.pz * y.pz;
        let v = y.vx * y.vx + y.vy * y.vy + y.vz * y.vz;
        let a = y.ax * y.ax + y.ay * y.ay + y.az * y.az;
        p + v + a
    }
}

/// v(y) = ||y||^2 for [`crate::single_integrator`].
#[dsmpc::lyapunov(model = crate::single_integrator)]
pub mod single_integrator {
    use crate::single_integrator::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py
    }
}
