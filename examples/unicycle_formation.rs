//! Your own vehicle in a scenario file: a differential-drive robot declared
//! here (position states `x`, `y`), an obstacle barrier and an inter-agent
//! barrier that declare their roles, registered in the catalogue so that
//! `unicycle_formation.toml` can name them. Three robots pass two obstacles
//! into a triangle, keeping their distance.
//!
//! Run: `cargo run --example unicycle_formation [OUT_DIR]`; it prints the
//! run's summary and writes `metrics.json`, `trajectory.csv`, `run.svg` and `replay.html`.

use dsmpc::{Catalog, Problem};
use std::error::Error;

mod common;

/// A unicycle with a speed state: it turns and accelerates.
#[dsmpc::model(position = [x, y])]
pub mod diff_drive {
    pub struct State {
        pub x: f64,
        pub y: f64,
        pub heading: f64,
        pub speed: f64,
    }
    pub struct Input {
        pub turn_rate: f64,
        pub accel: f64,
    }
    pub struct Params {
        pub delta: f64,
    }
    pub fn step(s: &State, u: &Input, p: &Params) -> State {
        State {
            x: s.x + p.delta * s.speed * s.heading.cos(),
            y: s.y + p.delta * s.speed * s.heading.sin(),
            heading: s.heading + p.delta * u.turn_rate,
            speed: s.speed + p.delta * u.accel,
        }
    }
}

/// Outside a disk; the role tells the runtime its centre and radius.
#[dsmpc::barrier(model = diff_drive, circle(center = [cx, cy], radius = radius))]
pub mod disk {
    use super::diff_drive::State;
    pub struct Params {
        pub cx: f64,
        pub cy: f64,
        pub radius: f64,
    }
    pub fn h(s: &State, d: &Params) -> f64 {
        (s.x - d.cx).powi(2) + (s.y - d.cy).powi(2) - d.radius * d.radius
    }
}

/// At least `gap` from another robot at (ox, oy): the role says which
/// parameters the runtime fills with the other's position and the distance.
#[dsmpc::barrier(model = diff_drive, between_agents(other = [ox, oy], distance = gap))]
pub mod keep_apart {
    use super::diff_drive::State;
    pub struct Params {
        pub gap: f64,
        pub ox: f64,
        pub oy: f64,
    }
    pub fn h(s: &State, o: &Params) -> f64 {
        (s.x - o.ox).powi(2) + (s.y - o.oy).powi(2) - o.gap * o.gap
    }
}

/// The formation error in position and speed (the heading is free).
#[dsmpc::lyapunov(model = diff_drive)]
pub mod formation {
    use super::diff_drive::State;
    pub fn v(e: &State) -> f64 {
        e.x * e.x + e.y * e.y + e.speed * e.speed
    }
}

/// The built-in declarations and this example's.
fn catalog() -> Catalog {
    Catalog::built_in()
        .with_model(&diff_drive::Model)
        .with_barrier(&disk::Barrier)
        .with_barrier(&keep_apart::Barrier)
        .with_lyapunov(&formation::Lyapunov)
}

/// The scenario file, its names resolved in the catalogue.
fn problem() -> Result<Problem, Box<dyn Error>> {
    let text = include_str!("unicycle_formation.toml");
    Ok(dsmpc::parse_scenario(
        text,
        "examples/unicycle_formation.toml",
        &catalog(),
    )?)
}

fn main() -> Result<(), Box<dyn Error>> {
    common::main("unicycle_formation", problem())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_robots_reach_their_triangle_without_touching_anything() {
        super::common::assert_arrives("unicycle_formation", super::problem());
    }
}
