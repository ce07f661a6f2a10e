//! Scenario files (TOML): parsing and validation into a [`Problem`].
//!
//! A thin layer over the core's [`ProblemBuilder`]: this module parses the
//! file, resolves the names of models and barriers in a [`Catalog`], applies
//! `[defaults]`, and places every rejection of the builder at its line
//! (`spans.rs`). Every error names the file, the line, the field and what is
//! wrong. The format is documented in `docs/reference/scenario-format.md`; its
//! serde types are in [`schema`].

mod agents;
mod avoidance;
mod fields;
mod graph;
pub mod schema;
mod spans;

use crate::Catalog;
use dsmpc_runtime::{Problem, ProblemBuilder, Tuning};
use graph::edge;
use schema::{AgentSpec, Scenario};
use std::path::Path;
use toml::Spanned;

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
    let spec = cx.scenario()?;
    cx.problem(&spec)
}

/// The problem builder of scenario text, to change in code before
/// [`ProblemBuilder::build`]: what the file says, with its names resolved
/// in `catalog`.
pub fn builder(text: &str, file: &str, catalog: &Catalog) -> Result<ProblemBuilder, ScenarioError> {
    let cx = Context { text, file, catalog };
    cx.builder(&cx.scenario()?)
}

/// Validates a scenario built in code (a generator's); errors name `file`
/// and line 0.
pub fn build(scenario: Scenario, file: &str, catalog: &Catalog) -> Result<Problem, ScenarioError> {
    Context {
        text: "",
        file,
        catalog,
    }
    .problem(&scenario)
}

struct Context<'a> {
    text: &'a str,
    file: &'a str,
    catalog: &'a Catalog,
}

type Result<T, E = ScenarioError> = std::result::Result<T, E>;

impl Context<'_> {
    fn scenario(&self) -> Result<Scenario> {
        toml::from_str(self.text).map_err(|e| {
            let line = e.span().map_or(0, |s| self.line(s.start));
            ScenarioError {
                file: self.file.into(),
                line,
                field: "format".into(),
                message: match e.message().trim() {
                    "" => "invalid or missing value (is the file complete?)".to_string(),
                    m => m.replace('\n', "; "),
                },
            }
        })
    }

    /// The builder's checks, with each rejection placed at its line.
    fn problem(&self, spec: &Scenario) -> Result<Problem> {
        let builder = self.builder(spec)?;
        builder.build().map_err(|e| {
            let span = spec.span_of(&e.place);
            ScenarioError {
                file: self.file.into(),
                line: self.line(span.start),
                field: e.place.to_string(),
                message: e.message,
            }
        })
    }

    /// The scenario as a problem builder: names resolved in the catalogue,
    /// the `[defaults]` applied, TOML shapes turned into typed values.
    fn builder(&self, spec: &Scenario) -> Result<ProblemBuilder> {
        let c = spec.controller.get_ref();
        let count = |v: &Spanned<i64>, field: &str| -> Result<usize> {
            usize::try_from(*v.get_ref())
                .or_else(|_| self.error(v.span(), field, format!("must be at least 1, found {}", v.get_ref())))
        };
        let tuning = Tuning {
            tp: count(&c.tp, "controller.tp")?,
            gamma: *c.gamma.get_ref(),
            lambda: *c.lambda.get_ref(),
        };
        let name = spec
            .name
            .as_ref()
            .map_or_else(|| self.file.to_string(), |n| n.get_ref().clone());
        let mut builder = Problem::builder(name, *spec.delta.get_ref(), count(&spec.steps, "steps")?, tuning);
        let defaults = self.defaults(spec)?;
        for a in spec.agents.get_ref() {
            builder.agents.push(self.agent(a, &defaults)?);
        }
        for l in &spec.leaders {
            builder.leaders.push(self.leader(l)?);
        }
        builder.edges = spec.edges.iter().map(|e| edge(e.get_ref())).collect();
        builder.obstacles = self.obstacles(spec, &defaults)?;
        if let Some(a) = &spec.avoidance {
            builder.avoidance = Some(self.avoidance(a, &builder.agents)?);
        }
        Ok(builder)
    }

    fn defaults(&self, spec: &Scenario) -> Result<AgentSpec> {
        let Some(d) = &spec.defaults else {
            return Ok(AgentSpec::default());
        };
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
        Ok(d.get_ref().clone())
    }
}
