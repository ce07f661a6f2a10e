//! Figures in the style of the paper's Fig. 4 (SVG, with plotters): the plane
//! with the obstacles, each agent's path, start and target markers and
//! formation snapshots; beside it the minimum barrier value and the formation
//! error over time.

use dsmpc_runtime::Run;
use dsmpc_runtime::{Node, Problem, Shape};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Seconds between formation snapshots.
const SNAPSHOT_EVERY_S: f64 = 5.0;

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// Planar position (px, py) of agent i at step t.
fn position(problem: &Problem, run: &Run, i: usize, t: usize) -> (f64, f64) {
    let idx = problem.agents()[i].position_indices();
    let x = &run.states[t][i];
    (x[idx[0]], x[idx.get(1).copied().unwrap_or(idx[0])])
}

/// Where each agent should end up: a leader's final reference plus offset,
/// propagated along agent-to-agent edges (None where the graph does not say).
pub fn targets(problem: &Problem) -> Vec<Option<(f64, f64)>> {
    let n = problem.agents().len();
    let mut target: Vec<Option<Vec<f64>>> = vec![None; n];
    for _ in 0..n {
        for e in problem.edges() {
            if target[e.to].is_some() {
                continue;
            }
            let source = match e.from {
                Node::Leader(l) => Some(
                    problem.leaders()[l]
                        .reference
                        .at(problem.steps() as f64 * problem.delta()),
                ),
                Node::Agent(j) => target[j].clone(),
            };
            target[e.to] = source.map(|s| s.iter().zip(&e.offset).map(|(a, d)| a + d).collect());
        }
    }
    target
        .into_iter()
        .enumerate()
        .map(|(i, t)| {
            let idx = problem.agents()[i].position_indices();
            t.map(|t| (t[idx[0]], t[idx.get(1).copied().unwrap_or(idx[0])]))
        })
        .collect()
}

fn bounds(problem: &Problem, run: &Run) -> ((f64, f64), (f64, f64)) {
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for t in 0..run.states.len() {
        for i in 0..problem.agents().len() {
            let (x, y) = position(problem, run, i, t);
            xs.push(x);
            ys.push(y);
        }
    }
    for o in problem.obstacles() {
        if let Some(Shape::Circle { center, radius }) = &o.shape {
            xs.extend([center[0] - radius, center[0] + radius]);
            ys.extend([center[1] - radius, center[1] + radius]);
        }
    }
    for (x, y) in targets(problem).into_iter().flatten() {
        xs.push(x);
        ys.push(y);
    }
    let range = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        (lo, hi)
    };
    let ((x0, x1), (y0, y1)) = (range(&xs), range(&ys));
    // Equal scales: pad the shorter side.
    let span = (x1 - x0).max(y1 - y0).max(1e-6) * 1.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    ((cx - span / 2.0, cx + span / 2.0), (cy - span / 2.0, cy + span / 2.0))
}

/// The plane: obstacles, paths, start and target markers, formation snapshots.
/// The name of the first agent's position state `k`.
fn axis(problem: &Problem, k: usize) -> &'static str {
    let a = &problem.agents()[0];
    a.model.state_names()[a.position_indices()[k]]
}

fn draw_plane(area: &DrawingArea<SVGBackend, Shift>, problem: &Problem, run: &Run, title: &str) -> PlotResult {
    let ((x0, x1), (y0, y1)) = bounds(problem, run);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(axis(problem, 0))
        .y_desc(axis(problem, 1))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for o in problem.obstacles() {
        if let Some(Shape::Circle { center, radius }) = &o.shape {
            let ring: Vec<(f64, f64)> = (0..=72)
                .map(|k| {
                    let a = k as f64 / 72.0 * std::f64::consts::TAU;
                    (center[0] + radius * a.cos(), center[1] + radius * a.sin())
                })
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(ring, BLACK.mix(0.25).filled())))?
                .label(o.name.clone())
                .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], BLACK.mix(0.25).filled()));
        }
    }
    let snapshot = ((SNAPSHOT_EVERY_S / problem.delta()).round() as usize).max(1);
    for t in (0..run.states.len()).step_by(snapshot) {
        let mut ring: Vec<(f64, f64)> = (0..problem.agents().len())
            .map(|i| position(problem, run, i, t))
            .collect();
        ring.push(ring[0]);
        chart.draw_series(std::iter::once(PathElement::new(ring, BLACK.mix(0.35).stroke_width(1))))?;
    }
    for (i, a) in problem.agents().iter().enumerate() {
        let path: Vec<(f64, f64)> = (0..run.states.len()).map(|t| position(problem, run, i, t)).collect();
        let c = colour(i);
        chart
            .draw_series(LineSeries::new(path.clone(), c.stroke_width(2)))?
            .label(format!("agent {}", a.name))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c.stroke_width(2)));
        chart.draw_series(std::iter::once(Circle::new(path[0], 5, c.filled())))?;
    }
    for (i, target) in targets(problem).into_iter().enumerate() {
        if let Some(p) = target {
            chart.draw_series(std::iter::once(Cross::new(p, 6, colour(i).stroke_width(2))))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}

/// Points (time, value) of one curve.
type Curve = Vec<(f64, f64)>;

/// Time series of a run: smallest barrier value h and largest formation error.
fn series(problem: &Problem, run: &Run) -> (Curve, Curve) {
    let mut barrier = Vec::new();
    let mut formation = Vec::new();
    for t in 0..run.states.len() {
        let time = t as f64 * problem.delta();
        if let Some(values) = run.barrier_values.get(t) {
            let h = values.iter().flatten().map(|psi| psi[0]).fold(f64::INFINITY, f64::min);
            if h.is_finite() {
                barrier.push((time, h));
            }
        }
        let e = dsmpc_runtime::formation_error(problem, run, t);
        formation.push((time, e));
    }
    (barrier, formation)
}

fn draw_series(
    area: &DrawingArea<SVGBackend, Shift>,
    data: &[(f64, f64)],
    title: &str,
    y_desc: &str,
    zero_line: bool,
) -> PlotResult {
    let t1 = data.last().map_or(1.0, |d| d.0).max(1e-6);
    let (lo, hi) = data
        .iter()
        .fold((0.0_f64, f64::NEG_INFINITY), |(a, b), d| (a.min(d.1), b.max(d.1)));
    let hi = if hi.is_finite() && hi > lo { hi } else { lo + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t1, lo..hi * 1.05)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_desc)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    chart.draw_series(LineSeries::new(data.iter().copied(), BLUE.stroke_width(2)))?;
    if zero_line {
        chart.draw_series(LineSeries::new([(0.0, 0.0), (t1, 0.0)], RED.mix(0.6)))?;
    }
    Ok(())
}

/// One run: the plane on the left, barrier and formation error on the right.
pub fn run_figure(path: &Path, problem: &Problem, run: &Run, title: &str) -> PlotResult {
    let root = SVGBackend::new(path, (1100, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(560);
    draw_plane(&left, problem, run, title)?;
    let (top, bottom) = right.split_vertically(280);
    let (barrier, formation) = series(problem, run);
    draw_series(&top, &barrier, "smallest barrier value h(x)", "min h", true)?;
    draw_series(
        &bottom,
        &formation,
        "largest formation / target error",
        "max ||y_ij||",
        false,
    )?;
    root.present()?;
    Ok(())
}

/// Panels side by side, one plane per run (Fig. 4 (a)-(e)).
pub fn overview_figure(path: &Path, panels: &[(&Problem, &Run, String)]) -> PlotResult {
    let width = 420 * panels.len().max(1) as u32;
    let root = SVGBackend::new(path, (width, 440)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, (problem, run, title)) in areas.iter().zip(panels) {
        draw_plane(area, problem, run, title)?;
    }
    root.present()?;
    Ok(())
}
