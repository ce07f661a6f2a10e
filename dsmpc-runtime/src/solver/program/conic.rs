//! The conic solver: Clarabel set up once per program and updated by value,
//! min 1/2 s'Ps + q's  s.t.  As + t = b, t in K, for the step s = z - origin
//! from the linearisation point, so that none of its data grows with the
//! distance from the origin (its stopping tests are relative to the size of
//! the data and of the cost, whose constant part is dropped).

use crate::solver::settings::ConicSettings;
use crate::solver::status::{ConicFailure, ConicStatus};
use crate::sparse::{add_product, add_symmetric_product, add_transpose_product, Pattern, RowSubset};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Clarabel with the fixed parts of a program: P, the pattern of A, the cones.
pub struct Conic {
    p: CscMatrix<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: ConicSettings,
    solver: Option<DefaultSolver<f64>>,
    /// q and b of the step z - origin.
    step_q: Vec<f64>,
    step_b: Vec<f64>,
    /// Interior-point iterations of the last solve, retries included.
    iterations: u32,
    /// The multipliers z of this solve, if it succeeded (empty: it did not).
    duals: Vec<f64>,
    /// Those of the last solve that succeeded, kept from step to step.
    last_duals: Vec<f64>,
    /// P's values as Clarabel gets them: the cost's with the dynamics'
    /// curvature (`curvature.rs`; empty: the cost's), and whether they changed.
    model_p: Vec<f64>,
    model_p_changed: bool,
    /// The rows the solver is set up with (`screen.rs`), as a matrix, their
    /// right-hand side and their cones.
    kept: Vec<bool>,
    subset: RowSubset,
    subset_b: Vec<f64>,
    subset_cones: Vec<SupportedConeT<f64>>,
    /// Clarabel setups so far.
    setups: usize,
}

impl Conic {
    /// A solver for programs with Hessian `p` and cones `cones`, set up at the first solve.
    pub fn new(p: CscMatrix<f64>, cones: Vec<SupportedConeT<f64>>, settings: ConicSettings) -> Conic {
        Conic {
            p,
            cones,
            settings,
            solver: None,
            step_q: Vec::new(),
            step_b: Vec::new(),
            iterations: 0,
            duals: Vec::new(),
            last_duals: Vec::new(),
            model_p: Vec::new(),
            model_p_changed: false,
            kept: Vec::new(),
            subset: RowSubset::default(),
            subset_b: Vec::new(),
            subset_cones: Vec::new(),
            setups: 0,
        }
    }

    /// Clarabel setups so far: the first solve's, one per change of the
    /// rows kept, and the retries'.
    pub fn setups(&self) -> usize {
        self.setups
    }

    /// The multipliers of the last solve that succeeded (empty: none yet).
    pub fn last_duals(&self) -> &[f64] {
        &self.last_duals
    }

    /// The multipliers of this solve, for the KKT test to express them in
    /// the program as assembled at the next iterate (`Program::kkt`).
    pub fn duals_mut(&mut self) -> &mut [f64] {
        &mut self.duals
    }

    /// The cost's Hessian P (upper triangle): the stationarity test and the
    /// gradient at the linearisation point take it, not the curvature.
    pub fn cost_hessian(&self) -> &CscMatrix<f64> {
        &self.p
    }

    /// P's values for the next solves: the cost's plus the curvature.
    pub fn set_model_hessian(&mut self, values: &[f64]) {
        self.model_p.clear();
        self.model_p.extend_from_slice(values);
        self.model_p_changed = true;
    }

    /// The KKT conditions of the program at the step 0 from `origin`, with
    /// the multipliers z of the last solve: stationarity |q + P origin + A'z|
    /// and complementarity |z_i s_i| (s = b - A origin; per cone for the
    /// second-order ones), each the largest entry relative to 1 + |q + P
    /// origin| over the columns marked `scaled` (a slack's large linear
    /// cost would loosen the test by its weight). `None` without
    /// multipliers. The primal side is the rollout's (the convex iteration
    /// checks it there).
    pub fn kkt(&mut self, q: &[f64], a: &Pattern, b: &[f64], origin: &[f64], scaled: &[bool]) -> Option<(f64, f64)> {
        if self.duals.len() != b.len() {
            return None;
        }
        self.step_q.clear();
        self.step_q.extend_from_slice(q);
        add_symmetric_product(&self.p, origin, &mut self.step_q);
        let scale = 1.0
            + (self.step_q.iter().zip(scaled))
                .filter(|(_, &s)| s)
                .fold(0.0, |m: f64, (v, _)| m.max(v.abs()));
        add_transpose_product(&a.matrix, &self.duals, &mut self.step_q);
        let stationarity = self.step_q.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        self.step_b.clear();
        self.step_b.extend_from_slice(b);
        add_product(&a.matrix, origin, -1.0, &mut self.step_b);
        let (z, s) = (&self.duals, &self.step_b);
        let mut complementarity: f64 = 0.0;
        let mut row = 0;
        for cone in &self.cones {
            let (n, per_row) = match cone {
                SupportedConeT::ZeroConeT(n) => {
                    row += n;
                    continue;
                }
                SupportedConeT::NonnegativeConeT(n) => (*n, true),
                SupportedConeT::SecondOrderConeT(n) => (*n, false),
                _ => return None,
            };
            let products = (row..row + n).map(|i| z[i] * s[i]);
            complementarity = complementarity.max(if per_row {
                products.fold(0.0, |m, v| m.max(v.abs()))
            } else {
                products.sum::<f64>().abs()
            });
            row += n;
        }
        Some((stationarity / scale, complementarity / scale))
    }

    /// Clarabel's interior-point iterations in the last [`Conic::solve`],
    /// summed over its retries.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// Solves min 1/2 z'Pz + q'z s.t. Az + s = b, s in K for the step from
    /// `origin`, whose right-hand side b - A origin is `step_b`, into `z`,
    /// with the rows where `kept` is false left out (inequality rows, and
    /// whole second-order cones).
    pub fn solve(
        &mut self,
        q: &[f64],
        a: &Pattern,
        step_b: &[f64],
        origin: &[f64],
        kept: &[bool],
        z: &mut [f64],
    ) -> ConicStatus {
        if self.kept != kept {
            self.kept.clear();
            self.kept.extend_from_slice(kept);
            self.subset.select(&a.matrix, kept);
            self.subset_cones.clear();
            let mut row = 0;
            for cone in &self.cones {
                let n = rows_of(cone);
                let rows = kept[row..row + n].iter().filter(|&&k| k).count();
                match cone {
                    _ if rows == 0 => {}
                    SupportedConeT::NonnegativeConeT(_) => {
                        self.subset_cones.push(SupportedConeT::NonnegativeConeT(rows))
                    }
                    _ => {
                        debug_assert_eq!(rows, n, "a second-order cone is left out whole or kept");
                        self.subset_cones.push(cone.clone());
                    }
                }
                row += n;
            }
            self.solver = None;
        } else {
            self.subset.gather(&a.matrix);
        }
        // A solver set up (and equilibrated) for earlier data can lose accuracy
        // on very different values: then set up afresh for these values, and
        // as a last resort with the other equilibration choice (the cases that
        // need each: `docs/reliability.md#solver-retries`).
        let preferred = self.settings.equilibrate;
        let reused = self.solver.is_some();
        self.iterations = 0;
        self.duals.clear();
        let mut status = self.solve_once(q, step_b, origin, z, preferred);
        if reused && matches!(status, ConicStatus::Failed(_)) {
            self.solver = None;
            status = self.solve_once(q, step_b, origin, z, preferred);
        }
        if matches!(status, ConicStatus::Failed(_)) {
            self.solver = None;
            status = self.solve_once(q, step_b, origin, z, !preferred);
            self.solver = None;
        }
        status
    }

    fn solve_once(
        &mut self,
        q: &[f64],
        step_b: &[f64],
        origin: &[f64],
        z: &mut [f64],
        equilibrate: bool,
    ) -> ConicStatus {
        self.step_q.clear();
        self.step_q.extend_from_slice(q);
        add_symmetric_product(&self.p, origin, &mut self.step_q);
        self.subset_b.clear();
        self.subset_b.extend(self.subset.rows.iter().map(|&r| step_b[r]));
        let (step_q, step_b, a) = (&self.step_q, &self.subset_b, &self.subset.matrix);
        let model_p_changed = std::mem::take(&mut self.model_p_changed);
        let solver = match &mut self.solver {
            Some(solver) => {
                if model_p_changed && solver.update_P(&self.model_p).is_err() {
                    return ConicStatus::Failed(ConicFailure::UpdateRejected);
                }
                let updated = solver
                    .update_q(step_q)
                    .and_then(|_| solver.update_A(&a.nzval))
                    .and_then(|_| solver.update_b(step_b));
                if updated.is_err() {
                    return ConicStatus::Failed(ConicFailure::UpdateRejected);
                }
                solver
            }
            None => {
                let settings = DefaultSettings {
                    verbose: false,
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    equilibrate_enable: equilibrate,
                    max_iter: self.settings.max_iter,
                    tol_gap_abs: self.settings.tol_gap_abs,
                    tol_gap_rel: self.settings.tol_gap_rel,
                    tol_feas: self.settings.tol_feas,
                    iterative_refinement_enable: self.settings.iterative_refinement,
                    ..DefaultSettings::default()
                };
                let mut p = self.p.clone();
                if !self.model_p.is_empty() {
                    p.nzval.copy_from_slice(&self.model_p);
                }
                match DefaultSolver::new(&p, step_q, a, step_b, &self.subset_cones, settings) {
                    Ok(s) => {
                        self.setups += 1;
                        self.solver.insert(s)
                    }
                    Err(_) => return ConicStatus::Failed(ConicFailure::SetupRejected),
                }
            }
        };
        solver.solve();
        self.iterations += solver.solution.iterations;
        let status = match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => ConicStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => ConicStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => ConicStatus::IterationLimit,
            SolverStatus::NumericalError => ConicStatus::Failed(ConicFailure::NumericalError),
            // The iterate is kept when it is finite: the convex iteration checks
            // every constraint on the true rollout anyway, so an imprecise
            // solve is judged by what it does, not by its certificate.
            SolverStatus::InsufficientProgress if solver.solution.x.iter().all(|v| v.is_finite()) => {
                ConicStatus::Solved
            }
            SolverStatus::InsufficientProgress => ConicStatus::Failed(ConicFailure::InsufficientProgress),
            _ => ConicStatus::Failed(ConicFailure::Unexpected),
        };
        if status == ConicStatus::Solved {
            for ((z, step), origin) in z.iter_mut().zip(&solver.solution.x).zip(origin) {
                *z = step + origin;
            }
            // A row left out has multiplier zero.
            self.duals.clear();
            self.duals.resize(self.kept.len(), 0.0);
            for (&r, &y) in self.subset.rows.iter().zip(&solver.solution.z) {
                self.duals[r] = y;
            }
            self.last_duals.clear();
            self.last_duals.extend_from_slice(&self.duals);
        }
        status
    }
}

/// The rows of a cone of the kinds a program has.
pub fn rows_of(cone: &SupportedConeT<f64>) -> usize {
    match cone {
        SupportedConeT::ZeroConeT(n) | SupportedConeT::NonnegativeConeT(n) | SupportedConeT::SecondOrderConeT(n) => *n,
        _ => unreachable!("programs have zero, nonnegative and second-order cones only"),
    }
}
