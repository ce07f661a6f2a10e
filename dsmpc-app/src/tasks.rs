//! Formation tasks, the same for every model: the measure of whether
//! formations arrive (`docs/reliability.md#formation-tasks`). A seed gives
//! 3-8 robots in one or two columns, 10-12 m to travel along x to their
//! places behind a leader at rest, 1-5 disks on the way, starts at up to
//! 0.6 m/s, and Tp 6-10; every model gets the same starts, places, disks,
//! speed limit (1.5 m/s) and acceleration limit (1 m/s^2), with the zoo's
//! weights and gains. Each column is a chain: its first robot follows the
//! leader, every other robot the one ahead of it (and, in the second
//! column, the robot beside it).

use crate::generate::{agent, edge};
use crate::scenario::schema::{spanned, LeaderSpec, PlantSpec, Scenario};
use crate::zoo::{avoidance, kit, scenario, ZOO_MODELS};
use dsmpc_runtime::DisturbanceKind;
use dsmpc_runtime::Rng;
use std::collections::BTreeMap;

/// The speed limit (m/s) and acceleration limit (m/s^2) of every model.
const SPEED: f64 = 1.5;
const ACCELERATION: f64 = 1.0;
/// Rows and columns of the formation are this far apart (m).
const SPACING: f64 = 1.0;

/// A model's state and input bounds (upper; the lower are their negatives)
/// that give it [`SPEED`] and [`ACCELERATION`]: per axis for the
/// holonomic models, along the heading for the unicycle and the bicycle
/// (turn rate within 2 rad/s, steering within 0.5 rad), the speed itself
/// for the single integrator, and jerk within 3 for the 3-D point mass
/// (whose acceleration is a state).
pub(crate) fn limits(model: &str) -> (Vec<f64>, Vec<f64>) {
    let inf = f64::INFINITY;
    match model {
        "single_integrator" => (vec![inf; 2], vec![SPEED; 2]),
        "unicycle" => (vec![inf, inf, inf, SPEED], vec![2.0, ACCELERATION]),
        "bicycle" => (vec![inf, inf, inf, SPEED], vec![0.5, ACCELERATION]),
        "point_mass_3d" => {
            let bound = [[inf; 3], [SPEED; 3], [ACCELERATION; 3]].concat();
            (bound, vec![3.0; 3])
        }
        _ => (vec![inf, inf, SPEED, SPEED], vec![ACCELERATION; 2]),
    }
}

/// The formation task of `seed` for `model` (one of the zoo's), at horizon
/// `tp` (`None`: drawn from the seed, 6-10). Everything but the model and
/// the horizon is drawn from the seed alone, so the tasks of one seed
/// differ only in the vehicles.
pub fn formation_task(seed: u64, model: &str, tp: Option<usize>) -> Result<Scenario, String> {
    let model = *ZOO_MODELS
        .iter()
        .find(|m| **m == model)
        .ok_or_else(|| format!("`{model}` is not a built-in model ({})", ZOO_MODELS.join(", ")))?;
    let mut rng = Rng::new(seed);
    let pick = |rng: &mut Rng, lo: usize, hi: usize| {
        lo + ((rng.uniform(0.0, 1.0) * (hi - lo + 1) as f64) as usize).min(hi - lo)
    };
    let n = pick(&mut rng, 3, 8);
    let cols = if n >= 4 { pick(&mut rng, 1, 2) } else { 1 };
    let drawn_tp = pick(&mut rng, 6, 10);
    let travel = rng.uniform(10.0, 12.0);
    // Robot i in column i % cols, row i / cols; places relative to the leader.
    let place = |i: usize| {
        let (row, col) = ((i / cols) as f64, (i % cols) as f64);
        // (+ 0.0: the first row at x = 0, not -0.)
        (-row * SPACING + 0.0, (col - (cols as f64 - 1.0) / 2.0) * SPACING)
    };
    let starts: Vec<(f64, f64)> = (0..n).map(|i| (place(i).0 - travel, place(i).1)).collect();
    let speeds: Vec<f64> = (0..n).map(|_| rng.uniform(0.0, 0.6)).collect();
    // Disks on the way, clear of each other (a robot passes between two),
    // of the starts and of the places.
    let disks = pick(&mut rng, 1, 5);
    let (y_lo, y_hi) = (place(0).1 - 0.8, place(cols - 1).1 + 0.8);
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for _ in 0..1000 {
        if placed.len() == disks {
            break;
        }
        let (cx, cy, r) = (
            rng.uniform(-travel + 2.0, -2.0),
            rng.uniform(y_lo, y_hi),
            rng.uniform(0.2, 0.5),
        );
        let apart = |(x, y): (f64, f64), gap: f64| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > r + gap;
        let clear = placed.iter().all(|&(x, y, q)| apart((x, y), q + 1.0))
            && (0..n).all(|i| apart(starts[i], 0.8) && apart(place(i), 0.8));
        if clear {
            placed.push((cx, cy, r));
        }
    }
    let kit = kit(model);
    let (state_bound, input_bound) = limits(model);
    let mut defaults = kit.defaults(false);
    defaults.state_min = Some(spanned(state_bound.iter().map(|b| -b).collect()));
    defaults.state_max = Some(spanned(state_bound));
    defaults.input_min = Some(spanned(input_bound.iter().map(|b| -b).collect()));
    defaults.input_max = Some(spanned(input_bound));
    let tp = tp.unwrap_or(drawn_tp);
    let mut s = scenario(format!("task-{seed}-{model}"), tp, 400, defaults);
    let name = |i: usize| format!("a{i}");
    let start = |i: usize| kit.state((round(starts[i].0), round(starts[i].1)), round(speeds[i]));
    s.agents = spanned((0..n).map(|i| spanned(agent(&name(i), start(i)))).collect());
    s.leaders = vec![spanned(LeaderSpec {
        name: spanned("L".into()),
        state: Some(spanned(kit.state((0.0, 0.0), 0.0))),
        waypoints: None,
    })];
    let offset = |i: usize, j: usize| kit.state((place(i).0 - place(j).0, place(i).1 - place(j).1), 0.0);
    let mut edges = Vec::new();
    for i in 0..n {
        if i < cols {
            edges.push(edge("L", &name(i), kit.state(place(i), 0.0)));
        } else {
            edges.push(edge(&name(i - cols), &name(i), offset(i, i - cols)));
        }
        if i % cols == 1 {
            edges.push(edge(&name(i - 1), &name(i), offset(i, i - 1)));
        }
    }
    s.edges = edges.into_iter().map(spanned).collect();
    s.obstacles = (placed.iter().enumerate())
        .map(|(k, &(x, y, r))| spanned(kit.disk(&format!("o{k}"), round(x), round(y), round(r))))
        .collect();
    s.avoidance = Some(spanned(avoidance()));
    Ok(s)
}

/// The world of the in-the-loop targets (`docs/reliability.md#in-a-world`)
/// for an agent of `model`: input gains 10 % off (0.9, 1.1, 0.9, ...), the
/// paper vehicle's drag and the bicycle's wheelbase 10 % off, a disturbance
/// of 5 mm per step in position and 2 cm/s in velocity (`kind`; the plant's
/// `excess` times that), and 1 cm of noise on the position, seeded: the
/// `[defaults.plant]` of task `s`.
pub fn put_in_world(
    s: &mut Scenario,
    model: &str,
    kind: DisturbanceKind,
    excess: f64,
    seed: u64,
) -> Result<(), String> {
    let catalog = crate::Catalog::built_in();
    let m = catalog
        .model(model)
        .ok_or_else(|| format!("`{model}` is not a built-in model ({})", ZOO_MODELS.join(", ")))?;
    let position = m.position();
    let per_state = |in_position: f64, in_velocity: f64| -> Vec<f64> {
        (m.state_names().iter().enumerate())
            .map(|(k, name)| match () {
                _ if position.contains(&k) => in_position,
                _ if name.starts_with('v') => in_velocity,
                _ => 0.0,
            })
            .collect()
    };
    let params: BTreeMap<String, f64> = (crate::generate::model_params(model).into_iter())
        .map(|(name, value)| (name, round(value * 1.1)))
        .collect();
    let plant = PlantSpec {
        params: (!params.is_empty()).then_some(params),
        input_gain: Some((0..m.nu()).map(|j| if j % 2 == 0 { 0.9 } else { 1.1 }).collect()),
        disturbance: Some(per_state(0.005, 0.02)),
        disturbance_kind: Some(kind.name().to_string()),
        excess: (excess != 1.0).then_some(excess),
        noise: Some(per_state(0.01, 0.0)),
        lag: None,
        delay: None,
        seed: Some(seed as i64),
    };
    if let Some(defaults) = s.defaults.as_mut() {
        defaults.get_mut().plant = Some(spanned(plant));
    }
    Ok(())
}

/// 4 decimals, as the files write them.
fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}
