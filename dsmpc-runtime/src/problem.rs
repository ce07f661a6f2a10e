//! A validated multi-agent problem: agents with their models, bounds, weights
//! and barriers; virtual leaders; the directed communication graph.
//!
//! Built by [`ProblemBuilder`](crate::ProblemBuilder) (in code, or from a
//! scenario file by `dsmpc-app`); every vector here has the right length and
//! every number is finite.

use crate::declarations::{BarrierRole, LyapunovFunction, SafetyBarrier, VehicleModel};
use crate::derived_backup;
use crate::plant::Plant;
use nalgebra::DMatrix;

/// A symmetric positive definite weight matrix with its Cholesky factor
/// (the compatibility cones need L with L'L = Q): a weight that is not
/// positive definite cannot be built.
#[derive(Clone, Debug, PartialEq)]
pub struct Weight {
    matrix: DMatrix<f64>,
    factor: DMatrix<f64>,
}

/// A weight matrix that is not symmetric positive definite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("must be symmetric positive definite")]
pub struct NotPositiveDefinite;

impl Weight {
    /// The weight `matrix`, if it is symmetric positive definite.
    pub fn new(matrix: DMatrix<f64>) -> Result<Weight, NotPositiveDefinite> {
        let symmetric = (&matrix - matrix.transpose()).amax() <= 1e-12 * (1.0 + matrix.amax());
        let cholesky = matrix
            .clone()
            .cholesky()
            .filter(|_| symmetric)
            .ok_or(NotPositiveDefinite)?;
        let factor = cholesky.l().transpose();
        Ok(Weight { matrix, factor })
    }

    /// The identity weight of size n.
    pub fn identity(n: usize) -> Weight {
        let matrix = DMatrix::identity(n, n);
        Weight {
            factor: matrix.clone(),
            matrix,
        }
    }

    /// The upper triangular L with L'L = the weight.
    pub fn factor(&self) -> &DMatrix<f64> {
        &self.factor
    }
}

impl std::ops::Deref for Weight {
    type Target = DMatrix<f64>;
    fn deref(&self) -> &DMatrix<f64> {
        &self.matrix
    }
}

/// DSMPC tuning shared by all agents (paper: Tp, gamma, lambda).
#[derive(Clone, Debug, PartialEq)]
pub struct Tuning {
    /// Prediction horizon Tp (steps).
    pub tp: usize,
    /// Compatibility gain gamma in [0, 1) (`docs/method.md#compatibility`).
    pub gamma: f64,
    /// DCLF decay lambda in (0, 1] (`docs/method.md#terminal-dclf`).
    pub lambda: f64,
}

/// A barrier constraint of one agent, with its parameters and class-K gains.
#[derive(Clone)]
pub struct BarrierUse {
    /// Name of the obstacle (or other source) this barrier encodes.
    pub label: String,
    /// The declared barrier.
    pub barrier: &'static dyn SafetyBarrier,
    /// Its parameters, in the barrier's order.
    pub params: Vec<f64>,
    /// phi_1..phi_m.
    pub phi: Vec<f64>,
    /// Inter-agent avoidance (`docs/method.md#inter-agent-avoidance`):
    /// the other agent, whose position fills the first parameters at every
    /// stage (its estimate in DSMPC, its state in a run); the last parameter
    /// is the distance the plans keep, the avoidance margin included (the
    /// guard of `program/guard.rs` replaces both).
    pub neighbour: Option<Neighbour>,
}

/// The other agent of an avoidance barrier.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// The other agent's index.
    pub agent: usize,
    /// Index of its trajectory among the agent's targets: the in-edges' sources
    /// first, then the agents it only avoids (they exchange estimates for it).
    pub slot: usize,
    /// The distance the two must keep (the barrier's last parameter less the
    /// avoidance margin; its guard keeps more, `program/guard.rs`).
    pub distance: f64,
}

impl BarrierUse {
    /// The parameters at a stage: `params`, with the neighbour's position
    /// (taken from its state `neighbour_state`) in the barrier's `other`
    /// parameters for inter-agent barriers.
    pub fn params_at<'a>(
        &'a self,
        position: &[usize],
        neighbour_state: Option<&[f64]>,
        out: &'a mut Vec<f64>,
    ) -> &'a [f64] {
        match (neighbour_state, self.barrier.role()) {
            (Some(x), BarrierRole::BetweenAgents { other, .. }) => {
                out.clear();
                out.extend(self.params.iter().copied());
                for (&slot, &k) in other.iter().zip(position) {
                    out[slot] = x[k];
                }
                out
            }
            _ => &self.params,
        }
    }

    /// [`BarrierUse::params_at`] with the neighbour's position and, for a
    /// `between_agents` role, the distance parameter set to `distance`.
    pub fn params_with<'a>(
        &'a self,
        position: &[usize],
        neighbour_state: &[f64],
        distance: f64,
        out: &'a mut Vec<f64>,
    ) -> &'a [f64] {
        self.params_at(position, Some(neighbour_state), out);
        if let BarrierRole::BetweenAgents { distance: slot, .. } = self.barrier.role() {
            out[slot] = distance;
        }
        out
    }
}

/// One controlled agent.
#[derive(Clone)]
pub struct Agent {
    /// Its name in the scenario.
    pub name: String,
    /// Its declared model.
    pub model: &'static dyn VehicleModel,
    /// Model parameters, in the model's order.
    pub params: Vec<f64>,
    /// Initial state x(0).
    pub x0: Vec<f64>,
    /// State bounds (a side may be infinite: no row).
    pub x_min: Vec<f64>,
    /// Upper state bounds.
    pub x_max: Vec<f64>,
    /// Input bounds (finite).
    pub u_min: Vec<f64>,
    /// Upper input bounds.
    pub u_max: Vec<f64>,
    /// State weight Q.
    pub q: Weight,
    /// Input weight R.
    pub r: Weight,
    /// Consensus gain K (nu x nx) (`docs/method.md#consensus-input`).
    pub k: DMatrix<f64>,
    /// The formation Lyapunov function v of its edges.
    pub lyapunov: &'static dyn LyapunovFunction,
    /// Its parameters.
    pub lyapunov_params: Vec<f64>,
    /// Its barriers: obstacles, then inter-agent avoidance.
    pub barriers: Vec<BarrierUse>,
    /// Avoidance of the agents it is not joined to by an edge, as they come
    /// near (`docs/method.md#encounters`); `None` without avoidance.
    pub encounters: Option<Encounters>,
    /// Its plant where it is not the model (`plant.rs`; `None`: the model
    /// is the plant, and the rows are the nominal ones).
    pub plant: Option<Plant>,
}

/// How an agent keeps its distance from the agents it meets without an edge
/// between them: from their commitments, in a fixed number of slots filled
/// each step with the nearest (`controllers/encounters.rs`).
#[derive(Clone)]
pub struct Encounters {
    /// The agent's inter-agent barrier (the other's position and the
    /// distance fill its parameters).
    pub barrier: BarrierUse,
    /// The distance to keep.
    pub distance: f64,
    /// At most this many others constrain one plan; more near at once are
    /// checked after the solve only (counted in the metrics).
    pub slots: usize,
}

impl Agent {
    /// Number of states.
    pub fn nx(&self) -> usize {
        self.x0.len()
    }

    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.u_min.len()
    }

    /// Whether the agent's plans can end with a brake: its model declares
    /// one, or one is derived from its dynamics (`derived_backup.rs`).
    pub fn has_backup(&self) -> bool {
        self.model.has_backup() || derived_backup::position_degree(self.model).is_some()
    }

    /// The brake u = pi(x) in the agent's input box into `u`, du/dx (nu x
    /// nx, column-major) into `dudx`: the model's declared backup, else the
    /// derived one. Returns false, writing nothing, where neither exists.
    pub fn backup(&self, x: &[f64], u: &mut [f64], dudx: &mut [f64]) -> bool {
        let (p, lo, hi) = (&self.params, &self.u_min, &self.u_max);
        if self.model.backup(x, p, lo, hi, u, dudx) {
            return true;
        }
        let Some(degree) = derived_backup::position_degree(self.model) else {
            return false;
        };
        derived_backup::brake(self.model, degree, x, p, lo, hi, u, dudx);
        true
    }

    /// The agent without its inter-agent avoidance barriers (for controllers
    /// that do not exchange estimates).
    pub fn without_neighbour_barriers(&self) -> Agent {
        let mut a = self.clone();
        a.barriers.retain(|b| b.neighbour.is_none());
        a
    }

    /// The agents this one avoids without receiving from them, in slot order.
    pub fn avoided_only(&self, in_degree: usize) -> Vec<usize> {
        let mut extra: Vec<(usize, usize)> = self
            .barriers
            .iter()
            .filter_map(|b| b.neighbour)
            .filter(|n| n.slot >= in_degree)
            .map(|n| (n.slot, n.agent))
            .collect();
        extra.sort();
        extra.into_iter().map(|(_, a)| a).collect()
    }

    /// Indices of the position states, as its model declares them.
    pub fn position_indices(&self) -> &'static [usize] {
        self.model.position()
    }
}

/// A virtual leader: a reference state trajectory that agents follow as a neighbour.
#[derive(Clone, Debug, PartialEq)]
pub struct Leader {
    /// Its name in the scenario.
    pub name: String,
    /// Its state over time.
    pub reference: Reference,
}

/// Reference state of a leader over time.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// The same state at all times.
    Constant(Vec<f64>),
    /// Piecewise linear through `(time in seconds, state)`, held after the last point.
    Waypoints(Vec<(f64, Vec<f64>)>),
}

impl Reference {
    /// The reference state at `time` (seconds).
    pub fn at(&self, time: f64) -> Vec<f64> {
        match self {
            Reference::Constant(x) => x.clone(),
            Reference::Waypoints(points) => {
                let after = points.iter().position(|(t, _)| *t > time);
                match after {
                    Some(0) => points[0].1.clone(),
                    None => points[points.len() - 1].1.clone(),
                    Some(i) => {
                        let ((t0, x0), (t1, x1)) = (&points[i - 1], &points[i]);
                        let s = (time - t0) / (t1 - t0);
                        x0.iter().zip(x1).map(|(a, b)| a + s * (b - a)).collect()
                    }
                }
            }
        }
    }
}

/// A node of the communication graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// An agent, by index.
    Agent(usize),
    /// A virtual leader, by index.
    Leader(usize),
}

/// Edge (j, i): agent `to` receives from `from`, with weight w_ij and offset d_ij.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    /// The sender j.
    pub from: Node,
    /// The receiving agent i.
    pub to: usize,
    /// w_ij > 0.
    pub weight: f64,
    /// d_ij, state-sized.
    pub offset: Vec<f64>,
}

/// Geometry of an obstacle, for the `min d` metric.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Disk (or ball) with centre and radius.
    Circle {
        /// Centre.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
    },
    /// Half-space normal . p - offset >= 0.
    Wall {
        /// Normal, pointing into the allowed side.
        normal: Vec<f64>,
        /// Offset.
        offset: f64,
    },
}

impl Shape {
    /// Signed distance from a position to the obstacle (negative inside).
    pub fn distance(&self, position: &[f64]) -> f64 {
        match self {
            Shape::Circle { center, radius } => {
                center
                    .iter()
                    .zip(position)
                    .map(|(c, p)| (p - c).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    - radius
            }
            Shape::Wall { normal, offset } => {
                let norm = normal.iter().map(|n| n * n).sum::<f64>().sqrt();
                (normal.iter().zip(position).map(|(n, p)| n * p).sum::<f64>() - offset) / norm
            }
        }
    }
}

/// A named obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Its name in the scenario.
    pub name: String,
    /// Its geometry, when its barriers declare one (`circle`, `wall`); the
    /// metrics' `min d` measures the obstacles that have one.
    pub shape: Option<Shape>,
}

/// The whole problem, validated: only [`ProblemBuilder::build`](crate::ProblemBuilder::build)
/// makes one, and nothing changes it afterwards except the checked
/// [`Problem::with_steps`] and [`Problem::with_tuning`].
#[derive(Clone)]
pub struct Problem {
    pub(crate) name: String,
    pub(crate) delta: f64,
    pub(crate) steps: usize,
    pub(crate) tuning: Tuning,
    pub(crate) agents: Vec<Agent>,
    pub(crate) leaders: Vec<Leader>,
    pub(crate) edges: Vec<Edge>,
    pub(crate) obstacles: Vec<Obstacle>,
    /// Indices into `edges` of the edges into each agent, in edge order.
    pub(crate) incoming: Vec<Vec<usize>>,
}

impl Problem {
    /// The problem's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sampling time delta (seconds).
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// Number of closed-loop steps to simulate.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Tp, gamma, lambda.
    pub fn tuning(&self) -> &Tuning {
        &self.tuning
    }

    /// The controlled agents.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Whether some agent's plant is not its model.
    pub fn has_plants(&self) -> bool {
        self.agents.iter().any(|a| a.plant.is_some())
    }

    /// The virtual leaders.
    pub fn leaders(&self) -> &[Leader] {
        &self.leaders
    }

    /// The communication graph.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// The obstacles (for metrics and figures; their barriers are the agents').
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Edges into agent `i`: its neighbours N_i (indexed once, so a swarm's
    /// rounds stay linear in the number of agents).
    pub fn in_edges(&self, i: usize) -> impl Iterator<Item = &Edge> {
        self.incoming[i].iter().map(move |&k| &self.edges[k])
    }

    /// The same problem simulated for `steps` steps.
    pub fn with_steps(mut self, steps: usize) -> Problem {
        self.steps = steps;
        self
    }

    /// The problem with avoidance between formation neighbours only: no
    /// agent keeps encounter slots (`[avoidance] encounters = 0`).
    pub fn neighbours_only(mut self) -> Problem {
        self.agents.iter_mut().for_each(|a| a.encounters = None);
        self
    }
}

/// sqrt(y'Qy).
pub fn q_norm(q: &DMatrix<f64>, y: &[f64]) -> f64 {
    q_norm_of(q, |i| y[i])
}

/// sqrt(y'Qy) for y_i = `y(i)`, without allocating (the hot loop's form).
pub fn q_norm_of(q: &DMatrix<f64>, y: impl Fn(usize) -> f64) -> f64 {
    let n = q.nrows();
    let mut sum = 0.0;
    for j in 0..n {
        let yj = y(j);
        for i in 0..n {
            sum += y(i) * q[(i, j)] * yj;
        }
    }
    sum.max(0.0).sqrt()
}
