//! The scenario zoo: every built-in model off the paper's scenario, in two
//! settings each, and the table of how DSMPC fares on them.
//!
//! `formation`: four agents starting in motion (where the model has a
//! velocity), with wide input bounds, non-unit weights and inter-agent
//! avoidance, pass an obstacle field into a square behind a leader.
//! `detour`: one agent at rest, tight input bounds, Tp 12, its target right
//! behind a disk it must go around. `dsmpc gen zoo --out scenarios/zoo`
//! writes the files; `dsmpc zoo --out DIR` runs every file of a directory.

use crate::generate::{agent, edge};
use crate::replay::{write_index, IndexEntry};
use crate::scenario::schema::{
    spanned, AgentSpec, AvoidanceSpec, ControllerSpec, LeaderSpec, MatrixSpec, ObstacleSpec, PhiSpec, Scenario,
};
use crate::{load_scenario, run_and_write, Catalog};
use dsmpc_runtime::{Method, Metrics, Problem, RunSettings};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io;
use std::path::Path;

/// The built-in models, each with the zoo's settings for it.
pub const ZOO_MODELS: [&str; 6] = [
    "paper_vehicle",
    "double_integrator",
    "unicycle",
    "bicycle",
    "point_mass_3d",
    "single_integrator",
];

/// A model's settings: bounds, gain, weights, and its state from a planar
/// position, a speed and a heading.
pub(crate) struct Kit {
    model: &'static str,
    state_bound: Vec<f64>,
    input_wide: Vec<f64>,
    input_tight: Vec<f64>,
    k: Vec<Vec<f64>>,
    q: Vec<f64>,
    /// Input weights with the tight bounds.
    r: Vec<f64>,
    /// Input weights with the wide bounds.
    r_wide: Vec<f64>,
    params: BTreeMap<String, f64>,
    spatial: bool,
}

pub(crate) fn kit(model: &'static str) -> Kit {
    let inf = f64::INFINITY;
    let planar_k = vec![vec![1.0, 0.0, 1.5, 0.0], vec![0.0, 1.0, 0.0, 1.5]];
    let (state_bound, input_wide, input_tight, k, q, r) = match model {
        "single_integrator" => (
            vec![inf, inf],
            vec![2.0, 2.0],
            vec![0.5, 0.5],
            vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            vec![2.0, 2.0],
            vec![1.0, 1.0],
        ),
        "unicycle" => (
            vec![inf, inf, inf, 2.0],
            vec![2.0, 2.0],
            vec![1.0, 0.5],
            vec![vec![0.0, 0.0, 1.0, 0.0], vec![0.5, 0.5, 0.0, 1.0]],
            vec![1.0, 1.0, 0.05, 0.2],
            vec![0.5, 0.5],
        ),
        // Steering within 0.5 rad (29 degrees) either way.
        "bicycle" => (
            vec![inf, inf, inf, 2.0],
            vec![0.5, 2.0],
            vec![0.5, 0.5],
            vec![vec![0.0, 0.0, 1.0, 0.0], vec![0.5, 0.5, 0.0, 1.0]],
            vec![1.0, 1.0, 0.05, 0.2],
            vec![0.5, 0.5],
        ),
        "point_mass_3d" => {
            let mut k = vec![vec![0.0; 9]; 3];
            for (axis, row) in k.iter_mut().enumerate() {
                (row[axis], row[3 + axis], row[6 + axis]) = (1.0, 3.0, 3.0);
            }
            (
                vec![inf, inf, inf, 2.0, 2.0, 2.0, 1.5, 1.5, 1.5],
                vec![3.0; 3],
                vec![1.0; 3],
                k,
                vec![1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1],
                vec![0.5; 3],
            )
        }
        _ => (
            vec![inf, inf, 2.0, 2.0],
            vec![2.0, 2.0],
            vec![0.5, 0.5],
            planar_k,
            vec![2.0, 2.0, 0.5, 0.5],
            vec![0.5, 0.5],
        ),
    };
    // A unicycle corrects a sideways error only by steering while it drives.
    // The formation's places lie beside the approach lines, and at a turn-rate
    // weight of 0.5 that steering does not pay: the vehicles end 0.09-0.23 m
    // beside their places, a stall of the quadratic cost
    // (`controllers/detour.rs`). The detour's target lies on its approach line.
    let r_wide = match model {
        "unicycle" => vec![0.1, 0.5],
        _ => r.clone(),
    };
    let params = crate::generate::model_params(model);
    Kit {
        model,
        state_bound,
        input_wide,
        input_tight,
        k,
        q,
        r,
        r_wide,
        params,
        spatial: model == "point_mass_3d",
    }
}

impl Kit {
    /// The state at (x, y) (z = 0) moving with `speed` along the x axis.
    pub(crate) fn state(&self, at: (f64, f64), speed: f64) -> Vec<f64> {
        self.pose(at, 0.0, speed)
    }

    /// The state at (x, y) (z = 0) heading `heading` (rad from the x axis),
    /// moving with `speed` along it.
    pub(crate) fn pose(&self, (x, y): (f64, f64), heading: f64, speed: f64) -> Vec<f64> {
        let (vx, vy) = (speed * heading.cos() + 0.0, speed * heading.sin() + 0.0);
        match self.model {
            "single_integrator" => vec![x, y],
            "unicycle" | "bicycle" => vec![x, y, heading, speed],
            "point_mass_3d" => vec![x, y, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0],
            _ => vec![x, y, vx, vy],
        }
    }

    pub(crate) fn defaults(&self, tight: bool) -> AgentSpec {
        let (input, r) = match tight {
            true => (&self.input_tight, &self.r),
            false => (&self.input_wide, &self.r_wide),
        };
        AgentSpec {
            model: Some(spanned(self.model.into())),
            params: Some(spanned(self.params.clone())),
            state_min: Some(spanned(self.state_bound.iter().map(|b| -b).collect())),
            state_max: Some(spanned(self.state_bound.clone())),
            input_min: Some(spanned(input.iter().map(|b| -b).collect())),
            input_max: Some(spanned(input.clone())),
            q: Some(spanned(MatrixSpec::Diagonal(self.q.clone()))),
            r: Some(spanned(MatrixSpec::Diagonal(r.clone()))),
            k: Some(spanned(self.k.clone())),
            phi: Some(spanned(PhiSpec::Same(0.4))),
            ..AgentSpec::default()
        }
    }

    /// A disk (a ball in 3-D, centred in the plane z = 0).
    pub(crate) fn disk(&self, name: &str, cx: f64, cy: f64, r: f64) -> ObstacleSpec {
        let mut params = BTreeMap::from([("cx".to_string(), cx), ("cy".to_string(), cy), ("r".to_string(), r)]);
        if self.spatial {
            params.insert("cz".into(), 0.0);
        }
        ObstacleSpec {
            name: spanned(name.into()),
            barrier: spanned("circle".into()),
            params: spanned(params),
        }
    }
}

pub(crate) fn scenario(name: String, tp: usize, steps: usize, defaults: AgentSpec) -> Scenario {
    Scenario {
        name: Some(spanned(name)),
        delta: spanned(0.1),
        steps: spanned(steps as i64),
        controller: spanned(ControllerSpec {
            tp: spanned(tp as i64),
            gamma: spanned(0.5),
            lambda: spanned(0.9),
        }),
        defaults: Some(spanned(defaults)),
        agents: spanned(Vec::new()),
        leaders: Vec::new(),
        edges: Vec::new(),
        obstacles: Vec::new(),
        avoidance: None,
    }
}

/// Four agents in motion through three obstacles into a square, avoiding each other.
fn formation(kit: &Kit) -> Scenario {
    let tp = if kit.spatial { 12 } else { 8 };
    let mut s = scenario(format!("{}-formation", kit.model), tp, 250, kit.defaults(false));
    let names = ["a0", "a1", "a2", "a3"];
    let starts = [(-4.0, 1.2), (-4.0, 0.4), (-4.0, -0.4), (-4.0, -1.2)];
    let corners = [(0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)];
    s.agents = spanned(
        (names.iter().zip(starts))
            .map(|(n, p)| spanned(agent(n, kit.state(p, 0.6))))
            .collect(),
    );
    s.leaders = vec![spanned(LeaderSpec {
        name: spanned("L".into()),
        state: Some(spanned(kit.state((5.0, 0.0), 0.0))),
        waypoints: None,
    })];
    let mut edges = Vec::new();
    for (i, n) in names.iter().enumerate() {
        edges.push(edge("L", n, kit.state(corners[i], 0.0)));
        if i > 0 {
            let (dx, dy) = (corners[i].0 - corners[i - 1].0, corners[i].1 - corners[i - 1].1);
            edges.push(edge(names[i - 1], n, kit.state((dx, dy), 0.0)));
        }
    }
    s.edges = edges.into_iter().map(spanned).collect();
    s.obstacles = [("o0", 0.0, 0.9, 0.45), ("o1", 0.3, -1.0, 0.4), ("o2", 2.5, 0.1, 0.35)]
        .iter()
        .map(|&(n, x, y, r)| spanned(kit.disk(n, x, y, r)))
        .collect();
    s.avoidance = Some(spanned(avoidance()));
    s
}

/// The zoo's inter-agent avoidance: 0.3 m, gain 0.5, the defaults otherwise.
pub(crate) fn avoidance() -> AvoidanceSpec {
    AvoidanceSpec {
        distance: spanned(0.3),
        phi: spanned(0.5),
        barrier: None,
        margin: None,
        encounters: None,
    }
}

/// One agent at rest, tight inputs, its target right behind a disk.
fn detour(kit: &Kit) -> Scenario {
    let mut s = scenario(format!("{}-detour", kit.model), 12, 200, kit.defaults(true));
    s.agents = spanned(vec![spanned(agent("a0", kit.state((-4.0, 0.1), 0.0)))]);
    s.leaders = vec![spanned(LeaderSpec {
        name: spanned("target".into()),
        state: Some(spanned(kit.state((4.0, 0.0), 0.0))),
        waypoints: None,
    })];
    s.edges = vec![spanned(edge("target", "a0", kit.state((0.0, 0.0), 0.0)))];
    s.obstacles = vec![spanned(kit.disk("disk", 0.0, 0.0, 0.6))];
    s
}

/// Every zoo scenario with its file name.
pub fn zoo_scenarios() -> Vec<(String, Scenario)> {
    ZOO_MODELS
        .iter()
        .flat_map(|&m| {
            let kit = kit(m);
            [formation(&kit), detour(&kit)]
        })
        .map(|s| {
            let name = s.name.as_ref().map_or_else(String::new, |n| n.get_ref().clone());
            (format!("{name}.toml"), s)
        })
        .collect()
}

/// One row of the zoo's table.
#[derive(Clone, Debug, Serialize)]
pub struct ZooRow {
    /// The scenario's file name.
    pub scenario: String,
    /// Its metrics (status, infeasible step and cause, min d, deadlocks,
    /// converged step, solves and interior-point iterations).
    pub metrics: Metrics,
    /// Median wall time of one agent's step (ms).
    pub agent_step_median_ms: Option<f64>,
}

/// Runs DSMPC with `settings` on every `*.toml` of `dir` (in name order),
/// writes each run's records into `out/<stem>/`, the table into
/// `out/zoo.json` and `out/zoo.md`, and `out/index.html` (the replays).
/// `prepare` is applied to every problem loaded (the command line's
/// `--neighbours-only`).
pub fn run_zoo(
    dir: &Path,
    out: &Path,
    catalog: &Catalog,
    settings: &RunSettings,
    prepare: &dyn Fn(Problem) -> Problem,
) -> io::Result<Vec<ZooRow>> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut rows = Vec::new();
    for path in files {
        let problem = prepare(load_scenario(&path, catalog).map_err(io::Error::other)?);
        let stem = path
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let (run, metrics) = run_and_write(&problem, Method::Dsmpc, settings, &out.join(&stem))?;
        let mut steps: Vec<f64> = run.solve_times.iter().flatten().copied().collect();
        steps.sort_by(f64::total_cmp);
        rows.push(ZooRow {
            scenario: stem,
            metrics,
            agent_step_median_ms: (!steps.is_empty()).then(|| steps[steps.len() / 2] * 1e3),
        });
        // Interrupted: the table holds the scenarios run so far, the last one marked.
        if settings.cancel.is_cancelled() {
            break;
        }
    }
    let json = serde_json::to_string_pretty(&rows).map_err(io::Error::other)?;
    std::fs::write(out.join("zoo.json"), json + "\n")?;
    std::fs::write(out.join("zoo.md"), markdown(&rows))?;
    let entries: Vec<IndexEntry> = (rows.iter())
        .map(|r| IndexEntry {
            href: format!("{}/replay.html", r.scenario),
            name: r.scenario.clone(),
            summary: r.metrics.summary(),
        })
        .collect();
    write_index(&out.join("index.html"), "Scenario zoo", &entries)?;
    Ok(rows)
}

/// The table as markdown.
pub fn markdown(rows: &[ZooRow]) -> String {
    let f = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
    let mut s = String::from(
        "| scenario | Tp | status | infeasible at | cause | solves / step | IPM it. / solve | agent step (ms) | min d | deadlocks | converged at |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let m = &r.metrics;
        let deadlocks = match m.deadlocks.first() {
            None => "0".to_string(),
            Some(d) => format!("{} (first: agent {} from step {})", m.deadlocks.len(), d.agent, d.step),
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scenario,
            m.tp.map_or("-".into(), |t| t.to_string()),
            m.status,
            m.infeasible_step.map_or("-".into(), |t| t.to_string()),
            m.infeasible_cause.as_ref().map_or("-".into(), |c| c.to_string()),
            f(m.solves_mean, 2),
            f(m.ipm_iterations_mean, 1),
            f(r.agent_step_median_ms, 2),
            f(m.min_d, 3),
            deadlocks,
            m.converged_step.map_or("-".into(), |t| t.to_string()),
        );
    }
    s
}
