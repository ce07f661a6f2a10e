//! What a program is made of: its blocks (agents whose inputs and states
//! are variables), coupling terms and terminal groups, fixed for its life;
//! and what changes from one step to the next.

use crate::problem::Agent;
use crate::solver::reach::Reach;
use nalgebra::DMatrix;

/// What the safety rows of a block constrain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyForm {
    /// psi_m(x(k), u(k)) >= 0, k = 0..Tp-1 (DHCBF, `docs/method.md#dhcbf-rows`).
    Dhcbf,
    /// h(x(k)) >= 0, k = 1..Tp (MPC-DC's distance constraints).
    Distance,
}

/// The agent whose inputs and states are variables of the program.
#[derive(Clone)]
pub struct Block {
    /// The agent.
    pub agent: Agent,
    /// What its safety rows constrain.
    pub safety: SafetyForm,
    /// Whether the compatibility cones of DSMPC apply.
    pub compatibility: bool,
    /// The weight of its coupling terms at stage Tp (`solver/lqr.rs`);
    /// `None`: Q, as at every stage (the paper's).
    pub terminal_weight: Option<DMatrix<f64>>,
}

impl Block {
    /// A block of a controller that exchanges no estimates (NC-DHCBF, CLF-CBF,
    /// centralised MPC): DHCBF safety, no compatibility cones, and no
    /// inter-agent avoidance barriers (they are fed by estimates).
    pub fn without_estimates(agent: &Agent) -> Block {
        Block {
            agent: agent.without_neighbour_barriers(),
            safety: SafetyForm::Dhcbf,
            compatibility: false,
            terminal_weight: None,
        }
    }

    /// The weight of its coupling terms at stage k of a horizon `tp`.
    pub fn weight_at(&self, k: usize, tp: usize) -> &DMatrix<f64> {
        match &self.terminal_weight {
            Some(w) if k == tp => w,
            _ => &self.agent.q,
        }
    }
}

/// The other end of a coupling term: a variable block, or a trajectory given
/// with each solve (an estimate or a leader's reference).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Other {
    /// A variable block, by index.
    Block(usize),
    /// A given trajectory, by index into [`StepInput::targets`].
    Target(usize),
}

/// ||x_b(k) - x_o(k) - offset||_Q^2 for k = 1..Tp, Q of block b.
#[derive(Clone, Debug)]
pub struct CostEdge {
    /// The block b.
    pub block: usize,
    /// The other end o.
    pub other: Other,
    /// The offset.
    pub offset: Vec<f64>,
}

/// sum_e v(x_b(Tp) - x_e(Tp) - d_e) <= beta (+ rho, costed weight * rho^2).
#[derive(Clone, Debug)]
pub struct TerminalGroup {
    /// The block b.
    pub block: usize,
    /// The other ends e with their offsets d_e.
    pub edges: Vec<(Other, Vec<f64>)>,
    /// `Some(weight)`: soft with slack rho >= 0 costed weight rho^2; `None`: hard.
    pub slack: Option<f64>,
}

/// The structure of a program: fixed for its whole life.
#[derive(Clone)]
pub struct ProgramSpec {
    /// Horizon Tp.
    pub tp: usize,
    /// The agents whose inputs and states are variables.
    pub blocks: Vec<Block>,
    /// The coupling terms of the cost.
    pub cost_edges: Vec<CostEdge>,
    /// The terminal DCLF groups.
    pub terminal: Vec<TerminalGroup>,
}

/// What changes from one step to the next, for one block.
#[derive(Clone, Debug)]
pub struct BlockInput {
    /// Measured state.
    pub x0: Vec<f64>,
    /// Initial guess u(0..Tp-1).
    pub u_guess: Vec<f64>,
    /// The block's own estimate x^a(0..=Tp) (compatibility), empty if unused.
    pub estimate: Vec<f64>,
    /// Compatibility bound (infinite: inactive).
    pub eta: f64,
    /// Input reference: the cost is ||u - u_ref||_R^2 (zeros: min-norm).
    pub u_ref: Vec<f64>,
    /// The neighbours' reaches at the block's guards (`solver/reach.rs`),
    /// one per avoidance barrier in barrier order; missing ones mean the
    /// neighbour follows its estimate exactly.
    pub reaches: Vec<Reach>,
    /// The neighbours' commitments (`commitment.rs`), one per avoidance
    /// barrier in barrier order: positions from stage 0, flattened; empty
    /// (or missing) where none is heard, and the reach guards that neighbour.
    pub commitments: Vec<Vec<f64>>,
}

impl Default for BlockInput {
    /// Empty, without a compatibility bound.
    fn default() -> Self {
        BlockInput {
            x0: Vec::new(),
            u_guess: Vec::new(),
            estimate: Vec::new(),
            eta: f64::INFINITY,
            u_ref: Vec::new(),
            reaches: Vec::new(),
            commitments: Vec::new(),
        }
    }
}

impl BlockInput {
    /// A block at `x0` with guess `u_guess` and input reference `u_ref`.
    pub fn at(x0: &[f64], u_guess: &[f64], u_ref: Vec<f64>) -> BlockInput {
        BlockInput {
            x0: x0.to_vec(),
            u_guess: u_guess.to_vec(),
            u_ref,
            ..BlockInput::default()
        }
    }
}

/// What changes from one step to the next: each block's part, and what
/// blocks share.
#[derive(Clone, Debug, Default)]
pub struct StepInput {
    /// Each block's part, in block order.
    pub blocks: Vec<BlockInput>,
    /// Trajectories x(0..=Tp) referred to by `Other::Target`.
    pub targets: Vec<Vec<f64>>,
    /// Bound of each terminal group.
    pub beta: Vec<f64>,
    /// Added to the states of every target where the cost and the terminal
    /// set read it: a deadlock detour moves the agent's references
    /// (`controllers/detour.rs`), while the safety rows read the others'
    /// trajectories as they are. Empty: no shift.
    pub reference_shift: Vec<f64>,
}

impl StepInput {
    /// The reference shift of state j (0 without one).
    pub fn shift(&self, j: usize) -> f64 {
        self.reference_shift.get(j).copied().unwrap_or(0.0)
    }
}
