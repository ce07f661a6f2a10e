//! The Table 1 of `docs/results.md` is what `dsmpc table` gives: for both
//! paper scenarios, every row's status (with the step and agent where it
//! stops), min d, max r and cost, to the digits the page prints (the wall
//! times depend on the machine and are not compared).

mod common;

use common::scenario;
use dsmpc::{Metrics, RunSettings};

/// The rows of the markdown table that follows the line starting with `caption`.
fn documented_rows(caption: &str) -> Vec<Vec<String>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/results.md");
    let text = std::fs::read_to_string(path).unwrap();
    let after = text
        .split_once(caption)
        .unwrap_or_else(|| panic!("docs/results.md: no `{caption}`"))
        .1;
    (after.lines().skip_while(|l| !l.starts_with('|')))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

/// `value` printed with as many decimals as `documented` has ("-": none).
fn printed_like(documented: &str, value: Option<f64>) -> String {
    let digits = documented.split_once('.').map_or(0, |(_, d)| d.len());
    value.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// How the page writes a row's status: `solved ...` or `infeasible @STEP (agent A, ...)`.
fn status_matches(documented: &str, m: &Metrics) -> bool {
    match (m.infeasible_step, &m.infeasible_agent) {
        // A centralised program's failure names no agent.
        (Some(step), Some(agent)) if agent.starts_with("all") => {
            documented.starts_with(&format!("infeasible @{step} ("))
        }
        (Some(step), Some(agent)) => documented.starts_with(&format!("infeasible @{step} (agent {agent}")),
        _ => documented.starts_with("solved"),
    }
}

fn assert_documented(file: &str, caption: &str) {
    let documented = documented_rows(caption);
    let rows = dsmpc::table::grid();
    assert_eq!(documented.len(), rows.len(), "{file}: the page's rows");
    let base = scenario(file);
    let mut wrong = Vec::new();
    let mut measured = Vec::new();
    for (row, doc) in rows.iter().zip(&documented) {
        let problem = row.problem(&base).unwrap();
        let run = dsmpc::run_controller(&problem, row.controller, &RunSettings::paper());
        let m = Metrics::for_controller(&problem, &run, row.controller);
        let mut cells = doc.clone();
        for (k, value) in [(5, m.min_d), (6, m.max_r), (7, m.cost)] {
            cells[k] = printed_like(&doc[k], value);
        }
        let tp = row.tp.map_or("-".into(), |t| t.to_string());
        if cells != *doc || doc[2] != tp || !status_matches(&doc[1], &m) {
            wrong.push(format!("row {}: {}", row.stem(), m.summary()));
        }
        measured.push(format!("| {} |", cells.join(" | ")));
    }
    assert!(
        wrong.is_empty(),
        "docs/results.md, {caption}: rows differ from the runs:\n{}\nthe runs give (status and act as the page has them):\n{}",
        wrong.join("\n"),
        measured.join("\n")
    );
}

#[test]
fn table_1_of_the_results_page_is_what_paper_3v_gives() {
    assert_documented("paper-3v.toml", "**paper-3v** (the canonical problem)");
}

#[test]
fn table_1_of_the_results_page_is_what_paper_3v_b_gives() {
    assert_documented("paper-3v-b.toml", "**paper-3v-b** (obstacle off the leaders' paths)");
}
