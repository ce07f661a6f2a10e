//! Scenario files (TOML): parsing and validation into a [`Problem`].
//!
//! Every error names the file, the line, the field and what is wrong. The
//! format is documented in README.md ("Scenario files"); its serde types are
//! in [`schema`], the checks by topic in `fields.rs`, `agents.rs`,
//! `graph.rs` and `avoidance.rs`.

mod agents;
mod avoidance;
mod fields;
mod graph;
pub mod schema;

use crate::Catalog;
use dsmpc_runtime::{Problem, Tuning};
use schema::{ControllerSpec, Scenario};
use std::path::Path;

/// A rejected scenario: file, line, field and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {field}: {message}")]
pub struct ScenarioError {
    /// The file (or the name given to the text).
    pub file: String,
    /// The line of the offending value (1-based; 0: the file as a whole).
    pub line: usize,
    /// The field, with the agent, leader, edge or obstacle it belongs to.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// Reads and validates a scenario file.
pub fn load(path: &Path, catalog: &Catalog) -> Result<Problem, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: file.clone(),
        line: 0,
        field: "file".into(),
        message: e.to_string(),
    })?;
    parse(&text, &file, catalog)
}

/// Parses and validates scenario text; `file` names it in errors.
pub fn parse(text: &str, file: &str, catalog: &Catalog) -> Result<Problem, ScenarioError> {
    let cx = Context { text, file, catalog };
    let spec: Scenario = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(0, |s| cx.line(s.start));
        ScenarioError {
            file: file.into(),
            line,
            field: "format".into(),
            message: match e.message().trim() {
                "" => "invalid or missing value (is the file complete?)".to_string(),
                m => m.replace('\n', "; "),
            },
        }
    })?;
    cx.problem(spec)
}

/// Validates a scenario built in code (a generator's); errors name `file`
/// and line 0.
pub fn build(scenario: Scenario, file: &str, catalog: &Catalog) -> Result<Problem, ScenarioError> {
    Context {
        text: "",
        file,
        catalog,
    }
    .problem(scenario)
}

struct Context<'a> {
    text: &'a str,
    file: &'a str,
    catalog: &'a Catalog,
}

type Result<T, E = ScenarioError> = std::result::Result<T, E>;

impl Context<'_> {
    fn problem(&self, spec: Scenario) -> Result<Problem> {
        let delta = self.finite(&spec.delta, "delta")?;
        if delta <= 0.0 {
            return self.error(
                spec.delta.span(),
                "delta",
                format!("the sampling time must be positive, found {delta}"),
            );
        }
        let steps = *spec.steps.get_ref();
        if steps < 1 {
            return self.error(spec.steps.span(), "steps", format!("must be at least 1, found {steps}"));
        }
        let tuning = self.tuning(spec.controller.get_ref())?;
        let defaults = spec.defaults.as_ref().map(|d| d.get_ref().clone()).unwrap_or_default();
        if let Some(d) = &spec.defaults {
            if let Some(n) = &d.get_ref().name {
                return self.error(
                    n.span(),
                    "defaults.name",
                    "names belong to `[[agents]]`, not `[defaults]`",
                );
            }
            if let Some(x) = &d.get_ref().x0 {
                return self.error(
                    x.span(),
                    "defaults.x0",
                    "initial states belong to `[[agents]]`, not `[defaults]`",
                );
            }
        }
        if spec.agents.get_ref().is_empty() {
            return self.error(spec.agents.span(), "agents", "a scenario needs at least one agent");
        }
        let mut names: Vec<String> = Vec::new();
        let mut agents = Vec::new();
        for a in spec.agents.get_ref() {
            let agent = self.agent(a, &defaults, delta, &spec.obstacles)?;
            if names.contains(&agent.name) {
                let span = a.get_ref().name.as_ref().map_or(a.span(), |n| n.span());
                return self.error(span, "agents.name", format!("duplicate name `{}`", agent.name));
            }
            names.push(agent.name.clone());
            agents.push(agent);
        }
        let mut leaders = Vec::new();
        for l in &spec.leaders {
            let leader = self.leader(l)?;
            if names.contains(&leader.name) {
                return self.error(
                    l.get_ref().name.span(),
                    "leaders.name",
                    format!("duplicate name `{}`", leader.name),
                );
            }
            names.push(leader.name.clone());
            leaders.push(leader);
        }
        let edges = self.edges(&spec.edges, &agents, &leaders)?;
        for (i, a) in agents.iter().enumerate() {
            if !edges.iter().any(|e| e.to == i) {
                let span = spec.agents.get_ref()[i].span();
                return self.error(
                    span,
                    "edges",
                    format!(
                        "agent `{}` has no neighbour: add an edge into it (from an agent or a leader)",
                        a.name
                    ),
                );
            }
        }
        if let Some(avoidance) = &spec.avoidance {
            self.avoidance(avoidance, &mut agents, &edges, tuning.tp)?;
        }
        let obstacles = self.obstacles(&spec.obstacles)?;
        let name = spec.name.map_or_else(|| self.file.to_string(), |n| n.into_inner());
        Ok(Problem::new(
            name,
            delta,
            steps as usize,
            tuning,
            agents,
            leaders,
            edges,
            obstacles,
        ))
    }

    fn tuning(&self, c: &ControllerSpec) -> Result<Tuning> {
        let tp = *c.tp.get_ref();
        if tp < 1 {
            return self.error(
                c.tp.span(),
                "controller.tp",
                format!("the horizon must be at least 1, found {tp}"),
            );
        }
        let gamma = self.finite(&c.gamma, "controller.gamma")?;
        if !(0.0..1.0).contains(&gamma) {
            return self.error(
                c.gamma.span(),
                "controller.gamma",
                format!("must be in [0, 1), found {gamma}"),
            );
        }
        let lambda = self.finite(&c.lambda, "controller.lambda")?;
        if !(lambda > 0.0 && lambda <= 1.0) {
            return self.error(
                c.lambda.span(),
                "controller.lambda",
                format!("must be in (0, 1], found {lambda}"),
            );
        }
        Ok(Tuning {
            tp: tp as usize,
            gamma,
            lambda,
        })
    }
}
