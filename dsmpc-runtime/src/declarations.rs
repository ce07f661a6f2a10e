//! The interface between generated code and the runtime.
//!
//! The macros emit a unit type per declaration (`Model`, `Barrier`,
//! `Lyapunov`) with typed, fixed-size functions and constants, and implement
//! these object-safe traits on slices so the runtime can hold models chosen
//! at run time (from a scenario file). Matrices are column-major, as in
//! nalgebra. Slices of the wrong length are a programming error and panic.

/// Structure class of a generated function in its decision variables,
/// ordered from most to least special.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Structure {
    /// Does not depend on the variables.
    Constant,
    /// Affine: one linearisation is exact.
    Affine,
    /// Quadratic with a constant positive semidefinite Hessian.
    ConvexQuadratic,
    /// Anything else: linearise at every iterate.
    General,
}

/// What a barrier encodes, declared next to its model in
/// `#[barrier(model = path, role)]`; indices are into the barrier's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BarrierRole {
    /// A constraint on the state whose geometry the runtime does not know
    /// (no role argument): usable as an obstacle, measured by h itself.
    General,
    /// Outside a disk (ball in 3-D): `circle(center = [cx, cy], radius = r)`.
    Circle {
        /// The centre's parameters, one per position state.
        center: &'static [usize],
        /// The radius parameter.
        radius: usize,
    },
    /// On the allowed side of a line (plane):
    /// `wall(normal = [nx, ny], offset = o)`, normal . p - o >= 0.
    Wall {
        /// The normal's parameters, one per position state.
        normal: &'static [usize],
        /// The offset parameter.
        offset: usize,
    },
    /// A distance to another agent:
    /// `between_agents(other = [qx, qy], distance = dmin)`. The runtime fills
    /// `other` with the other agent's position at every stage and `distance`
    /// with the distance to keep.
    BetweenAgents {
        /// The other agent's position parameters, one per position state.
        other: &'static [usize],
        /// The distance parameter.
        distance: usize,
    },
}

/// A discrete-time model x+ = f(x, u, p) declared with `#[model]`.
pub trait VehicleModel: Send + Sync {
    /// Name of the declaring module.
    fn name(&self) -> &'static str;
    /// The declaration's identity (a hash of its tokens): what barriers and
    /// Lyapunov functions are matched by; names are for files and messages.
    fn id(&self) -> u64;
    /// Where it is declared (`my_crate::fleet::vehicle`), for messages.
    fn module_path(&self) -> &'static str;
    /// State names, in vector order.
    fn state_names(&self) -> &'static [&'static str];
    /// Input names, in vector order.
    fn input_names(&self) -> &'static [&'static str];
    /// Run-time parameter names, in vector order.
    fn param_names(&self) -> &'static [&'static str];
    /// Indices of the position states (2 or 3, declared with
    /// `#[model(position = [..])]`; empty when undeclared): what obstacles,
    /// inter-agent distances, metrics and figures measure.
    fn position(&self) -> &'static [usize];
    /// Structure of f in (x, u).
    fn structure(&self) -> Structure;
    /// Entries of df/dx and df/du (column-major) that are not identically
    /// zero: the runtime's sparsity pattern.
    fn jacobian_pattern(&self) -> (&'static [bool], &'static [bool]);
    /// Number of states.
    fn nx(&self) -> usize {
        self.state_names().len()
    }
    /// Number of inputs.
    fn nu(&self) -> usize {
        self.input_names().len()
    }
    /// x+ = f(x, u, p) into `out`.
    fn step(&self, x: &[f64], u: &[f64], p: &[f64], out: &mut [f64]);
    /// f(x, u, p), df/dx and df/du (column-major) in one pass.
    fn linearize(&self, x: &[f64], u: &[f64], p: &[f64], fx: &mut [f64], dfdx: &mut [f64], dfdu: &mut [f64]);
    /// Whether the model declares a backup policy ([`VehicleModel::backup`]).
    fn has_backup(&self) -> bool {
        false
    }
    /// The backup policy (`fn backup` in the model, `docs/method.md#backup`):
    /// u = pi(x, p) for the input box [lo, hi] into `u` and du/dx (nu x nx,
    /// column-major) into `dudx`. Returns false, writing nothing, for a
    /// model that declares none.
    #[allow(clippy::too_many_arguments)]
    fn backup(&self, x: &[f64], p: &[f64], lo: &[f64], hi: &[f64], u: &mut [f64], dudx: &mut [f64]) -> bool {
        let _ = (x, p, lo, hi, u, dudx);
        false
    }
}

/// A barrier h(x, p) >= 0 of relative degree m, declared with `#[barrier]`.
///
/// `mp` are the model's parameters, `p` the barrier's, `phi[l - 1]` the
/// class-K gain of level l of the psi chain (`docs/method.md#psi-chain`).
#[allow(clippy::too_many_arguments)]
pub trait SafetyBarrier: Send + Sync {
    /// Name of the declaring module.
    fn name(&self) -> &'static str;
    /// Name of the model the barrier was declared for.
    fn model_name(&self) -> &'static str;
    /// [`VehicleModel::id`] of that model.
    fn model_id(&self) -> u64;
    /// Barrier parameter names.
    fn param_names(&self) -> &'static [&'static str];
    /// What the barrier encodes (declared with `#[barrier(model = .., role)]`).
    fn role(&self) -> BarrierRole;
    /// Discrete-time relative degree m.
    fn relative_degree(&self) -> usize;
    /// Structure of psi_m in (x, u).
    fn psi_structure(&self) -> Structure;
    /// Entries of d psi_m / d(x, u) and of dh/dx that are not identically zero.
    fn gradient_pattern(&self) -> (&'static [bool], &'static [bool]);
    /// psi_0 = h, ..., psi_m into `out` (m + 1 values).
    fn psi(&self, x: &[f64], u: &[f64], mp: &[f64], p: &[f64], phi: &[f64], out: &mut [f64]);
    /// psi_m with its gradients in x and u.
    fn psi_m_gradient(
        &self,
        x: &[f64],
        u: &[f64],
        mp: &[f64],
        p: &[f64],
        phi: &[f64],
        gx: &mut [f64],
        gu: &mut [f64],
    ) -> f64;
    /// h with its gradient in x.
    fn h_gradient(&self, x: &[f64], p: &[f64], gx: &mut [f64]) -> f64;
}

/// A convex quadratic Lyapunov function v(y, p) of an edge's formation error,
/// declared with `#[lyapunov]`.
pub trait LyapunovFunction: Send + Sync {
    /// Name of the declaring module.
    fn name(&self) -> &'static str;
    /// Name of the model whose state y is laid out as.
    fn model_name(&self) -> &'static str;
    /// [`VehicleModel::id`] of that model.
    fn model_id(&self) -> u64;
    /// Parameter names.
    fn param_names(&self) -> &'static [&'static str];
    /// v(y).
    fn value(&self, y: &[f64], p: &[f64]) -> f64;
    /// v(y) with its gradient and Hessian (column-major).
    fn derivatives(&self, y: &[f64], p: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64;
}
