//! Crossings: N agents of one model or a mixed team cross a common region,
//! each to its own place, joined by no edge, so that only the encounter
//! rule keeps them apart (`docs/reliability.md#crossings`). Two layouts:
//! a circle swap (each agent to the point opposite its start) and two
//! groups crossing at right angles. Symmetric crossings are exact (the
//! seed only turns the whole scene); perturbed ones move every start and
//! place by up to 5 cm and turn every heading by up to 0.05 rad. Every
//! model gets the formation tasks' limits (1.5 m/s, 1 m/s^2), so the
//! straight-line bound of a run is its longest way over 1.5 m/s.

use crate::generate::{agent, edge};
use crate::scenario::schema::{spanned, AgentSpec, LeaderSpec, Scenario};
use crate::tasks::limits;
use crate::zoo::{avoidance, kit, scenario, ZOO_MODELS};
use dsmpc_runtime::Rng;

/// How the agents cross.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Layout {
    /// On a circle, each agent to the point opposite its start.
    #[default]
    Circle,
    /// Two groups: one in a column crossing along x, one in a row along y.
    Groups,
}

/// What `dsmpc gen crossing` makes.
#[derive(Clone, Debug)]
pub struct CrossingSpec {
    /// Agents.
    pub agents: usize,
    /// Their models, taken in turn (one: every agent of it; several: a mixed team).
    pub models: Vec<String>,
    /// The layout.
    pub layout: Layout,
    /// Starts, places and headings moved by up to 5 cm and 0.05 rad.
    pub perturbed: bool,
    /// Draws the scene's turn and the perturbations.
    pub seed: u64,
    /// Prediction horizon.
    pub tp: usize,
    /// Steps to run.
    pub steps: usize,
}

/// Agents on a circle or in a group are at least this far apart (m).
const SPACING: f64 = 1.0;
/// The smallest radius of the circle, and half the groups' way (m).
const REACH: f64 = 3.0;
/// How far a perturbation moves a start or a place (m), and turns a heading (rad).
const NUDGE: f64 = 0.05;
const TURN: f64 = 0.05;

/// The crossing `spec` describes.
pub fn crossing(spec: &CrossingSpec) -> Result<Scenario, String> {
    if spec.agents < 2 {
        return Err("--agents: a crossing needs at least 2".into());
    }
    if spec.models.is_empty() {
        return Err("--model: name at least one".into());
    }
    let mut models = Vec::new();
    for m in &spec.models {
        match ZOO_MODELS.iter().find(|z| *z == m) {
            Some(z) if *z != "point_mass_3d" => models.push(*z),
            _ => {
                return Err(format!(
                    "--model: `{m}` is not a planar built-in model ({})",
                    ZOO_MODELS
                        .iter()
                        .filter(|z| **z != "point_mass_3d")
                        .copied()
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            }
        }
    }
    let mut rng = Rng::new(spec.seed);
    let turn = rng.uniform(0.0, std::f64::consts::TAU);
    let n = spec.agents;
    // (start, place) per agent, before the scene's turn.
    let ways: Vec<((f64, f64), (f64, f64))> = match spec.layout {
        Layout::Circle => {
            let radius = REACH.max(n as f64 * SPACING / std::f64::consts::TAU);
            (0..n)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / n as f64;
                    (
                        (radius * a.cos(), radius * a.sin()),
                        (-radius * a.cos(), -radius * a.sin()),
                    )
                })
                .collect()
        }
        Layout::Groups => {
            let across = |k: usize, of: usize| (k as f64 - (of as f64 - 1.0) / 2.0) * SPACING;
            let (first, second) = (n.div_ceil(2), n / 2);
            let reach = REACH.max(first.max(second) as f64 * SPACING / 2.0 + SPACING);
            let east = (0..first).map(|k| ((-reach, across(k, first)), (reach, across(k, first))));
            let north = (0..second).map(|k| ((across(k, second), -reach), (across(k, second), reach)));
            east.chain(north).collect()
        }
    };
    let (cos, sin) = (turn.cos(), turn.sin());
    let turned = |(x, y): (f64, f64)| (x * cos - y * sin, x * sin + y * cos);
    let nudge = |rng: &mut Rng, (x, y): (f64, f64)| match spec.perturbed {
        true => (x + rng.uniform(-NUDGE, NUDGE), y + rng.uniform(-NUDGE, NUDGE)),
        false => (x, y),
    };
    let mixed = models.len() > 1;
    let defaults = match mixed {
        true => AgentSpec::default(),
        false => model_defaults(models[0]),
    };
    let layout = match spec.layout {
        Layout::Circle => "circle",
        Layout::Groups => "groups",
    };
    let kind = if spec.perturbed { "perturbed" } else { "symmetric" };
    let name = format!("crossing-{layout}-{kind}-{n}-{}-{}", models.join("+"), spec.seed);
    let mut s = scenario(name, spec.tp, spec.steps, defaults);
    let (mut agents, mut leaders, mut edges) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &(start, place)) in ways.iter().enumerate() {
        let model = models[i % models.len()];
        let kit = kit(model);
        let (start, place) = (nudge(&mut rng, turned(start)), nudge(&mut rng, turned(place)));
        let mut heading = (place.1 - start.1).atan2(place.0 - start.0);
        if spec.perturbed {
            heading += rng.uniform(-TURN, TURN);
        }
        let mut a = match mixed {
            true => model_defaults(model),
            false => AgentSpec::default(),
        };
        let at = agent(&format!("a{i}"), kit.pose(round2(start), heading, 0.0));
        (a.name, a.x0) = (at.name, at.x0);
        agents.push(spanned(a));
        let goal = format!("g{i}");
        leaders.push(spanned(LeaderSpec {
            name: spanned(goal.clone()),
            state: Some(spanned(kit.pose(round2(place), heading, 0.0))),
            waypoints: None,
        }));
        edges.push(spanned(edge(&goal, &format!("a{i}"), kit.state((0.0, 0.0), 0.0))));
    }
    s.agents = spanned(agents);
    s.leaders = leaders;
    s.edges = edges;
    s.avoidance = Some(spanned(avoidance()));
    Ok(s)
}

/// A model's settings with the formation tasks' limits.
fn model_defaults(model: &'static str) -> AgentSpec {
    let (state_bound, input_bound) = limits(model);
    let mut d = kit(model).defaults(false);
    d.state_min = Some(spanned(state_bound.iter().map(|b| -b).collect()));
    d.state_max = Some(spanned(state_bound));
    d.input_min = Some(spanned(input_bound.iter().map(|b| -b).collect()));
    d.input_max = Some(spanned(input_bound));
    d
}

/// 4 decimals, as the files write them.
fn round2((x, y): (f64, f64)) -> (f64, f64) {
    let r = |v: f64| (v * 1e4).round() / 1e4 + 0.0;
    (r(x), r(y))
}
