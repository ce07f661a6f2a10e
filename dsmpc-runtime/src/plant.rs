//! The plant of an agent where it is not its model: the world a simulated
//! run steps with the controllers' inputs (`world.rs`), declared per agent
//! (`[agents.plant]`, `[defaults.plant]`; `docs/reference/scenario-format.md#plant`).
//! Its disturbance and noise bounds are also what the barrier rows are made
//! robust against (`solver/program/robust.rs`).

/// How the process disturbance of each step is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DisturbanceKind {
    /// Zero-mean, uniform in [-bound, bound] per state, drawn each step.
    #[default]
    Uniform,
    /// The bound itself at every step: a constant push (a slope, a current,
    /// a steady wind), the worst case for a tube.
    Bias,
}

impl DisturbanceKind {
    /// Its name in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            DisturbanceKind::Uniform => "uniform",
            DisturbanceKind::Bias => "bias",
        }
    }

    /// The kind of a scenario file's name.
    pub fn parse(name: &str) -> Option<DisturbanceKind> {
        match name {
            "uniform" => Some(DisturbanceKind::Uniform),
            "bias" => Some(DisturbanceKind::Bias),
            _ => None,
        }
    }
}

/// One agent's plant: x(t+1) = f_plant(x(t), gain * a(t)) + w(t), measured
/// as x(t) + v(t), where a(t) is the input commanded `delay` steps earlier
/// passed through a first-order lag of time constant `lag`.
#[derive(Clone, Debug, PartialEq)]
pub struct Plant {
    /// The plant's model parameters (the model's where not declared otherwise).
    pub params: Vec<f64>,
    /// Per input: the input the plant receives is this times the command.
    pub input_gain: Vec<f64>,
    /// Per state: the bound of the process disturbance |w_j| (0: none).
    pub disturbance: Vec<f64>,
    /// How w is drawn.
    pub disturbance_kind: DisturbanceKind,
    /// The disturbance the plant applies is this times the bound declared
    /// (1: as declared; above 1, an excess the rows are not made robust
    /// against, to see what is only best effort).
    pub excess: f64,
    /// Per state: the bound of the measurement noise |v_j| (uniform; 0: none).
    pub noise: Vec<f64>,
    /// Time constant of the actuators' first-order lag (s; 0: none).
    pub lag: f64,
    /// Steps between a command and the plant receiving it (0: none).
    pub delay: usize,
    /// Seed of the agent's disturbance and noise.
    pub seed: u64,
}

impl Plant {
    /// The model itself, as a plant: its parameters, no gain error,
    /// disturbance, noise, lag or delay.
    pub fn nominal(params: &[f64], nx: usize, nu: usize) -> Plant {
        Plant {
            params: params.to_vec(),
            input_gain: vec![1.0; nu],
            disturbance: vec![0.0; nx],
            disturbance_kind: DisturbanceKind::Uniform,
            excess: 1.0,
            noise: vec![0.0; nx],
            lag: 0.0,
            delay: 0,
            seed: 0,
        }
    }

    /// The bound of what the controller's one-step prediction of state `k`
    /// as measured can miss by: the disturbance plus the noise of the two
    /// measurements it spans (`docs/method.md#robust-rows`).
    pub fn prediction_error_bound(&self, k: usize) -> f64 {
        self.disturbance[k] + 2.0 * self.noise[k]
    }

    /// Whether the rows must be made robust: a disturbance or a noise is
    /// declared.
    pub fn is_uncertain(&self) -> bool {
        (0..self.disturbance.len()).any(|k| self.prediction_error_bound(k) > 0.0)
    }
}
