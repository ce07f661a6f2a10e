//! `dsmpc table`: the grid of the paper's Table 1 on one scenario, with a
//! figure per run and the overview figure of Fig. 4 (a)-(e).

use crate::plot::{overview_figure, run_figure};
use crate::replay::{write_index, write_replay, IndexEntry};
use dsmpc_runtime::Metrics;
use dsmpc_runtime::{run_controller, Method};
use dsmpc_runtime::{Cancel, Outcome, Run, RunSettings};
use dsmpc_runtime::{Problem, ProblemError};
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt;
use std::io;
use std::path::Path;

/// One row of the grid: a controller, with Tp and gamma where they apply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub controller: Method,
    pub tp: Option<usize>,
    pub gamma: Option<f64>,
}

/// The rows of Table 1 (plus the relaxed CLF-CBF and centralised MPC).
pub fn grid() -> Vec<Row> {
    let row = |controller, tp, gamma| Row { controller, tp, gamma };
    let mut rows: Vec<Row> = [(2, 0.1), (3, 0.1), (5, 0.1), (5, 0.4), (5, 0.8)]
        .into_iter()
        .map(|(tp, g)| row(Method::Dsmpc, Some(tp), Some(g)))
        .collect();
    rows.extend([15, 20, 30].map(|tp| row(Method::MpcDc, Some(tp), None)));
    rows.push(row(Method::NcDhcbf, None, None));
    rows.push(row(Method::ClfCbf, None, None));
    rows.push(row(Method::ClfCbfRelaxed, None, None));
    rows.push(row(Method::Centralized, Some(5), None));
    rows
}

/// The panels of Fig. 4: NC-CBF, MPC-DC Tp 20, DSMPC (3, 0.1), (5, 0.1), (5, 0.8).
const FIG4: [(Method, Option<usize>, Option<f64>); 5] = [
    (Method::NcDhcbf, None, None),
    (Method::MpcDc, Some(20), None),
    (Method::Dsmpc, Some(3), Some(0.1)),
    (Method::Dsmpc, Some(5), Some(0.1)),
    (Method::Dsmpc, Some(5), Some(0.8)),
];

/// The metrics of every row, printed as the paper's table.
pub struct Table {
    pub rows: Vec<Metrics>,
}

impl Row {
    /// The problem with this row's Tp and gamma.
    pub fn problem(&self, base: &Problem) -> Result<Problem, ProblemError> {
        let mut tuning = base.tuning().clone();
        tuning.tp = self.tp.unwrap_or(tuning.tp);
        tuning.gamma = self.gamma.unwrap_or(tuning.gamma);
        base.clone().with_tuning(tuning)
    }

    /// A file-name stem, e.g. `dsmpc-tp5-g0.1`.
    pub fn stem(&self) -> String {
        let mut s = self.controller.name().to_string();
        if let Some(tp) = self.tp {
            s.push_str(&format!("-tp{tp}"));
        }
        if let Some(g) = self.gamma {
            s.push_str(&format!("-g{g}"));
        }
        s
    }

    /// The figure title, saying where an infeasible run stopped.
    fn title(&self, m: &Metrics) -> String {
        let mut s = self.controller.name().to_uppercase();
        if let Some(tp) = self.tp {
            s.push_str(&format!(" Tp={tp}"));
        }
        if let Some(g) = self.gamma {
            s.push_str(&format!(" gamma={g}"));
        }
        if let Some(step) = m.infeasible_step {
            s.push_str(&format!(" (infeasible at step {step})"));
        }
        s
    }
}

/// Runs every row, writes `table.json`, one SVG and one replay page per
/// run, `overview.svg` and `index.html` (the replays). Once `cancel` is
/// set the row under way stops within a step and is left out: the files
/// hold the rows finished before it.
pub fn run_grid(base: &Problem, out: &Path, cancel: &Cancel) -> io::Result<Table> {
    let rows = grid();
    let bar = ProgressBar::new(rows.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // The paper's method, whatever the defaults of `dsmpc run` become.
    let settings = RunSettings {
        cancel: cancel.clone(),
        ..RunSettings::paper()
    };
    let mut runs: Vec<(Row, Problem, Run, String)> = Vec::new();
    let mut metrics = Vec::new();
    for row in rows {
        bar.set_message(row.stem());
        let problem = row
            .problem(base)
            .map_err(|e| io::Error::other(format!("row {}: {e}", row.stem())))?;
        let run = run_controller(&problem, row.controller, &settings);
        if matches!(run.outcome, Outcome::Interrupted { .. }) {
            break;
        }
        let m = Metrics::for_controller(&problem, &run, row.controller);
        let figure = out.join(format!("{}.svg", row.stem()));
        run_figure(&figure, &problem, &run, &row.title(&m)).map_err(|e| io::Error::other(e.to_string()))?;
        write_replay(&out.join(format!("{}.html", row.stem())), &problem, &run, &m)?;
        let title = row.title(&m);
        metrics.push(m);
        runs.push((row, problem, run, title));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&metrics).map_err(io::Error::other)?;
    std::fs::write(out.join("table.json"), json + "\n")?;
    let panels: Vec<(&Problem, &Run, String)> = FIG4
        .iter()
        .zip(["(a)", "(b)", "(c)", "(d)", "(e)"])
        .filter_map(|((c, tp, g), label)| {
            runs.iter()
                .find(|(r, _, _, _)| r.controller == *c && r.tp == *tp && r.gamma == *g)
                .map(|(_, p, run, title)| (p, run, format!("{label} {title}")))
        })
        .collect();
    overview_figure(&out.join("overview.svg"), &panels).map_err(|e| io::Error::other(e.to_string()))?;
    let entries: Vec<IndexEntry> = (runs.iter().zip(&metrics))
        .map(|((row, _, _, title), m)| IndexEntry {
            href: format!("{}.html", row.stem()),
            name: title.clone(),
            summary: m.summary(),
        })
        .collect();
    write_index(&out.join("index.html"), &format!("Table 1: {}", base.name()), &entries)?;
    Ok(Table { rows: metrics })
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        writeln!(
            f,
            "{:<16} {:<16} {:>3} {:>5} {:>20} {:>8} {:>6} {:>8}",
            "controller", "status", "Tp", "gamma", "act (s)", "min d", "max r", "cost"
        )?;
        let opt = |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |v| format!("{v:.digits$}"));
        for m in &self.rows {
            let status = match m.infeasible_step {
                Some(s) => format!("infeas. @{s}"),
                None => m.status.to_string(),
            };
            let act = match (m.act_mean_s, m.act_std_s) {
                (Some(a), Some(s)) => format!("{a:.6}+-{s:.6}"),
                _ => "-".into(),
            };
            writeln!(
                f,
                "{:<16} {:<16} {:>3} {:>5} {:>20} {:>8} {:>6} {:>8}",
                m.controller,
                status,
                m.tp.map_or("-".into(), |t| t.to_string()),
                m.gamma.map_or("-".into(), |g| g.to_string()),
                act,
                opt(m.min_d, 3),
                opt(m.max_r, 3),
                opt(m.cost, 1)
            )?;
        }
        Ok(())
    }
}
