//! Scenario files (TOML): parsing and validation into a [`Problem`].
//!
//! Every error names the file, the line, the field and what is wrong. The
//! format is documented in README.md ("Scenario files").

use crate::Catalog;
use dsmpc_runtime::{
    Agent, BarrierUse, Edge, Leader, Neighbour, Node, Obstacle, Problem, Reference, Shape, Tuning, Weight,
};
use dsmpc_runtime::{SafetyBarrier, VehicleModel};
use nalgebra::DMatrix;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

/// A rejected scenario: file, line, field and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {field}: {message}")]
pub struct ScenarioError {
    pub file: String,
    pub line: usize,
    pub field: String,
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<Spanned<String>>,
    delta: Spanned<f64>,
    steps: Spanned<i64>,
    controller: Spanned<ControllerSpec>,
    defaults: Option<Spanned<AgentSpec>>,
    agents: Spanned<Vec<Spanned<AgentSpec>>>,
    #[serde(default)]
    leaders: Vec<Spanned<LeaderSpec>>,
    #[serde(default)]
    edges: Vec<Spanned<EdgeSpec>>,
    #[serde(default)]
    obstacles: Vec<Spanned<ObstacleSpec>>,
    avoidance: Option<Spanned<AvoidanceSpec>>,
}

/// Inter-agent avoidance between every agent and the agents it receives from.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AvoidanceSpec {
    /// Minimum distance between the two positions.
    distance: Spanned<f64>,
    /// Class-K gain of every level of the psi chain, in (0, 1].
    phi: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerSpec {
    tp: Spanned<i64>,
    gamma: Spanned<f64>,
    lambda: Spanned<f64>,
}

/// Settings of one agent; `[defaults]` uses the same fields except `name` and `x0`.
#[derive(Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
struct AgentSpec {
    name: Option<Spanned<String>>,
    x0: Option<Spanned<Vec<f64>>>,
    model: Option<Spanned<String>>,
    params: Option<Spanned<BTreeMap<String, f64>>>,
    state_min: Option<Spanned<Vec<f64>>>,
    state_max: Option<Spanned<Vec<f64>>>,
    input_min: Option<Spanned<Vec<f64>>>,
    input_max: Option<Spanned<Vec<f64>>>,
    q: Option<Spanned<MatrixSpec>>,
    r: Option<Spanned<MatrixSpec>>,
    k: Option<Spanned<Vec<Vec<f64>>>>,
    phi: Option<Spanned<PhiSpec>>,
    /// Obstacles this agent avoids (default: all).
    avoid: Option<Spanned<Vec<String>>>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum MatrixSpec {
    Diagonal(Vec<f64>),
    Full(Vec<Vec<f64>>),
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum PhiSpec {
    Same(f64),
    PerLevel(Vec<f64>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LeaderSpec {
    name: Spanned<String>,
    state: Option<Spanned<Vec<f64>>>,
    waypoints: Option<Spanned<Vec<WaypointSpec>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WaypointSpec {
    t: f64,
    state: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EdgeSpec {
    from: Spanned<String>,
    to: Spanned<String>,
    weight: Option<Spanned<f64>>,
    offset: Spanned<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleSpec {
    name: Spanned<String>,
    barrier: Spanned<String>,
    params: Spanned<BTreeMap<String, f64>>,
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
    let spec: ScenarioFile = toml::from_str(text).map_err(|e| {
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

struct Context<'a> {
    text: &'a str,
    file: &'a str,
    catalog: &'a Catalog,
}

type Result<T, E = ScenarioError> = std::result::Result<T, E>;

impl Context<'_> {
    fn line(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())].matches('\n').count() + 1
    }

    fn error<T>(
        &self,
        span: std::ops::Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Result<T> {
        Err(ScenarioError {
            file: self.file.into(),
            line: self.line(span.start),
            field: field.into(),
            message: message.into(),
        })
    }

    fn finite(&self, v: &Spanned<f64>, field: &str) -> Result<f64> {
        if v.get_ref().is_finite() {
            Ok(*v.get_ref())
        } else {
            self.error(
                v.span(),
                field,
                format!("must be a finite number, found {}", v.get_ref()),
            )
        }
    }

    /// A vector with one finite value per name.
    fn vector(&self, v: &Spanned<Vec<f64>>, field: &str, names: &[&str]) -> Result<Vec<f64>> {
        self.values(v, field, names, false)
    }

    /// State bounds: a side may be `inf` (`-inf` below), a state without
    /// that bound, which then costs its programs no constraint row.
    fn state_bound(&self, v: &Spanned<Vec<f64>>, field: &str, names: &[&str]) -> Result<Vec<f64>> {
        self.values(v, field, names, true)
    }

    fn values(&self, v: &Spanned<Vec<f64>>, field: &str, names: &[&str], infinite: bool) -> Result<Vec<f64>> {
        let values = v.get_ref();
        if values.len() != names.len() {
            return self.error(
                v.span(),
                field,
                format!(
                    "expected {} values ({}), found {}",
                    names.len(),
                    names.join(", "),
                    values.len()
                ),
            );
        }
        if let Some((i, x)) = values
            .iter()
            .enumerate()
            .find(|(_, x)| x.is_nan() || (!infinite && x.is_infinite()))
        {
            let expected = if infinite {
                "a number (or inf: no bound)"
            } else {
                "finite"
            };
            return self.error(
                v.span(),
                field,
                format!("value {} ({}) must be {expected}, found {x}", i + 1, names[i]),
            );
        }
        Ok(values.clone())
    }

    /// A positive definite weight matrix, given as its diagonal or in full.
    fn weight(&self, m: &Spanned<MatrixSpec>, field: &str, names: &[&str]) -> Result<Weight> {
        let n = names.len();
        let matrix = match m.get_ref() {
            MatrixSpec::Diagonal(d) => {
                let d = self.vector(&Spanned::new(m.span(), d.clone()), field, names)?;
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d))
            }
            MatrixSpec::Full(rows) => self.matrix(&Spanned::new(m.span(), rows.clone()), field, n, n)?,
        };
        if (&matrix - matrix.transpose()).amax() > 1e-12 * (1.0 + matrix.amax()) {
            return self.error(m.span(), field, "must be symmetric");
        }
        Weight::new(matrix).or_else(|_| self.error(m.span(), field, "must be positive definite"))
    }

    fn matrix(&self, m: &Spanned<Vec<Vec<f64>>>, field: &str, rows: usize, cols: usize) -> Result<DMatrix<f64>> {
        let v = m.get_ref();
        if v.len() != rows || v.iter().any(|r| r.len() != cols) {
            let found = format!(
                "{} rows of lengths {:?}",
                v.len(),
                v.iter().map(Vec::len).collect::<Vec<_>>()
            );
            return self.error(
                m.span(),
                field,
                format!("expected a {rows} x {cols} matrix, found {found}"),
            );
        }
        if v.iter().flatten().any(|x| !x.is_finite()) {
            return self.error(m.span(), field, "every entry must be finite");
        }
        Ok(DMatrix::from_fn(rows, cols, |i, j| v[i][j]))
    }

    fn problem(&self, spec: ScenarioFile) -> Result<Problem> {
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

    fn agent(
        &self,
        spanned: &Spanned<AgentSpec>,
        defaults: &AgentSpec,
        delta: f64,
        obstacles: &[Spanned<ObstacleSpec>],
    ) -> Result<Agent> {
        let a = spanned.get_ref();
        let Some(name) = &a.name else {
            return self.error(spanned.span(), "agents.name", "every agent needs a `name`");
        };
        let who = |field: &str| format!("agent `{}`, field `{field}`", name.get_ref());
        let pick = |own: &Option<Spanned<Vec<f64>>>, default: &Option<Spanned<Vec<f64>>>| {
            own.clone().or_else(|| default.clone())
        };
        let model_name = a.model.clone().or_else(|| defaults.model.clone());
        let Some(model_name) = model_name else {
            return self.error(spanned.span(), who("model"), "no model given (here or in `[defaults]`)");
        };
        let Some(model) = self.catalog.model(model_name.get_ref()) else {
            let known = self
                .catalog
                .models()
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ");
            return self.error(
                model_name.span(),
                who("model"),
                format!("unknown model `{}`; built-in models: {known}", model_name.get_ref()),
            );
        };
        let states = model.state_names();
        let inputs = model.input_names();
        if !(states.contains(&"px") && states.contains(&"py")) {
            return self.error(
                model_name.span(),
                who("model"),
                format!(
                    "model `{}` has no position states `px` and `py`, which the metrics and figures need",
                    model.name()
                ),
            );
        }

        let params = self.model_params(a, defaults, model, delta, &who("params"), spanned.span())?;
        let Some(x0) = &a.x0 else {
            return self.error(spanned.span(), who("x0"), "every agent needs its initial state `x0`");
        };
        let x0 = self.vector(x0, &who("x0"), states)?;
        // Inputs stay bounded: the trust region and the guard's reach need their box.
        let bound = |own, default, field: &str, names: &[&str], state: bool| -> Result<Vec<f64>> {
            match pick(own, default) {
                Some(v) if state => self.state_bound(&v, &who(field), names),
                Some(v) => self.vector(&v, &who(field), names),
                None => self.error(spanned.span(), who(field), "missing (give it here or in `[defaults]`)"),
            }
        };
        let x_min = bound(&a.state_min, &defaults.state_min, "state_min", states, true)?;
        let x_max = bound(&a.state_max, &defaults.state_max, "state_max", states, true)?;
        let u_min = bound(&a.input_min, &defaults.input_min, "input_min", inputs, false)?;
        let u_max = bound(&a.input_max, &defaults.input_max, "input_max", inputs, false)?;
        for (lo, hi, names, field) in [
            (&x_min, &x_max, states, "state_min"),
            (&u_min, &u_max, inputs, "input_min"),
        ] {
            if let Some(i) = (0..lo.len()).find(|&i| lo[i] >= hi[i]) {
                return self.error(
                    spanned.span(),
                    who(field),
                    format!(
                        "lower bound of `{}` ({}) is not below its upper bound ({})",
                        names[i], lo[i], hi[i]
                    ),
                );
            }
        }
        if let Some(i) = (0..x0.len()).find(|&i| x0[i] < x_min[i] || x0[i] > x_max[i]) {
            let span = a.x0.as_ref().map_or(spanned.span(), |x| x.span());
            return self.error(
                span,
                who("x0"),
                format!(
                    "starts outside the state bounds: {} = {} not in [{}, {}]",
                    states[i], x0[i], x_min[i], x_max[i]
                ),
            );
        }
        let weight =
            |own: &Option<Spanned<MatrixSpec>>, default: &Option<Spanned<MatrixSpec>>, field: &str, names: &[&str]| {
                match own.clone().or_else(|| default.clone()) {
                    Some(m) => self.weight(&m, &who(field), names),
                    None => Ok(Weight::identity(names.len())),
                }
            };
        let q = weight(&a.q, &defaults.q, "q", states)?;
        let r = weight(&a.r, &defaults.r, "r", inputs)?;
        let k = match a.k.clone().or_else(|| defaults.k.clone()) {
            Some(k) => self.matrix(&k, &who("k"), inputs.len(), states.len())?,
            None => {
                return self.error(
                    spanned.span(),
                    who("k"),
                    "missing consensus gain `k` (nu x nx), here or in `[defaults]`",
                )
            }
        };
        let Some(lyapunov) = self.catalog.lyapunov(model.name()) else {
            return self.error(
                model_name.span(),
                who("model"),
                format!("model `{}` has no formation Lyapunov function", model.name()),
            );
        };
        let phi = a.phi.clone().or_else(|| defaults.phi.clone());
        let avoid = a.avoid.clone().or_else(|| defaults.avoid.clone());
        let barriers = self.agent_barriers(
            model,
            &x0,
            &params,
            phi.as_ref(),
            avoid.as_ref(),
            obstacles,
            &who,
            (spanned.span(), a.x0.as_ref().map_or(spanned.span(), |x| x.span())),
        )?;
        Ok(Agent {
            name: name.get_ref().clone(),
            model,
            params,
            x0,
            x_min,
            x_max,
            u_min,
            u_max,
            q,
            r,
            k,
            lyapunov,
            lyapunov_params: Vec::new(),
            barriers,
        })
    }

    fn model_params(
        &self,
        a: &AgentSpec,
        defaults: &AgentSpec,
        model: &dyn VehicleModel,
        delta: f64,
        field: &str,
        span: std::ops::Range<usize>,
    ) -> Result<Vec<f64>> {
        let mut given: BTreeMap<String, f64> = BTreeMap::new();
        let mut span = span;
        for p in [&defaults.params, &a.params].into_iter().flatten() {
            span = p.span();
            given.extend(p.get_ref().iter().map(|(k, v)| (k.clone(), *v)));
        }
        if model.param_names().contains(&"delta") {
            match given.get("delta") {
                Some(&d) if d != delta => {
                    return self.error(
                        span,
                        field,
                        format!("`delta = {d}` differs from the scenario's sampling time {delta}"),
                    )
                }
                _ => {
                    given.insert("delta".into(), delta);
                }
            }
        }
        if let Some(unknown) = given.keys().find(|k| !model.param_names().contains(&k.as_str())) {
            return self.error(
                span,
                field,
                format!(
                    "unknown parameter `{unknown}` of model `{}` (parameters: {})",
                    model.name(),
                    model.param_names().join(", ")
                ),
            );
        }
        model
            .param_names()
            .iter()
            .map(|&n| match given.get(n) {
                Some(v) if v.is_finite() => Ok(*v),
                Some(v) => self.error(span.clone(), field, format!("`{n}` must be finite, found {v}")),
                None => self.error(
                    span.clone(),
                    field,
                    format!("missing parameter `{n}` of model `{}`", model.name()),
                ),
            })
            .collect()
    }

    #[allow(clippy::too_many_arguments)]
    fn agent_barriers(
        &self,
        model: &'static dyn VehicleModel,
        x0: &[f64],
        params: &[f64],
        phi: Option<&Spanned<PhiSpec>>,
        avoid: Option<&Spanned<Vec<String>>>,
        obstacles: &[Spanned<ObstacleSpec>],
        who: &dyn Fn(&str) -> String,
        (agent_span, x0_span): (std::ops::Range<usize>, std::ops::Range<usize>),
    ) -> Result<Vec<BarrierUse>> {
        if let Some(avoid) = avoid {
            if let Some(name) = avoid
                .get_ref()
                .iter()
                .find(|n| !obstacles.iter().any(|o| o.get_ref().name.get_ref() == *n))
            {
                return self.error(avoid.span(), who("avoid"), format!("unknown obstacle `{name}`"));
            }
        }
        let mut uses = Vec::new();
        for o in obstacles {
            let o = o.get_ref();
            if avoid.is_some_and(|a| !a.get_ref().contains(o.name.get_ref())) {
                continue;
            }
            let Some(barrier) = self.catalog.barrier(model.name(), o.barrier.get_ref()) else {
                return self.error(
                    o.barrier.span(),
                    format!("obstacle `{}`, field `barrier`", o.name.get_ref()),
                    format!("model `{}` has no barrier `{}`", model.name(), o.barrier.get_ref()),
                );
            };
            let m = barrier.relative_degree();
            let phi_span = phi.map_or(agent_span.clone(), |p| p.span());
            let gains = match phi.map(|p| (p.span(), p.get_ref().clone())) {
                None => {
                    return self.error(
                        agent_span.clone(),
                        who("phi"),
                        "missing class-K gain `phi` (here or in `[defaults]`)",
                    )
                }
                Some((_, PhiSpec::Same(v))) => vec![v; m],
                Some((span, PhiSpec::PerLevel(v))) if v.len() != m => {
                    return self.error(
                        span,
                        who("phi"),
                        format!(
                            "barrier `{}` has relative degree {m}: give one phi or {m} values, found {}",
                            barrier.name(),
                            v.len()
                        ),
                    )
                }
                Some((_, PhiSpec::PerLevel(v))) => v,
            };
            if let Some(bad) = gains.iter().find(|p| !(**p > 0.0 && **p <= 1.0)) {
                return self.error(
                    phi_span,
                    who("phi"),
                    format!("every phi must be in (0, 1], found {bad}"),
                );
            }
            let bparams = self.barrier_params(o, barrier)?;
            let mut psi = vec![0.0; m + 1];
            barrier.psi(x0, &vec![0.0; model.nu()], params, &bparams, &gains, &mut psi);
            if let Some(l) = (0..m).find(|&l| psi[l] < 0.0) {
                let what = if l == 0 {
                    "starts inside obstacle".to_string()
                } else {
                    format!("starts outside the safe set C^{l} of obstacle")
                };
                return self.error(
                    x0_span.clone(),
                    who("x0"),
                    format!("{what} `{}` (psi_{l} = {:.4})", o.name.get_ref(), psi[l]),
                );
            }
            uses.push(BarrierUse {
                neighbour: None,
                label: o.name.get_ref().clone(),
                barrier,
                params: bparams,
                phi: gains,
            });
        }
        Ok(uses)
    }

    fn barrier_params(&self, o: &ObstacleSpec, barrier: &dyn SafetyBarrier) -> Result<Vec<f64>> {
        let field = format!("obstacle `{}`, field `params`", o.name.get_ref());
        let given = o.params.get_ref();
        if let Some(unknown) = given.keys().find(|k| !barrier.param_names().contains(&k.as_str())) {
            return self.error(
                o.params.span(),
                field,
                format!(
                    "unknown parameter `{unknown}` of barrier `{}` (parameters: {})",
                    barrier.name(),
                    barrier.param_names().join(", ")
                ),
            );
        }
        barrier
            .param_names()
            .iter()
            .map(|&n| match given.get(n) {
                Some(v) if v.is_finite() => Ok(*v),
                Some(v) => self.error(o.params.span(), &field, format!("`{n}` must be finite, found {v}")),
                None => self.error(
                    o.params.span(),
                    &field,
                    format!("missing parameter `{n}` of barrier `{}`", barrier.name()),
                ),
            })
            .collect()
    }

    /// Adds an `agent_distance` barrier, fed at every stage with the other
    /// agent's position, to both agents of every edge between agents.
    fn avoidance(&self, spec: &Spanned<AvoidanceSpec>, agents: &mut [Agent], edges: &[Edge], tp: usize) -> Result<()> {
        let a = spec.get_ref();
        let distance = self.finite(&a.distance, "avoidance.distance")?;
        if distance <= 0.0 {
            return self.error(
                a.distance.span(),
                "avoidance.distance",
                format!("must be positive, found {distance}"),
            );
        }
        let phi = self.finite(&a.phi, "avoidance.phi")?;
        if !(phi > 0.0 && phi <= 1.0) {
            return self.error(a.phi.span(), "avoidance.phi", format!("must be in (0, 1], found {phi}"));
        }
        for i in 0..agents.len() {
            let model = agents[i].model;
            let Some(barrier) = self.catalog.barrier(model.name(), "agent_distance") else {
                return self.error(
                    spec.span(),
                    "avoidance",
                    format!("model `{}` has no barrier `agent_distance`", model.name()),
                );
            };
            if barrier.relative_degree() > tp {
                return self.error(
                    spec.span(),
                    "avoidance",
                    format!(
                        "the inter-agent guard of model `{}` constrains stage {} of the horizon, but tp is {tp}: use tp >= {}",
                        model.name(),
                        barrier.relative_degree(),
                        barrier.relative_degree()
                    ),
                );
            }
            let position = agents[i].position_indices();
            // Avoid every agent joined by an edge in either direction: both
            // ends of a pair take part, the in-edges' sources first (their
            // estimates are targets already), then the agents i only avoids.
            let mut others: Vec<usize> = edges
                .iter()
                .filter(|e| e.to == i)
                .filter_map(|e| match e.from {
                    Node::Agent(j) => Some(j),
                    Node::Leader(_) => None,
                })
                .collect();
            let in_degree = edges.iter().filter(|e| e.to == i).count();
            let slots: Vec<usize> = edges
                .iter()
                .filter(|e| e.to == i)
                .enumerate()
                .filter_map(|(k, e)| matches!(e.from, Node::Agent(_)).then_some(k))
                .collect();
            let mut pairs: Vec<(usize, usize)> = others.iter().copied().zip(slots).collect();
            let mut extra = 0;
            for e in edges {
                if e.from == Node::Agent(i) && !others.contains(&e.to) {
                    others.push(e.to);
                    pairs.push((e.to, in_degree + extra));
                    extra += 1;
                }
            }
            for (j, slot) in pairs {
                // The other's position is filled in at every stage; its psi
                // chain follows the other's estimate (`moving_chain.rs`), and
                // the guard (`guard.rs`) covers where it really goes.
                let mut params = vec![0.0; position.len()];
                params.push(distance);
                let m_j = self
                    .catalog
                    .barrier(agents[j].model.name(), "agent_distance")
                    .map_or(1, |b| b.relative_degree());
                if let Some((k, gap)) = early_gap(&agents[i], barrier.relative_degree(), &agents[j], m_j, distance) {
                    let (ni, nj) = (&agents[i].name, &agents[j].name);
                    let message = if k == 0 {
                        format!("agents `{ni}` and `{nj}` start {gap:.3} apart, closer than {distance}")
                    } else {
                        format!("agents `{ni}` and `{nj}` will be {gap:.3} apart at step {k} whatever their inputs, closer than {distance}")
                    };
                    return self.error(a.distance.span(), "avoidance.distance", message);
                }
                let label = format!("agent_{}", agents[j].name);
                let phi = vec![phi; barrier.relative_degree()];
                agents[i].barriers.push(BarrierUse {
                    label,
                    barrier,
                    params,
                    phi,
                    neighbour: Some(Neighbour {
                        agent: j,
                        slot,
                        distance,
                    }),
                });
            }
        }
        Ok(())
    }

    fn leader(&self, l: &Spanned<LeaderSpec>) -> Result<Leader> {
        let spec = l.get_ref();
        let name = spec.name.get_ref().clone();
        let field = |f: &str| format!("leader `{name}`, field `{f}`");
        let reference = match (&spec.state, &spec.waypoints) {
            (Some(s), None) => {
                if let Some(v) = s.get_ref().iter().find(|v| !v.is_finite()) {
                    return self.error(s.span(), field("state"), format!("must be finite, found {v}"));
                }
                Reference::Constant(s.get_ref().clone())
            }
            (None, Some(w)) => {
                let points = w.get_ref();
                if points.is_empty() {
                    return self.error(w.span(), field("waypoints"), "needs at least one waypoint");
                }
                let n = points[0].state.len();
                for (i, p) in points.iter().enumerate() {
                    if !p.t.is_finite() || p.state.iter().any(|v| !v.is_finite()) || p.state.len() != n {
                        return self.error(
                            w.span(),
                            field("waypoints"),
                            format!(
                                "waypoint {}: time and state must be finite, with {n} values each",
                                i + 1
                            ),
                        );
                    }
                    if i > 0 && p.t <= points[i - 1].t {
                        return self.error(
                            w.span(),
                            field("waypoints"),
                            format!("waypoint {}: times must increase", i + 1),
                        );
                    }
                }
                Reference::Waypoints(points.iter().map(|p| (p.t, p.state.clone())).collect())
            }
            _ => {
                return self.error(
                    l.span(),
                    field("state"),
                    "give either `state` (constant) or `waypoints`, not both",
                )
            }
        };
        Ok(Leader { name, reference })
    }

    fn edges(&self, specs: &[Spanned<EdgeSpec>], agents: &[Agent], leaders: &[Leader]) -> Result<Vec<Edge>> {
        let mut edges: Vec<Edge> = Vec::new();
        for s in specs {
            let e = s.get_ref();
            let field = |f: &str| format!("edge {} -> {}, field `{f}`", e.from.get_ref(), e.to.get_ref());
            let node = |name: &str| -> Option<Node> {
                agents
                    .iter()
                    .position(|a| a.name == name)
                    .map(Node::Agent)
                    .or_else(|| leaders.iter().position(|l| l.name == name).map(Node::Leader))
            };
            let Some(from) = node(e.from.get_ref()) else {
                return self.error(
                    e.from.span(),
                    field("from"),
                    format!("unknown agent or leader `{}`", e.from.get_ref()),
                );
            };
            let to = match node(e.to.get_ref()) {
                Some(Node::Agent(i)) => i,
                Some(Node::Leader(_)) => {
                    return self.error(
                        e.to.span(),
                        field("to"),
                        "a leader follows its reference and receives nothing",
                    )
                }
                None => return self.error(e.to.span(), field("to"), format!("unknown agent `{}`", e.to.get_ref())),
            };
            if from == Node::Agent(to) {
                return self.error(s.span(), field("from"), "an agent is not its own neighbour");
            }
            if edges.iter().any(|x| x.from == from && x.to == to) {
                return self.error(s.span(), field("from"), "duplicate edge");
            }
            let weight = match &e.weight {
                Some(w) => self.finite(w, &field("weight"))?,
                None => 1.0,
            };
            if weight <= 0.0 {
                return self.error(
                    e.weight.as_ref().map_or(s.span(), |w| w.span()),
                    field("weight"),
                    format!("must be positive, found {weight}"),
                );
            }
            let names = agents[to].model.state_names();
            let offset = self.vector(&e.offset, &field("offset"), names)?;
            if let Node::Leader(l) = from {
                let n = match &leaders[l].reference {
                    Reference::Constant(x) => x.len(),
                    Reference::Waypoints(p) => p[0].1.len(),
                };
                if n != names.len() {
                    return self.error(
                        s.span(),
                        field("from"),
                        format!(
                            "leader `{}` has {n} state values but agent `{}` has {} states",
                            leaders[l].name,
                            agents[to].name,
                            names.len()
                        ),
                    );
                }
            }
            edges.push(Edge {
                from,
                to,
                weight,
                offset,
            });
        }
        Ok(edges)
    }

    fn obstacles(&self, specs: &[Spanned<ObstacleSpec>]) -> Result<Vec<Obstacle>> {
        let mut out: Vec<Obstacle> = Vec::new();
        for s in specs {
            let o = s.get_ref();
            let name = o.name.get_ref().clone();
            if out.iter().any(|x| x.name == name) {
                return self.error(o.name.span(), "obstacles.name", format!("duplicate obstacle `{name}`"));
            }
            let p = o.params.get_ref();
            let get = |k: &str| p.get(k).copied();
            let shape = match o.barrier.get_ref().as_str() {
                "circle" => {
                    let r = get("r").unwrap_or(0.0);
                    if r <= 0.0 {
                        return self.error(
                            o.params.span(),
                            format!("obstacle `{name}`, field `params`"),
                            format!("the radius `r` must be positive, found {r}"),
                        );
                    }
                    let center = ["cx", "cy", "cz"].iter().filter_map(|k| get(k)).collect();
                    Shape::Circle { center, radius: r }
                }
                "wall" => {
                    let normal: Vec<f64> = ["nx", "ny", "nz"].iter().filter_map(|k| get(k)).collect();
                    if normal.iter().all(|v| *v == 0.0) {
                        return self.error(
                            o.params.span(),
                            format!("obstacle `{name}`, field `params`"),
                            "the wall normal must not be zero",
                        );
                    }
                    Shape::Wall {
                        normal,
                        offset: get("offset").unwrap_or(0.0),
                    }
                }
                other => {
                    return self.error(
                        o.barrier.span(),
                        format!("obstacle `{name}`, field `barrier`"),
                        format!("`{other}` is not an obstacle barrier (use `circle` or `wall`)"),
                    )
                }
            };
            out.push(Obstacle { name, shape });
        }
        Ok(out)
    }
}

/// The first step k, with the gap, at which agents a and b (position
/// relative degrees m_a, m_b) are closer than `distance`, among the steps
/// k < min(m_a, m_b) that their inputs cannot change any more: no controller
/// can avoid those, and the inter-agent guards cover every later step.
fn early_gap(a: &Agent, m_a: usize, b: &Agent, m_b: usize, distance: f64) -> Option<(usize, f64)> {
    let position = a.position_indices();
    let (mut xa, mut xb) = (a.x0.clone(), b.x0.clone());
    for k in 0..m_a.min(m_b) {
        let gap = position.iter().map(|&p| (xa[p] - xb[p]).powi(2)).sum::<f64>().sqrt();
        if gap < distance {
            return Some((k, gap));
        }
        for (x, agent) in [(&mut xa, a), (&mut xb, b)] {
            let mut next = vec![0.0; x.len()];
            agent.model.step(x, &agent.u_min, &agent.params, &mut next);
            *x = next;
        }
    }
    None
}
