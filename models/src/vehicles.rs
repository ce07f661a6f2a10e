//! The vehicle models. Each is an ordinary Rust module; `#[dsmpc::model]`
//! generates its `Model` type (f, Jacobians, structure class, names).
#![allow(missing_docs)]

/// The paper's vehicle (`docs/method.md#paper-vehicle`): planar position and velocity with cubic drag `a v^3`.
#[dsmpc::model(position = [px, py])]
pub mod paper_vehicle {
    /// Position and velocity.
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub vx: f64,
        pub vy: f64,
    }
    /// Acceleration command.
    pub struct Input {
        pub ux: f64,
        pub uy: f64,
    }
    /// Sampling time and drag coefficient (paper: delta = 0.1, a = -3).
    pub struct Params {
        pub delta: f64,
        pub a: f64,
    }
    /// x+ = f(x, u).
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * (p.a * x.vx.powi(3) + u.ux),
            vy: x.vy + p.delta * (p.a * x.vy.powi(3) + u.uy),
        }
    }
    /// Brakes each axis to rest: the input that cancels the velocity and
    /// the drag in one step, saturated to the box (a fixed point once at rest).
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        Input {
            ux: (-x.vx / p.delta - p.a * x.vx.powi(3)).max(lo.ux).min(hi.ux),
            uy: (-x.vy / p.delta - p.a * x.vy.powi(3)).max(lo.uy).min(hi.uy),
        }
    }
}

/// Planar double integrator, forward Euler like the paper's vehicle (affine dynamics).
#[dsmpc::model(position = [px, py])]
pub mod double_integrator {
    /// Position and velocity.
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub vx: f64,
        pub vy: f64,
    }
    /// Acceleration.
    pub struct Input {
        pub ax: f64,
        pub ay: f64,
    }
    /// Sampling time.
    pub struct Params {
        pub delta: f64,
    }
    /// p+ = p + delta v, v+ = v + delta a.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.vx,
            py: x.py + p.delta * x.vy,
            vx: x.vx + p.delta * u.ax,
            vy: x.vy + p.delta * u.ay,
        }
    }
    /// Brakes each axis to rest as hard as the box allows (at rest in
    /// finitely many steps, then a fixed point).
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        Input {
            ax: (-x.vx / p.delta).max(lo.ax).min(hi.ax),
            ay: (-x.vy / p.delta).max(lo.ay).min(hi.ay),
        }
    }
}

/// Kinematic unicycle with a speed state; inputs are turn rate and acceleration.
#[dsmpc::model(position = [px, py])]
pub mod unicycle {
    /// Position, heading and forward speed.
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub theta: f64,
        pub v: f64,
    }
    /// Turn rate and forward acceleration.
    pub struct Input {
        pub omega: f64,
        pub accel: f64,
    }
    /// Sampling time.
    pub struct Params {
        pub delta: f64,
    }
    /// Forward Euler of the unicycle.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.v * x.theta.cos(),
            py: x.py + p.delta * x.v * x.theta.sin(),
            theta: x.theta + p.delta * u.omega,
            v: x.v + p.delta * u.accel,
        }
    }
    /// Holds the heading and brakes the speed to zero.
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        Input {
            omega: (0.0_f64).max(lo.omega).min(hi.omega),
            accel: (-x.v / p.delta).max(lo.accel).min(hi.accel),
        }
    }
}

/// Kinematic bicycle (a car-like robot), its reference point at the rear
/// axle: position, heading and forward speed; the inputs are the front
/// wheels' steering angle (its bounds are the steering limits) and the
/// forward acceleration.
#[dsmpc::model(position = [px, py])]
pub mod bicycle {
    /// Position of the rear axle, heading and forward speed.
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub theta: f64,
        pub v: f64,
    }
    /// Steering angle (rad) and forward acceleration.
    pub struct Input {
        pub steer: f64,
        pub accel: f64,
    }
    /// Sampling time and wheelbase (m).
    pub struct Params {
        pub delta: f64,
        pub wheelbase: f64,
    }
    /// Forward Euler of the kinematic bicycle: the heading turns at
    /// v tan(steer) / wheelbase.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * x.v * x.theta.cos(),
            py: x.py + p.delta * x.v * x.theta.sin(),
            theta: x.theta + p.delta * x.v * u.steer.tan() / p.wheelbase,
            v: x.v + p.delta * u.accel,
        }
    }
    /// Steers straight and brakes the speed to zero.
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        Input {
            steer: (0.0_f64).max(lo.steer).min(hi.steer),
            accel: (-x.v / p.delta).max(lo.accel).min(hi.accel),
        }
    }
}

/// 3-D point mass driven by jerk: position, velocity and acceleration states.
#[dsmpc::model(position = [px, py, pz])]
pub mod point_mass_3d {
    /// Position, velocity and acceleration in 3-D.
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub pz: f64,
        pub vx: f64,
        pub vy: f64,
        pub vz: f64,
        pub ax: f64,
        pub ay: f64,
        pub az: f64,
    }
    /// Jerk.
    pub struct Input {
        pub jx: f64,
        pub jy: f64,
        pub jz: f64,
    }
    /// Sampling time.
    pub struct Params {
        pub delta: f64,
    }
    /// Forward Euler of the triple integrator.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        let d = p.delta;
        State {
            px: x.px + d * x.vx,
            py: x.py + d * x.vy,
            pz: x.pz + d * x.vz,
            vx: x.vx + d * x.ax,
            vy: x.vy + d * x.ay,
            vz: x.vz + d * x.az,
            ax: x.ax + d * u.jx,
            ay: x.ay + d * u.jy,
            az: x.az + d * u.jz,
        }
    }

    /// Per axis, a jerk that brakes velocity and acceleration to zero:
    /// saturated feedback on sigma = v + 2 delta a + a |a| / (2 J), J the
    /// jerk the box allows both ways. Near rest it is the two-step
    /// deadbeat brake; far from it, the a |a| term is the time-optimal
    /// switching curve, which keeps the saturated brake from overshooting.
    pub fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input {
        let d = p.delta;
        let jx = hi.jx.min(-lo.jx).max(1e-9);
        let jy = hi.jy.min(-lo.jy).max(1e-9);
        let jz = hi.jz.min(-lo.jz).max(1e-9);
        Input {
            jx: (-(x.vx + 2.0 * d * x.ax + x.ax * x.ax.abs() / (2.0 * jx)) / (d * d))
                .max(lo.jx)
                .min(hi.jx),
            jy: (-(x.vy + 2.0 * d * x.ay + x.ay * x.ay.abs() / (2.0 * jy)) / (d * d))
                .max(lo.jy)
                .min(hi.jy),
            jz: (-(x.vz + 2.0 * d * x.az + x.az * x.az.abs() / (2.0 * jz)) / (d * d))
                .max(lo.jz)
                .min(hi.jz),
        }
    }
}

/// Planar single integrator: the input is the velocity.
#[dsmpc::model(position = [px, py])]
pub mod single_integrator {
    /// Position.
    pub struct State {
        pub px: f64,
        pub py: f64,
    }
    /// Velocity.
    pub struct Input {
        pub vx: f64,
        pub vy: f64,
    }
    /// Sampling time.
    pub struct Params {
        pub delta: f64,
    }
    /// p+ = p + delta v.
    pub fn step(x: &State, u: &Input, p: &Params) -> State {
        State {
            px: x.px + p.delta * u.vx,
            py: x.py + p.delta * u.vy,
        }
    }
    /// Stands still (the box's point nearest zero).
    pub fn backup(lo: &Input, hi: &Input) -> Input {
        Input {
            vx: (0.0_f64).max(lo.vx).min(hi.vx),
            vy: (0.0_f64).max(lo.vy).min(hi.vy),
        }
    }
}
