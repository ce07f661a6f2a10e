//! Run outputs: `metrics.json`, `trajectory.csv`, the run's figure and its replay page.

use crate::plot::run_figure;
use crate::replay::write_replay;
use dsmpc_runtime::{run_controller, BarrierUse, Method, Metrics, Problem, Run, RunSettings, VehicleModel};
use std::fmt::Write as _;
use std::io;
use std::path::Path;

/// Runs `controller` on `problem` and writes into the directory `out` (made
/// if missing) `metrics.json`, `trajectory.csv`, `run.svg` and
/// `replay.html`: what `dsmpc run`, the zoo and the examples leave behind.
pub fn run_and_write(
    problem: &Problem,
    controller: Method,
    settings: &RunSettings,
    out: &Path,
) -> io::Result<(Run, Metrics)> {
    let run = run_controller(problem, controller, settings);
    let metrics = Metrics::for_controller(problem, &run, controller);
    write_run(problem, &run, &metrics, out)?;
    Ok((run, metrics))
}

/// Writes a run's `metrics.json`, `trajectory.csv`, `run.svg` and
/// `replay.html` into the directory `out` (made if missing).
pub fn write_run(problem: &Problem, run: &Run, metrics: &Metrics, out: &Path) -> io::Result<()> {
    let at = |e: io::Error| io::Error::new(e.kind(), format!("{}: {e}", out.display()));
    std::fs::create_dir_all(out).map_err(at)?;
    write_metrics(&out.join("metrics.json"), metrics).map_err(at)?;
    write_trajectory(&out.join("trajectory.csv"), problem, run).map_err(at)?;
    let title = format!("{}: {}", problem.name(), metrics.summary());
    run_figure(&out.join("run.svg"), problem, run, &title).map_err(|e| at(io::Error::other(e.to_string())))?;
    write_replay(&out.join("replay.html"), problem, run, metrics).map_err(at)
}

/// Writes the metrics as one pretty-printed JSON object.
pub fn write_metrics(path: &Path, metrics: &Metrics) -> io::Result<()> {
    let json = serde_json::to_string_pretty(metrics).map_err(io::Error::other)?;
    std::fs::write(path, json + "\n")
}

/// Writes one row per step and agent: state, applied input and psi_0..psi_m
/// of every barrier, every row with every column of the header. States and
/// inputs have a column group per model of the team, in order of first
/// appearance, named as the model names them when the team has one model
/// and `<model>.<name>` when it has several (`<module path>.<name>` for
/// models of one name; an agent leaves the other models' groups empty).
/// Obstacle barriers have a column group per obstacle with as many levels
/// as its highest relative degree needs
/// (empty for agents that do not avoid it, or whose barrier has fewer);
/// inter-agent avoidance barriers have groups `avoid<k>` with the
/// neighbour's name. The final state (no input) is the last row of each
/// agent.
pub fn write_trajectory(path: &Path, problem: &Problem, run: &Run) -> io::Result<()> {
    let levels_of = |b: &BarrierUse| b.barrier.relative_degree() + 1;
    let level_count = |label: &str| {
        (problem.agents().iter().flat_map(|a| &a.barriers))
            .filter(|b| b.label == label)
            .map(levels_of)
            .max()
            .unwrap_or(0)
    };
    let obstacles: Vec<(String, usize)> = problem
        .obstacles()
        .iter()
        .map(|o| (o.name.clone(), level_count(&o.name)))
        .filter(|(_, n)| *n > 0)
        .collect();
    let avoid_levels: Vec<usize> = {
        let mut levels = Vec::new();
        for a in problem.agents() {
            for (k, b) in a.barriers.iter().filter(|b| b.neighbour.is_some()).enumerate() {
                if levels.len() <= k {
                    levels.push(0);
                }
                levels[k] = levels[k].max(levels_of(b));
            }
        }
        levels
    };
    let mut models: Vec<&dyn VehicleModel> = Vec::new();
    for a in problem.agents() {
        if !models.iter().any(|m| m.id() == a.model.id()) {
            models.push(a.model);
        }
    }
    let mut out = String::from("step,agent");
    for m in &models {
        let prefix = match models.len() {
            1 => String::new(),
            _ if models.iter().filter(|o| o.name() == m.name()).count() > 1 => format!("{}.", m.module_path()),
            _ => format!("{}.", m.name()),
        };
        for s in m.state_names().iter().chain(m.input_names()) {
            let _ = write!(out, ",{prefix}{s}");
        }
    }
    for (name, levels) in &obstacles {
        (0..*levels).for_each(|l| {
            let _ = write!(out, ",{name}_psi{l}");
        });
    }
    for (k, levels) in avoid_levels.iter().enumerate() {
        let _ = write!(out, ",avoid{k}_agent");
        (0..*levels).for_each(|l| {
            let _ = write!(out, ",avoid{k}_psi{l}");
        });
    }
    out.push('\n');
    for (t, states) in run.states.iter().enumerate() {
        for (i, a) in problem.agents().iter().enumerate() {
            let _ = write!(out, "{t},{}", a.name);
            for m in &models {
                if m.id() != a.model.id() {
                    (0..m.state_names().len() + m.input_names().len()).for_each(|_| out.push(','));
                    continue;
                }
                for v in &states[i] {
                    let _ = write!(out, ",{v}");
                }
                match run.inputs.get(t) {
                    Some(inputs) => inputs[i].iter().for_each(|v| {
                        let _ = write!(out, ",{v}");
                    }),
                    None => (0..a.nu()).for_each(|_| out.push(',')),
                }
            }
            let values = run.barrier_values.get(t).map(|v| &v[i]);
            let cells = |out: &mut String, psi: Option<&Vec<f64>>, levels: usize| {
                for l in 0..levels {
                    match psi.and_then(|p| p.get(l)) {
                        Some(v) => {
                            let _ = write!(out, ",{v}");
                        }
                        None => out.push(','),
                    }
                }
            };
            for (name, levels) in &obstacles {
                let psi = a
                    .barriers
                    .iter()
                    .position(|b| &b.label == name)
                    .and_then(|j| values.and_then(|v| v.get(j)));
                cells(&mut out, psi, *levels);
            }
            let avoid: Vec<usize> = (0..a.barriers.len())
                .filter(|&j| a.barriers[j].neighbour.is_some())
                .collect();
            for (k, levels) in avoid_levels.iter().enumerate() {
                let name = avoid
                    .get(k)
                    .and_then(|&j| a.barriers[j].neighbour.map(|n| problem.agents()[n.agent].name.as_str()));
                let _ = write!(out, ",{}", name.unwrap_or(""));
                cells(
                    &mut out,
                    avoid.get(k).and_then(|&j| values.and_then(|v| v.get(j))),
                    *levels,
                );
            }
            out.push('\n');
        }
    }
    std::fs::write(path, out)
}
