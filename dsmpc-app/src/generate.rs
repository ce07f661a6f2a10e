//! Scenario generators, emitting typed scenarios ([`Scenario`], written as
//! TOML by `dsmpc gen`): `swarm`, a grid, ring or line formation following
//! a leader through an obstacle field, for scale tests; `random`, a random
//! valid scenario for the battery.

use crate::scenario::schema::{
    spanned, AgentSpec, AvoidanceSpec, ControllerSpec, EdgeSpec, LeaderSpec, MatrixSpec, ObstacleSpec, PhiSpec,
    Scenario, WaypointSpec,
};
use dsmpc_runtime::Rng;
use std::collections::BTreeMap;

/// The shape of a generated formation, and who follows whom in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Formation {
    /// Rows of ceil(sqrt(N)) along the way: the first row follows the leader
    /// and its left neighbour, every other agent the agents left of it, ahead
    /// of it and ahead-right.
    #[default]
    Grid,
    /// A circle around the leader: each agent follows its two neighbours on
    /// the ring, every eighth agent the leader too.
    Ring,
    /// A single file along the way: each agent follows the two ahead of it
    /// (the first two the leader too).
    Line,
}

/// Parameters of a generated swarm.
#[derive(Clone, Debug)]
pub struct SwarmSpec {
    pub agents: usize,
    pub obstacles: usize,
    pub seed: u64,
    pub tp: usize,
    pub steps: usize,
    pub formation: Formation,
}

/// Each agent's offset from the leader, and whom it follows (`None`: the leader).
struct Layout {
    offsets: Vec<(f64, f64)>,
    sources: Vec<Vec<Option<usize>>>,
}

fn layout(formation: Formation, n: usize) -> Layout {
    let agent = |j: usize| Some(j);
    match formation {
        Formation::Grid => {
            let cols = (n as f64).sqrt().ceil() as usize;
            // Column c to the right, row r behind.
            let offsets = (0..n)
                .map(|i| ((i % cols) as f64 * SPACING, -((i / cols) as f64) * SPACING))
                .collect();
            let sources = (0..n)
                .map(|i| {
                    let (r, c) = (i / cols, i % cols);
                    let mut from = Vec::new();
                    if r == 0 {
                        from.push(None);
                    }
                    if c > 0 {
                        from.push(agent(i - 1));
                    }
                    if r > 0 {
                        from.push(agent(i - cols));
                        if c + 1 < cols {
                            from.push(agent(i - cols + 1));
                        }
                    }
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
        Formation::Ring => {
            // Neighbours on the ring SPACING apart (at least 1 m from the leader).
            let radius = (n as f64 * SPACING / std::f64::consts::TAU).max(SPACING);
            let offsets = (0..n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    (radius * a.cos(), radius * a.sin())
                })
                .collect();
            let sources = (0..n)
                .map(|i| {
                    let mut from: Vec<Option<usize>> = Vec::new();
                    if i % 8 == 0 {
                        from.push(None);
                    }
                    for j in [(i + n - 1) % n, (i + 1) % n] {
                        if j != i && !from.contains(&agent(j)) {
                            from.push(agent(j));
                        }
                    }
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
        Formation::Line => {
            let offsets = (0..n).map(|i| (-((i + 1) as f64) * SPACING, 0.0)).collect();
            let sources = (0..n)
                .map(|i| {
                    let mut from = Vec::new();
                    if i < 2 {
                        from.push(None);
                    }
                    from.extend((i.saturating_sub(2)..i).map(agent));
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
    }
}

/// Grid spacing of the formation (m) and the minimum inter-agent distance.
const SPACING: f64 = 1.0;
const MIN_DISTANCE: f64 = 0.3;
/// How far the leader travels (m) in the run, and how fast (m/s).
const TRAVEL: f64 = 12.0;
const SPEED: f64 = 0.3;

/// `v` as the scenario files write it: rounded to `digits` decimals (the
/// value a file with `{v:.digits$}` would give).
fn rounded(v: f64, digits: usize) -> f64 {
    format!("{v:.digits$}").parse().unwrap_or(v)
}

/// `[controller]` with gamma and lambda.
fn controller(tp: usize, gamma: f64) -> ControllerSpec {
    ControllerSpec {
        tp: spanned(tp as i64),
        gamma: spanned(gamma),
        lambda: spanned(0.9),
    }
}

/// A circular obstacle `o{k}` at (cx, cy) of radius r (4 decimals).
fn circle(k: usize, (cx, cy, r): (f64, f64, f64)) -> ObstacleSpec {
    let params = [("cx", cx), ("cy", cy), ("r", r)];
    ObstacleSpec {
        name: spanned(format!("o{k}")),
        barrier: spanned("circle".into()),
        params: spanned(params.iter().map(|&(n, v)| (n.to_string(), rounded(v, 4))).collect()),
    }
}

/// An agent `a{i}` starting at `x0`.
pub(crate) fn agent(name: &str, x0: Vec<f64>) -> AgentSpec {
    AgentSpec {
        name: Some(spanned(name.into())),
        x0: Some(spanned(x0)),
        ..AgentSpec::default()
    }
}

/// An edge into agent `a{to}` from `from` with `offset`.
pub(crate) fn edge(from: &str, to: &str, offset: Vec<f64>) -> EdgeSpec {
    EdgeSpec {
        from: spanned(from.into()),
        to: spanned(to.into()),
        weight: None,
        offset: spanned(offset),
    }
}

/// A list of values, each in a span of its own.
fn all<T>(items: impl IntoIterator<Item = T>) -> Vec<toml::Spanned<T>> {
    items.into_iter().map(spanned).collect()
}

/// A formation of paper vehicles ([`Formation`]) following a moving leader
/// through a field of circular obstacles, each agent receiving from two or
/// three nearby agents (some from the leader), with inter-agent avoidance
/// between neighbours.
pub fn swarm(spec: &SwarmSpec) -> Scenario {
    let n = spec.agents.max(1);
    let mut rng = Rng::new(spec.seed);
    let Layout { offsets, sources } = layout(spec.formation, n);
    let offset = |i: usize| offsets[i];
    // The formation's extent: obstacles go along the way, clear of its start and end.
    let range = |coordinate: fn(&(f64, f64)) -> f64| {
        (offsets.iter().map(coordinate)).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)))
    };
    let ((x_min, x_max), (y_min, y_max)) = (range(|o| o.0), range(|o| o.1));
    let width = x_max - x_min;

    // Obstacles along the way, clear of the start and end of the formation.
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < spec.obstacles && attempts < 100 * spec.obstacles.max(1) {
        attempts += 1;
        let r = rng.uniform(0.2, 0.4);
        let (cx, cy) = (
            rng.uniform(x_min + 2.0, x_max + TRAVEL - 2.0),
            rng.uniform(y_min, y_max + width),
        );
        let clear = placed
            .iter()
            .all(|&(x, y, q)| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > r + q + 0.8);
        let off_grid = (0..n).all(|i| {
            let (ox, oy) = offset(i);
            ((ox - cx).powi(2) + (oy - cy).powi(2)).sqrt() > r + 0.5
                && ((ox + TRAVEL - cx).powi(2) + (oy - cy).powi(2)).sqrt() > r + 0.5
        });
        if clear && off_grid {
            placed.push((cx, cy, r));
        }
    }
    // Agents start in formation around the leader's start, at rest; each
    // avoids the obstacles within reach of its lane.
    let agents = (0..n).map(|i| {
        let (ox, oy) = offset(i);
        let near = (placed.iter().enumerate())
            .filter(|(_, (_, cy, r))| (cy - oy).abs() < r + 1.5)
            .map(|(k, _)| format!("o{k}"))
            .collect();
        AgentSpec {
            avoid: Some(spanned(near)),
            ..agent(&format!("a{i}"), vec![rounded(ox, 4), rounded(oy, 4), 0.0, 0.0])
        }
    });
    let end = TRAVEL / SPEED;
    let waypoint = |t: f64, state: [f64; 4]| WaypointSpec {
        t: rounded(t, 1),
        state: state.to_vec(),
    };
    let leader = LeaderSpec {
        name: spanned("L".into()),
        state: None,
        waypoints: Some(spanned(vec![
            waypoint(0.0, [0.0, 0.0, SPEED, 0.0]),
            waypoint(end, [TRAVEL, 0.0, SPEED, 0.0]),
            waypoint(end + 0.1, [TRAVEL, 0.0, 0.0, 0.0]),
        ])),
    };
    let mut edges = Vec::new();
    for (i, from) in sources.iter().enumerate() {
        let (ox, oy) = offset(i);
        for j in from {
            let (name, (dx, dy)) = match j {
                None => ("L".to_string(), (ox, oy)),
                Some(j) => (format!("a{j}"), (ox - offset(*j).0, oy - offset(*j).1)),
            };
            edges.push(edge(
                &name,
                &format!("a{i}"),
                vec![rounded(dx, 4), rounded(dy, 4), 0.0, 0.0],
            ));
        }
    }
    Scenario {
        name: Some(spanned(format!(
            "swarm-{}-{}-{}",
            spec.agents, spec.obstacles, spec.seed
        ))),
        delta: spanned(0.1),
        steps: spanned(spec.steps as i64),
        controller: spanned(controller(spec.tp, 0.1)),
        defaults: Some(spanned(AgentSpec {
            model: Some(spanned("paper_vehicle".into())),
            params: Some(spanned(BTreeMap::from([("a".to_string(), -3.0)]))),
            state_min: Some(spanned(vec![f64::NEG_INFINITY, f64::NEG_INFINITY, -2.0, -2.0])),
            state_max: Some(spanned(vec![f64::INFINITY, f64::INFINITY, 2.0, 2.0])),
            input_min: Some(spanned(vec![-0.5, -0.5])),
            input_max: Some(spanned(vec![0.5, 0.5])),
            q: Some(spanned(MatrixSpec::Diagonal(vec![1.0; 4]))),
            r: Some(spanned(MatrixSpec::Diagonal(vec![1.0; 2]))),
            k: Some(spanned(vec![vec![1.0, 0.0, 1.5, 0.0], vec![0.0, 1.0, 0.0, 1.5]])),
            phi: Some(spanned(PhiSpec::Same(0.5))),
            ..AgentSpec::default()
        })),
        agents: spanned(all(agents)),
        leaders: all([leader]),
        edges: all(edges),
        obstacles: all(placed.into_iter().enumerate().map(|(k, o)| circle(k, o))),
        avoidance: Some(spanned(AvoidanceSpec {
            distance: spanned(MIN_DISTANCE),
            phi: spanned(0.5),
            barrier: None,
            margin: None,
            encounters: None,
        })),
    }
}

/// The models [`random`] picks from (the battery's pool).
pub const RANDOM_MODELS: [&str; 3] = ["paper_vehicle", "double_integrator", "single_integrator"];

/// Every built-in planar model, for [`RandomOptions::model`].
pub const PLANAR_MODELS: [&str; 5] = [
    "paper_vehicle",
    "double_integrator",
    "unicycle",
    "bicycle",
    "single_integrator",
];

/// Options of [`random_with`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RandomOptions {
    /// The model of every agent (one of [`PLANAR_MODELS`]); `None`: one of
    /// [`RANDOM_MODELS`] drawn from the seed.
    pub model: Option<String>,
    /// Agents start moving (speeds in [0, 2), headed within 0.5 rad of their
    /// target) instead of at rest. A start that the builder would reject
    /// (inside a safe set's complement, bound to collide) or from which the
    /// agents' brakes break a barrier (`dsmpc_runtime::unviable_starts`: no
    /// controller could promise safety) is slowed down, halving the speeds
    /// until the scenario is valid.
    pub moving: bool,
    /// The avoidance margin (m, `[avoidance] margin`; 0: none, the field is left out).
    pub margin: f64,
    /// Encounter slots per agent (`[avoidance] encounters`; `None`: the
    /// default, the field is left out; 0: formation neighbours only).
    pub encounters: Option<usize>,
}

/// A planar model's generated settings: state bounds, gain, parameters,
/// input bounds and its state from a position, a velocity and a heading.
struct Planar {
    bound: Vec<f64>,
    k: Vec<Vec<f64>>,
    params: BTreeMap<String, f64>,
    input: f64,
}

fn planar(model: &str) -> Planar {
    let inf = f64::INFINITY;
    let (bound, k, input) = match model {
        "single_integrator" => (vec![12.0, 12.0], vec![vec![1.0, 0.0], vec![0.0, 1.0]], 0.5),
        // Heading towards the leader's, speed towards the formation's.
        "unicycle" | "bicycle" => (
            vec![12.0, 12.0, inf, 2.0],
            vec![vec![0.0, 0.0, 1.0, 0.0], vec![0.5, 0.5, 0.0, 1.0]],
            1.0,
        ),
        _ => (
            vec![12.0, 12.0, 2.0, 2.0],
            vec![vec![1.0, 0.0, 1.5, 0.0], vec![0.0, 1.0, 0.0, 1.5]],
            0.5,
        ),
    };
    let params = model_params(model);
    Planar {
        bound,
        k,
        params,
        input,
    }
}

/// The generated scenarios' model parameters besides delta: the paper's
/// drag, a small car's wheelbase.
pub(crate) fn model_params(model: &str) -> BTreeMap<String, f64> {
    match model {
        "paper_vehicle" => BTreeMap::from([("a".to_string(), -3.0)]),
        "bicycle" => BTreeMap::from([("wheelbase".to_string(), 0.3)]),
        _ => BTreeMap::new(),
    }
}

/// A model's state at position (x, y) moving with `speed` along `heading` (4 decimals).
fn planar_state(model: &str, (x, y): (f64, f64), speed: f64, heading: f64) -> Vec<f64> {
    let r = |v: f64| rounded(v, 4);
    match model {
        "single_integrator" => vec![r(x), r(y)],
        "unicycle" | "bicycle" => vec![r(x), r(y), r(heading), r(speed)],
        _ => vec![r(x), r(y), r(speed * heading.cos()), r(speed * heading.sin())],
    }
}

/// A random but valid scenario (seeded): 2-20 planar agents of a random
/// model, a random formation around a virtual leader's target, a random
/// graph in which every agent is reached from the leader (each agent
/// receives from the leader or from an earlier agent, plus up to two more
/// edges), 0-8 circular obstacles between the starts and the targets,
/// phi in (0, 1], Tp 2-10, gamma in [0, 1), inter-agent avoidance between
/// neighbours; agents at rest.
pub fn random(seed: u64) -> Scenario {
    random_with(seed, &RandomOptions::default())
}

/// [`random`] with a chosen model and, optionally, moving starts.
pub fn random_with(seed: u64, options: &RandomOptions) -> Scenario {
    let mut rng = Rng::new(seed);
    let pick = |rng: &mut Rng, n: usize| ((rng.uniform(0.0, 1.0) * n as f64) as usize).min(n - 1);
    let n = 2 + pick(&mut rng, 19);
    let drawn = RANDOM_MODELS[pick(&mut rng, RANDOM_MODELS.len())];
    let model = options.model.as_deref().unwrap_or(drawn);
    let tp = 2 + pick(&mut rng, 9);
    let gamma = rng.uniform(0.0, 0.99);
    // Starts on a grid (spacing 1) around (-6, -6); targets on a random
    // formation (spacing >= 1) around (6, 6).
    let cols = (n as f64).sqrt().ceil() as usize;
    let start = |i: usize| (-6.0 + (i % cols) as f64 * 1.2, -6.0 + (i / cols) as f64 * 1.2);
    let spread = rng.uniform(1.0, 1.6);
    let formation: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let radius = spread * n as f64 / std::f64::consts::TAU + 0.5;
            (radius * a.cos(), radius * a.sin())
        })
        .collect();
    let center = (6.0, 6.0);
    let rest = |p: (f64, f64)| planar_state(model, p, 0.0, 0.0);
    let Planar {
        bound,
        k,
        params,
        input,
    } = planar(model);
    let defaults = AgentSpec {
        model: Some(spanned(model.into())),
        params: Some(spanned(params)),
        state_min: Some(spanned(bound.iter().map(|b| -b).collect())),
        state_max: Some(spanned(bound)),
        input_min: Some(spanned(vec![-input; 2])),
        input_max: Some(spanned(vec![input; 2])),
        k: Some(spanned(k)),
        ..AgentSpec::default()
    };
    let avoidance = AvoidanceSpec {
        distance: spanned(0.3),
        phi: spanned(rounded(rng.uniform(0.05, 1.0), 3)),
        barrier: None,
        margin: (options.margin > 0.0).then(|| spanned(options.margin)),
        encounters: options.encounters.map(|n| spanned(n as i64)),
    };
    // Obstacles on the way: around the segment from the starts to the targets.
    let obstacles = pick(&mut rng, 9);
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < obstacles && attempts < 1000 {
        attempts += 1;
        let along = rng.uniform(0.25, 0.75);
        let (cx, cy) = (
            -6.0 + 12.0 * along + rng.uniform(-2.0, 2.0),
            -6.0 + 12.0 * along + rng.uniform(-2.0, 2.0),
        );
        let r = rng.uniform(0.2, 0.8);
        let clear_of = |(x, y): (f64, f64), margin: f64| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > r + margin;
        let ok = placed.iter().all(|&(x, y, q)| clear_of((x, y), q + 0.6))
            && (0..n).all(|i| {
                clear_of(start(i), 0.6) && clear_of((center.0 + formation[i].0, center.1 + formation[i].1), 0.6)
            });
        if ok {
            placed.push((cx, cy, r));
        }
    }
    let phis: Vec<f64> = (0..n).map(|_| rounded(rng.uniform(0.05, 1.0), 3)).collect();
    let leader = LeaderSpec {
        name: spanned("L".into()),
        state: Some(spanned(rest(center))),
        waypoints: None,
    };
    let offset = |i: usize, j: Option<usize>| -> (f64, f64) {
        let (fx, fy) = formation[i];
        match j {
            None => (fx, fy),
            Some(j) => (fx - formation[j].0, fy - formation[j].1),
        }
    };
    let mut pairs: Vec<(Option<usize>, usize)> = Vec::new();
    for i in 0..n {
        // A spanning structure from the leader: the first agent, and each
        // later one with some probability, hear the leader; the others an earlier agent.
        let first = if i == 0 || rng.uniform(0.0, 1.0) < 0.3 {
            None
        } else {
            Some(pick(&mut rng, i))
        };
        pairs.push((first, i));
        for _ in 0..pick(&mut rng, 3) {
            let j = pick(&mut rng, n);
            if j != i && !pairs.contains(&(Some(j), i)) {
                pairs.push((Some(j), i));
            }
        }
    }
    // Moving starts: a speed and a heading towards the agent's target.
    let motion: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            if !options.moving {
                return (0.0, 0.0);
            }
            let (sx, sy) = start(i);
            let target = (center.0 + formation[i].0, center.1 + formation[i].1);
            let heading = (target.1 - sy).atan2(target.0 - sx) + rng.uniform(-0.5, 0.5);
            (rng.uniform(0.0, 2.0), heading)
        })
        .collect();
    let scenario = |slowdown: f64| {
        let agents = (0..n).map(|i| AgentSpec {
            phi: Some(spanned(PhiSpec::Same(phis[i]))),
            ..agent(
                &format!("a{i}"),
                planar_state(model, start(i), motion[i].0 * slowdown, motion[i].1),
            )
        });
        let edges = pairs.iter().map(|&(from, to)| {
            let name = from.map_or("L".to_string(), |j| format!("a{j}"));
            edge(&name, &format!("a{to}"), rest(offset(to, from)))
        });
        Scenario {
            name: Some(spanned(format!("random-{seed}"))),
            delta: spanned(0.1),
            steps: spanned(150),
            controller: spanned(controller(tp, rounded(gamma, 4))),
            defaults: Some(spanned(defaults.clone())),
            agents: spanned(all(agents)),
            leaders: all([leader.clone()]),
            edges: all(edges),
            obstacles: all(placed.iter().enumerate().map(|(k, &o)| circle(k, o))),
            avoidance: Some(spanned(avoidance.clone())),
        }
    };
    let catalog = crate::Catalog::built_in();
    let steps = dsmpc_runtime::IterationSettings::default().backup_steps;
    let valid = |s: f64| {
        crate::build_scenario(scenario(s), "random", &catalog)
            .is_ok_and(|p| dsmpc_runtime::unviable_starts(&p, steps).is_empty())
    };
    let slowdown = std::iter::successors(Some(1.0), |s| Some(s * 0.5))
        .take(8)
        .find(|&s| valid(s))
        .unwrap_or(0.0);
    scenario(slowdown)
}
