#![allow(dead_code)] // the declarations' typed functions go unused here
//! Tiny programs whose solutions are known by hand: a scalar vehicle
//! x+ = x + u (affine, so one linearisation is exact), one stage.

use super::*;
use crate::problem::{Agent, BarrierUse, Weight};
use approx::assert_relative_eq;
use nalgebra::DMatrix;

#[crate::model]
mod line {
    pub struct State {
        pub x: f64,
    }
    pub struct Input {
        pub u: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State { x: x.x + u.u }
    }
}

/// h = x - floor >= 0: relative degree 1.
#[crate::barrier(model = line)]
mod above {
    use super::line::State;
    pub struct Params {
        pub floor: f64,
    }
    pub fn h(x: &State, p: &Params) -> f64 {
        x.x - p.floor
    }
}

#[crate::lyapunov(model = line)]
mod square {
    use super::line::State;
    pub fn v(y: &State) -> f64 {
        y.x * y.x
    }
}

fn agent(u_max: f64, barriers: Vec<BarrierUse>) -> Agent {
    Agent {
        name: "a".into(),
        model: &line::Model,
        params: Vec::new(),
        x0: vec![0.0],
        x_min: vec![f64::NEG_INFINITY],
        x_max: vec![f64::INFINITY],
        u_min: vec![-u_max],
        u_max: vec![u_max],
        q: Weight::identity(1),
        r: Weight::identity(1),
        k: DMatrix::zeros(1, 1),
        lyapunov: &square::Lyapunov,
        lyapunov_params: Vec::new(),
        barriers,
        encounters: None,
        plant: None,
    }
}

/// One block over Tp = 1, optionally drawn to a target trajectory at 1 and
/// bounded by a hard terminal group v(x(1) - 1) <= beta.
fn program(agent: Agent, target: bool, terminal: bool) -> Program {
    let spec = ProgramSpec {
        tp: 1,
        blocks: vec![Block {
            agent,
            safety: SafetyForm::Dhcbf,
            compatibility: false,
            terminal_weight: None,
        }],
        cost_edges: target
            .then(|| CostEdge {
                block: 0,
                other: Other::Target(0),
                offset: vec![0.0],
            })
            .into_iter()
            .collect(),
        terminal: terminal
            .then(|| TerminalGroup {
                block: 0,
                edges: vec![(Other::Target(0), vec![0.0])],
                slack: None,
            })
            .into_iter()
            .collect(),
    };
    Program::new(spec, ConicSettings::default(), true, 0, 0)
}

/// The step input at x(0) = x0 from the guess u = 0, with the target
/// trajectory standing at `target` and terminal bounds `beta`.
fn step_input(x0: f64, target: f64, beta: Vec<f64>) -> StepInput {
    StepInput {
        blocks: vec![BlockInput::at(&[x0], &[0.0], vec![0.0])],
        targets: vec![vec![target, target]],
        beta,
        reference_shift: Vec::new(),
    }
}

/// Solves at x(0) = x0 from the guess u = 0: returns (u(0), x(1)).
fn solve(p: &mut Program, x0: f64, beta: f64) -> (f64, f64) {
    let input = step_input(x0, 1.0, vec![beta]);
    p.assemble(&[vec![0.0]], &[vec![x0, x0]], &[Vec::new()], &input, &[100.0]);
    let mut z = vec![0.0; p.n()];
    assert_eq!(p.solve(&mut z), ConicStatus::Solved);
    (z[0], z[1])
}

#[test]
fn unconstrained_the_input_splits_the_distance_to_the_target() {
    // min u^2 + (x(1) - 1)^2 with x(1) = u: u = 1/2.
    let (u, x1) = solve(&mut program(agent(10.0, Vec::new()), true, false), 0.0, 0.0);
    assert_relative_eq!(u, 0.5, epsilon = 1e-7);
    assert_relative_eq!(x1, 0.5, epsilon = 1e-7);
}

#[test]
fn an_active_input_bound_holds_the_input_at_the_bound() {
    let (u, x1) = solve(&mut program(agent(0.2, Vec::new()), true, false), 0.0, 0.0);
    assert_relative_eq!(u, 0.2, epsilon = 1e-7);
    assert_relative_eq!(x1, 0.2, epsilon = 1e-7);
}

#[test]
fn the_dhcbf_row_stops_the_descent_where_psi_1_is_zero() {
    // From x(0) = 0.5 towards a target at 1 the barrier is idle; pulled
    // down to -1 instead, psi_1 = (0.5 + u - 0.3) - (1 - 0.5)(0.5 - 0.3)
    // = 0.1 + u >= 0 binds: u = -0.1 where the free optimum is -0.75.
    let floor = BarrierUse {
        label: "floor".into(),
        barrier: &above::Barrier,
        params: vec![0.3],
        phi: vec![0.5],
        neighbour: None,
    };
    let mut p = program(agent(10.0, vec![floor]), true, false);
    let input = step_input(0.5, -1.0, Vec::new());
    p.assemble(&[vec![0.0]], &[vec![0.5, 0.5]], &[Vec::new()], &input, &[100.0]);
    let mut z = vec![0.0; p.n()];
    assert_eq!(p.solve(&mut z), ConicStatus::Solved);
    assert_relative_eq!(z[0], -0.1, epsilon = 1e-7);
    assert_relative_eq!(z[1], 0.4, epsilon = 1e-7);
    // Relaxed, the safety rows let the free optimum through.
    let saved = p.relax(Group::Safety(SafetyForm::Dhcbf));
    assert_eq!(p.solve(&mut z), ConicStatus::Solved);
    assert_relative_eq!(z[0], -0.75, epsilon = 1e-6);
    p.restore(saved);
}

#[test]
fn the_terminal_cone_is_exact_for_the_quadratic_lyapunov_function() {
    // min u^2 s.t. (x(1) - 1)^2 <= 0.01: x(1) = u = 0.9 exactly, from any
    // linearisation point (the cone is centred there).
    for x0 in [0.0, 0.3] {
        let (u, x1) = solve(&mut program(agent(10.0, Vec::new()), false, true), x0, 0.01);
        assert_relative_eq!(x1, 0.9, epsilon = 1e-7);
        assert_relative_eq!(u, 0.9 - x0, epsilon = 1e-7);
    }
}

#[test]
fn a_terminal_bound_out_of_reach_is_infeasible() {
    // |x(1) - 1| <= 0.1 with |u| <= 0.2 from x(0) = 0.
    let mut p = program(agent(0.2, Vec::new()), false, true);
    let input = step_input(0.0, 1.0, vec![0.01]);
    p.assemble(&[vec![0.0]], &[vec![0.0, 0.0]], &[Vec::new()], &input, &[100.0]);
    let mut z = vec![0.0; p.n()];
    assert_eq!(p.solve(&mut z), ConicStatus::Infeasible);
    p.relax(Group::Terminal);
    assert_eq!(p.solve(&mut z), ConicStatus::Solved);
}

#[test]
fn the_convex_iteration_solves_an_affine_program_in_one_solve() {
    use crate::solver::convex_iteration::ConvexIteration;
    use crate::solver::settings::IterationSettings;
    let spec = program(agent(10.0, Vec::new()), true, false).spec;
    let mut iteration = ConvexIteration::new(spec, IterationSettings::default());
    let input = step_input(0.0, 1.0, Vec::new());
    let solution = iteration.solve(&input);
    assert_eq!(solution.status, crate::solver::status::SolveStatus::Solved);
    assert_eq!(solution.solves, 1, "one linearisation is exact");
    assert_relative_eq!(solution.u[0][0], 0.5, epsilon = 1e-7);
    assert_relative_eq!(solution.x[0][1], 0.5, epsilon = 1e-7);
}

#[test]
fn settings_out_of_range_are_named() {
    use crate::solver::settings::IterationSettings;
    assert_eq!(IterationSettings::default().validate(), Ok(()));
    let mut s = IterationSettings::default();
    s.conic.tol_feas = -1.0;
    assert_eq!(
        s.validate().unwrap_err().to_string(),
        "tol_feas: must be in (0, 1), found -1"
    );
    s = IterationSettings {
        step_tolerance: f64::NAN,
        ..IterationSettings::default()
    };
    assert_eq!(s.validate().unwrap_err().setting, "step_tolerance");
}

/// x+ = x + (u x - x^3) / 10: Hess f = [[-0.6 x, 0.1], [0.1, 0]] in (x, u).
#[crate::model]
mod bend {
    pub struct State {
        pub x: f64,
    }
    pub struct Input {
        pub u: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State {
            x: x.x + 0.1 * (u.u * x.x - x.x * x.x * x.x),
        }
    }
}

#[test]
fn the_curvature_is_the_dynamics_lagrangian_hessian_made_positive_semidefinite_with_the_stage_cost() {
    let (x1, y1) = (0.7, -3.0);
    // Stage 1's -y Hess f(x(1)): one negative eigenvalue.
    let h = DMatrix::from_row_slice(2, 2, &[-0.6 * x1, 0.1, 0.1, 0.0]) * -y1;
    assert!(h.clone().symmetric_eigen().eigenvalues.min() < 0.0);
    // Without a target the stage's cost is 2R on u(1) alone, and the sum
    // with it is indefinite: it is projected. With one, 2Q on x(1) as well
    // makes the sum positive definite: the curvature is kept whole.
    for target in [false, true] {
        let spec = ProgramSpec {
            tp: 2,
            blocks: vec![Block {
                agent: Agent {
                    model: &bend::Model,
                    ..agent(10.0, Vec::new())
                },
                safety: SafetyForm::Dhcbf,
                compatibility: false,
                terminal_weight: None,
            }],
            cost_edges: (target.then(|| CostEdge {
                block: 0,
                other: Other::Target(0),
                offset: vec![0.0],
            }))
            .into_iter()
            .collect(),
            terminal: Vec::new(),
        };
        let cols = layout::Columns::new(&spec, 0);
        let p = cost::hessian(&spec, &cols, true);
        let mut curvature = curvature::Curvature::new(&spec, &cols, &p);
        // Multipliers of x(1) - f(x(0), u(0)) = 0 and x(2) - f(x(1), u(1)) = 0.
        let duals = [2.0, y1];
        let values = curvature
            .assemble(&spec, &[vec![0.2, -0.4]], &[vec![0.5, x1, 0.0]], &duals, &p)
            .to_vec();
        let added = |r: usize, c: usize| {
            let (r, c) = (r.min(c), r.max(c));
            let at = (p.colptr[c]..p.colptr[c + 1]).find(|&k| p.rowval[k] == r).unwrap();
            values[at] - p.nzval[at]
        };
        // Stage 0 has only u(0), whose second derivative vanishes.
        assert_eq!(added(cols.u(0, 0, 0), cols.u(0, 0, 0)), 0.0);
        let local = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![if target { 2.0 } else { 0.0 }, 2.0]));
        let eig = (&h + &local).symmetric_eigen();
        let clipped = eig.eigenvalues.map(|l| l.max(0.0));
        let expected = &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose() - &local;
        assert_eq!(eig.eigenvalues.min() < 0.0, !target);
        if target {
            assert_relative_eq!(expected, h, epsilon = 1e-12);
        }
        let (x, u) = (cols.x(0, 1, 0), cols.u(0, 1, 0));
        assert_relative_eq!(added(x, x), expected[(0, 0)], epsilon = 1e-7);
        assert_relative_eq!(added(x, u), expected[(0, 1)], epsilon = 1e-7);
        assert_relative_eq!(added(u, u), expected[(1, 1)], epsilon = 1e-7);
    }
}

/// bend with state bounds |x| <= 3, the floor x >= -2 (phi 0.4) and inputs in [-2, 2].
fn bounded_bend() -> Agent {
    let floor = BarrierUse {
        label: "floor".into(),
        barrier: &above::Barrier,
        params: vec![-2.0],
        phi: vec![0.4],
        neighbour: None,
    };
    Agent {
        model: &bend::Model,
        x_min: vec![-3.0],
        x_max: vec![3.0],
        ..agent(2.0, vec![floor])
    }
}

#[test]
fn the_lookahead_rows_are_the_linearised_continuation() {
    // One step per segment: each row constrains a known step. bend is
    // nonlinear, so the sensitivities through the continuation matter.
    let steps = continuation::SEGMENTS;
    let spec = ProgramSpec {
        tp: 2,
        blocks: vec![Block {
            agent: bounded_bend(),
            safety: SafetyForm::Dhcbf,
            compatibility: false,
            terminal_weight: None,
        }],
        cost_edges: Vec::new(),
        terminal: Vec::new(),
    };
    let mut p = Program::new(spec, ConicSettings::default(), true, steps, 0);
    let input = StepInput {
        blocks: vec![BlockInput::at(&[0.9], &[0.0; 2], vec![0.0; 2])],
        targets: vec![vec![0.0; 3]],
        ..step_input(0.9, 0.0, Vec::new())
    };
    let (ubar, wbar) = (vec![0.3, -0.2], vec![0.5, -1.0, 1.5]);
    let rollout = |x0: f64, u: &[f64]| {
        let mut x = vec![x0];
        for &u in u {
            let mut next = [0.0];
            crate::declarations::VehicleModel::step(&bend::Model, &[*x.last().unwrap()], &[u], &[], &mut next);
            x.push(next[0]);
        }
        x
    };
    let xbar = rollout(0.9, &ubar);
    use std::slice::from_ref;
    p.assemble(from_ref(&ubar), from_ref(&xbar), from_ref(&wbar), &input, &[10.0]);
    // The rows' values: per segment c, psi_1 at continuation step c - 1
    // and the bounds 3 - x, x + 3 after step c.
    let values = |x_end: f64, w: &[f64]| -> Vec<f64> {
        let inputs: Vec<f64> = (0..steps).map(|t| w[t * continuation::BLOCKS / steps]).collect();
        let x = rollout(x_end, &inputs);
        let mut out = Vec::new();
        for c in 1..=steps {
            let (xt, ut) = (x[c - 1], inputs[c - 1]);
            let (mut gx, mut gu) = ([0.0], [0.0]);
            let psi = crate::declarations::SafetyBarrier::psi_m_gradient(
                &above::Barrier,
                &[xt],
                &[ut],
                &[],
                &[-2.0],
                &[0.4],
                &mut gx,
                &mut gu,
            );
            out.extend([psi, 3.0 - x[c], x[c] + 3.0]);
        }
        out
    };
    let l = p.blocks[0].lookahead.as_ref().unwrap();
    let (x_col, w_cols) = (p.cols.x(0, 2, 0), l.columns(1));
    // s = b - A z at z = (x(Tp), w) and tau = 0: the rows' linearisation.
    let linearised = |x_end: f64, w: &[f64]| -> Vec<f64> {
        let mut z = vec![0.0; p.n()];
        z[x_col] = x_end;
        z[w_cols.clone()].copy_from_slice(w);
        let mut s = p.b.clone();
        crate::sparse::add_product(&p.a.matrix, &z, -1.0, &mut s);
        s[l.rows()].to_vec()
    };
    let (x_end, eps) = (xbar[2], 1e-6);
    for (a, b) in linearised(x_end, &wbar).iter().zip(values(x_end, &wbar)) {
        assert_relative_eq!(*a, b, epsilon = 1e-12);
    }
    // Each direction of d = (x(Tp), w): the rows' slope against central differences.
    for j in 0..=wbar.len() {
        let shifted = |e: f64| {
            let (mut x, mut w) = (x_end, wbar.clone());
            if j == 0 {
                x += e
            } else {
                w[j - 1] += e
            }
            (x, w)
        };
        let ((xp, wp), (xm, wm)) = (shifted(eps), shifted(-eps));
        let slope: Vec<f64> = (linearised(xp, &wp).iter().zip(linearised(xm, &wm)))
            .map(|(p, m)| (p - m) / (2.0 * eps))
            .collect();
        let fd: Vec<f64> = (values(xp, &wp).iter().zip(values(xm, &wm)))
            .map(|(p, m)| (p - m) / (2.0 * eps))
            .collect();
        for (r, (a, b)) in slope.iter().zip(&fd).enumerate() {
            assert_relative_eq!(*a, *b, epsilon = 1e-6, max_relative = 1e-6);
            // Segment c's rows end at step c - 1's input: later phases do not enter.
            if j > 0 && j - 1 > (r / 3) * continuation::BLOCKS / steps {
                assert_eq!(*a, 0.0, "row {r} does not see phase {}", j - 1);
            }
        }
    }
}

/// x+ = (p + v / 10, v + (u - v^2 / 4) / 10): two states, a barrier on p
/// of relative degree 2.
#[crate::model]
mod cart {
    pub struct State {
        pub p: f64,
        pub v: f64,
    }
    pub struct Input {
        pub u: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State {
            p: x.p + 0.1 * x.v,
            v: x.v + 0.1 * (u.u - 0.25 * x.v * x.v),
        }
    }
    /// Cancels the speed and the drag in one step, within the box.
    pub fn backup(x: &State, lo: &Input, hi: &Input) -> Input {
        Input {
            u: (0.25 * x.v * x.v - 10.0 * x.v).max(lo.u).min(hi.u),
        }
    }
}

/// h = p - floor >= 0.
#[crate::barrier(model = cart)]
mod cart_floor {
    use super::cart::State;
    pub struct Params {
        pub floor: f64,
    }
    pub fn h(x: &State, p: &Params) -> f64 {
        x.p - p.floor
    }
}

/// cart with |p| <= 3, |v| <= 1.5, the floor p >= -2 and inputs in [-2, 2].
fn bounded_cart() -> Agent {
    let floor = BarrierUse {
        label: "floor".into(),
        barrier: &cart_floor::Barrier,
        params: vec![-2.0],
        phi: vec![0.4, 0.4],
        neighbour: None,
    };
    Agent {
        model: &cart::Model,
        x0: vec![0.0, 0.0],
        x_min: vec![-3.0, -1.5],
        x_max: vec![3.0, 1.5],
        q: Weight::identity(2),
        k: DMatrix::zeros(1, 2),
        ..agent(2.0, vec![floor])
    }
}

/// `agent` over Tp = 4, drawn to the origin shifted by 2.5, with
/// compatibility cones when `compatibility`.
fn screened_program(agent: Agent, screening: bool, compatibility: bool) -> Program {
    let offset = vec![0.0; agent.nx()];
    let spec = ProgramSpec {
        tp: 4,
        blocks: vec![Block {
            agent,
            safety: SafetyForm::Dhcbf,
            compatibility,
            terminal_weight: None,
        }],
        cost_edges: vec![CostEdge {
            block: 0,
            other: Other::Target(0),
            offset,
        }],
        terminal: Vec::new(),
    };
    let settings = ConicSettings {
        screening,
        ..ConicSettings::default()
    };
    Program::new(spec, settings, true, 0, 0)
}

/// Assembles `p` at the rollout of u = 0.5 from x(0) = x0, which is also
/// the estimate the compatibility cones (bound `eta`) keep the plan near.
fn assemble_screened(p: &mut Program, x0: &[f64], eta: f64) -> StepInput {
    let a = &p.spec.blocks[0].agent;
    let (nx, tp) = (a.nx(), 4);
    let mut x = x0.to_vec();
    for k in 0..tp {
        let mut next = vec![0.0; nx];
        a.model.step(&x[k * nx..], &[0.5], &a.params, &mut next);
        x.extend(next);
    }
    let input = StepInput {
        blocks: vec![BlockInput {
            estimate: x.clone(),
            eta,
            ..BlockInput::at(x0, &[0.5; 4], vec![0.0; tp])
        }],
        targets: vec![vec![2.5; (tp + 1) * nx]],
        ..step_input(0.0, 2.5, Vec::new())
    };
    p.assemble(&[vec![0.5; tp]], &[x], &[Vec::new()], &input, &[4.0]);
    input
}

/// Every row's slack b - a'z at each vertex of the input box, the states
/// given by the dynamics rows (the rows are linear in the step, so their
/// range over the box, and the least of a cone's t - |v|, is at a vertex).
fn slacks_at_the_vertices(p: &Program) -> Vec<Vec<f64>> {
    let mut a = DMatrix::zeros(p.rows(), p.n());
    let m = &p.a.matrix;
    for c in 0..m.n {
        for k in m.colptr[c]..m.colptr[c + 1] {
            a[(m.rowval[k], c)] = m.nzval[k];
        }
    }
    let mut step_b = p.b.clone();
    crate::sparse::add_product(m, &p.origin, -1.0, &mut step_b);
    let (us, xs) = (p.cols.inputs(0), p.cols.states(0));
    let (nu, nx) = (us.len(), xs.len());
    let dynamics = a.view((0, xs.start), (nx, nx)).into_owned().lu();
    let agent = &p.spec.blocks[0].agent;
    let vertex = |v: usize| {
        let mut step = nalgebra::DVector::zeros(p.n());
        for (k, c) in us.clone().enumerate() {
            let j = k % agent.nu();
            let u = if v >> k & 1 == 1 {
                agent.u_max[j]
            } else {
                agent.u_min[j]
            };
            step[c] = u - p.origin[c];
        }
        let rhs = nalgebra::DVector::from_fn(nx, |i, _| step_b[i])
            - a.view((0, us.start), (nx, nu)) * step.rows(us.start, nu);
        step.rows_mut(xs.start, nx).copy_from(&dynamics.solve(&rhs).unwrap());
        let values = &a * &step;
        (0..p.rows()).map(|r| step_b[r] - values[r]).collect()
    };
    (0..1 << nu).map(vertex).collect()
}

/// Screens `agent`'s state bound and safety rows at each start in turn and
/// checks each against its slack over the box from the vertices; returns
/// how many were left out and kept, and the program.
fn screen_rows_from(agent: Agent, starts: &[&[f64]]) -> (usize, usize, Program) {
    let mut p = screened_program(agent, true, false);
    let rows: Vec<usize> = p.blocks[0].states.rows().chain(p.blocks[0].safety.rows()).collect();
    let (mut dropped, mut kept) = (0, 0);
    for x0 in starts {
        assemble_screened(&mut p, x0, f64::INFINITY);
        let before = p.screen.kept().to_vec();
        p.screen.update(&p.a, &p.b, &p.origin, &p.cols);
        let vertices = slacks_at_the_vertices(&p);
        for &r in &rows {
            let least = vertices.iter().map(|s| s[r]).fold(f64::INFINITY, f64::min);
            let most = vertices.iter().map(|s| s[r]).fold(f64::NEG_INFINITY, f64::max);
            let reach = (most - least) / 2.0;
            let (slack, screen_reach) = p.screen.margin_and_reach(&p.a, r).expect("a candidate row");
            assert_relative_eq!(slack, least, epsilon = 1e-9, max_relative = 1e-9);
            assert_relative_eq!(screen_reach, reach, epsilon = 1e-9, max_relative = 1e-9);
            let leave_out = if before[r] {
                least > screen::HYSTERESIS * reach + 1e-9
            } else {
                least >= -1e-9
            };
            let x0 = x0.to_vec();
            assert_eq!(
                p.screen.kept()[r],
                !leave_out,
                "x0 {x0:?}, row {r}: slack over the box in [{least}, {most}]"
            );
            if p.screen.kept()[r] {
                kept += 1;
            } else {
                dropped += 1;
                assert!(least >= 0.0, "row {r} left out though it can bind");
            }
        }
        // The rows that make the box always stay.
        assert!(p.blocks[0]
            .inputs
            .rows(p.spec.blocks[0].agent.nu(), 4)
            .all(|r| p.screen.kept()[r]));
    }
    (dropped, kept, p)
}

#[test]
fn screening_leaves_out_the_rows_that_cannot_bind_over_the_input_box_and_takes_them_back() {
    // bend from 0.9, where the floor is out of reach, then from -1.9, where
    // it is not; cart (two states, the floor's psi chain of degree 2)
    // standing, then moving towards the floor.
    let (dropped, kept, p) = screen_rows_from(bounded_bend(), &[&[0.9], &[-1.9]]);
    assert!(dropped > 0 && kept > 0, "bend: {dropped} left out, {kept} kept");
    for r in p.blocks[0].safety.rows() {
        assert!(p.screen.kept()[r], "bend: floor row {r} near the floor");
    }
    let (dropped, kept, p) = screen_rows_from(bounded_cart(), &[&[0.5, 0.0], &[-1.2, -1.0]]);
    assert!(dropped > 0 && kept > 0, "cart: {dropped} left out, {kept} kept");
    assert!(
        p.blocks[0].safety.rows().any(|r| p.screen.kept()[r]),
        "cart: a floor row kept near the floor"
    );
}

#[test]
fn a_program_solved_without_the_rows_that_cannot_bind_has_the_same_optimum() {
    let solve = |screening: bool| {
        let mut p = screened_program(bounded_bend(), screening, true);
        assemble_screened(&mut p, &[0.9], 0.3);
        let mut z = vec![0.0; p.n()];
        assert_eq!(p.solve(&mut z), ConicStatus::Solved);
        let left_out = p.screen.kept().iter().filter(|k| !**k).count();
        (z, p.conic.last_duals().to_vec(), left_out)
    };
    let ((z, duals, left_out), (z_all, duals_all, none)) = (solve(true), solve(false));
    assert!(
        left_out > 0 && none == 0,
        "{left_out} rows left out with screening, {none} without"
    );
    for (a, b) in z.iter().zip(&z_all) {
        assert_relative_eq!(*a, *b, epsilon = 1e-6);
    }
    for (a, b) in duals.iter().zip(&duals_all) {
        assert_relative_eq!(*a, *b, epsilon = 1e-6);
    }
}

#[test]
fn a_compatibility_cone_the_plan_cannot_leave_is_left_out_whole() {
    let mut p = screened_program(bounded_bend(), true, true);
    let first = p.blocks[0].compatibility.as_ref().unwrap().rows().start;
    // Three cones [eta; x(k) - x^a(k)], k = 1..3; over the box x(k) moves by
    // less than 0.3 from the estimate at k = 1 and by more at k = 3.
    let cones: Vec<usize> = (0..3).map(|k| first + 2 * k).collect();
    let mut left_out = 0;
    for eta in [0.3, 5.0, 1e-3] {
        assemble_screened(&mut p, &[0.9], eta);
        let before = p.screen.kept().to_vec();
        p.screen.update(&p.a, &p.b, &p.origin, &p.cols);
        let vertices = slacks_at_the_vertices(&p);
        for &r in &cones {
            // The least of t - |v| over the box, at a vertex (concave).
            let least = (vertices.iter())
                .map(|s| s[r] - s[r + 1].abs())
                .fold(f64::INFINITY, f64::min);
            let (margin, _) = p.screen.margin_and_reach(&p.a, r).expect("a candidate cone");
            assert!(
                margin <= least + 1e-12,
                "eta {eta}, cone {r}: margin {margin} above the least {least}"
            );
            let kept = p.screen.kept();
            assert_eq!(kept[r], kept[r + 1], "a cone is left out whole");
            if !kept[r] {
                left_out += 1;
                assert!(least >= 0.0, "eta {eta}: cone {r} left out though it can bind");
            }
            if before[r] && !kept[r] {
                assert!(margin > 0.0);
            }
        }
        match eta {
            5.0 => assert!(
                cones.iter().all(|&r| !p.screen.kept()[r]),
                "eta 5: every cone out of reach"
            ),
            1e-3 => assert!(
                cones.iter().all(|&r| p.screen.kept()[r]),
                "eta 1e-3: every cone can bind"
            ),
            _ => assert!(
                !p.screen.kept()[cones[0]] && p.screen.kept()[cones[2]],
                "eta 0.3: k = 1 out, k = 3 in"
            ),
        }
    }
    assert!(left_out > 0);
}

#[test]
fn a_binding_terminal_cone_meets_the_kkt_test_at_the_solution_it_was_solved_for() {
    // min u^2 s.t. (x(1) - 1)^2 <= 0.01 from x(0) = 0: u = 0.9 in one solve
    // (affine), with mu = 9 on the cone. Assembled again at the solution,
    // the cone is centred there: its multiplier carried over as it was
    // would leave a residual of mu v'' (0.9 - 0) = 16.2 in x(1)'s column.
    let mut p = program(agent(10.0, Vec::new()), false, true);
    let (u, x1) = solve(&mut p, 0.0, 0.01);
    assert_relative_eq!(u, 0.9, epsilon = 1e-7);
    let input = step_input(0.0, 1.0, vec![0.01]);
    p.assemble(&[vec![u]], &[vec![0.0, x1]], &[Vec::new()], &input, &[100.0]);
    let z = [u, x1];
    // Within the KKT test's default tolerance (the interior-point
    // multipliers are accurate to about 1e-5 here).
    let (stationarity, complementarity) = p.kkt(&z).expect("the solve's multipliers");
    assert!(stationarity < 1e-4, "stationarity {stationarity}");
    assert!(complementarity < 1e-4, "complementarity {complementarity}");
}

#[test]
fn the_kkt_test_takes_the_adjoints_as_the_dynamics_multipliers() {
    // bend over Tp = 4, solved at its own solution (the conic iteration
    // run to a fixed point): its dynamics multipliers are the adjoints the
    // KKT test computes there, and the point is stationary.
    let mut p = screened_program(bounded_bend(), false, false);
    let input = assemble_screened(&mut p, &[0.9], f64::INFINITY);
    let agent = &p.spec.blocks[0].agent;
    let (model, params) = (agent.model, agent.params.clone());
    let rollout = |u: &[f64]| {
        let mut x = vec![0.9];
        for (k, uk) in u.iter().enumerate() {
            let mut next = [0.0];
            model.step(&x[k..], &[*uk], &params, &mut next);
            x.push(next[0]);
        }
        x
    };
    let (mut u, mut z) = (vec![0.5; 4], vec![0.0; p.n()]);
    for _ in 0..30 {
        p.assemble(&[u.clone()], &[rollout(&u)], &[Vec::new()], &input, &[4.0]);
        assert_eq!(p.solve(&mut z), ConicStatus::Solved);
        u = z[p.input_columns(0)].to_vec();
    }
    let rows = p.blocks[0].dynamics.row()..p.blocks[0].dynamics.row() + 4;
    let solved = p.conic.last_duals()[rows.clone()].to_vec();
    assert!(solved.iter().all(|y| y.abs() > 1e-3), "the dynamics bind: {solved:?}");
    let (stationarity, _) = p.kkt(&z).expect("the solve's multipliers");
    assert!(stationarity < 1e-7, "stationarity {stationarity}");
    for (adjoint, y) in p.conic.duals_mut()[rows].iter().zip(&solved) {
        assert_relative_eq!(*adjoint, *y, epsilon = 1e-7, max_relative = 1e-6);
    }
}

#[test]
fn the_backup_rows_are_the_linearised_brake() {
    // The cart heading for its floor: its brake takes several steps, with
    // the saturated and the unsaturated input, through nonlinear dynamics.
    let spec = ProgramSpec {
        tp: 2,
        blocks: vec![Block {
            agent: bounded_cart(),
            safety: SafetyForm::Dhcbf,
            compatibility: false,
            terminal_weight: None,
        }],
        cost_edges: Vec::new(),
        terminal: Vec::new(),
    };
    let mut p = Program::new(spec, ConicSettings::default(), true, 0, 200);
    let a = p.spec.blocks[0].agent.clone();
    let x0 = [0.0, -1.2];
    let input = StepInput {
        blocks: vec![BlockInput::at(&x0, &[0.0; 2], vec![0.0; 2])],
        targets: vec![vec![0.0; 6]],
        beta: Vec::new(),
        reference_shift: Vec::new(),
    };
    let step = |x: &[f64], u: &[f64]| {
        let mut next = [0.0; 2];
        a.model.step(x, u, &[], &mut next);
        next
    };
    let ubar = vec![0.3, -0.5];
    let mut xbar = x0.to_vec();
    for k in 0..2 {
        let next = step(&xbar[2 * k..], &ubar[k..=k]);
        xbar.extend(next);
    }
    use std::slice::from_ref;
    p.assemble(from_ref(&ubar), from_ref(&xbar), &[Vec::new()], &input, &[10.0]);
    // The rows by hand: the brake from x(Tp) until at rest, per segment the
    // smallest psi_2 and the smallest slack of each state bound.
    let values = |x_end: [f64; 2]| -> Vec<f64> {
        let (mut x, mut states, mut inputs) = (x_end, vec![x_end], Vec::new());
        loop {
            let (mut u, mut k) = ([0.0], [0.0; 2]);
            assert!(a.model.backup(&x, &[], &a.u_min, &a.u_max, &mut u, &mut k));
            let next = step(&x, &u);
            let moved = (next[0] - x[0]).abs().max((next[1] - x[1]).abs());
            (x, inputs) = (next, [inputs, u.to_vec()].concat());
            states.push(x);
            if moved <= crate::backup::SETTLED {
                break;
            }
        }
        let taken = inputs.len();
        assert!(taken > 6, "the brake takes {taken} steps");
        let mut rows = vec![f64::INFINITY; 5 * 6];
        for t in 0..taken {
            // Six equal segments of at least one step each.
            let c = (0..6)
                .find(|c| t < ((c + 1) * taken / 6).max(c * taken / 6 + 1))
                .unwrap();
            let (mut gx, mut gu) = ([0.0; 2], [0.0]);
            let floor = &a.barriers[0];
            let psi = floor.barrier.psi_m_gradient(
                &states[t],
                &inputs[t..=t],
                &[],
                &floor.params,
                &floor.phi,
                &mut gx,
                &mut gu,
            );
            let next = states[t + 1];
            let asked = [psi, 3.0 - next[0], next[0] + 3.0, 1.5 - next[1], next[1] + 1.5];
            for (r, v) in asked.iter().enumerate() {
                rows[5 * c + r] = rows[5 * c + r].min(*v);
            }
        }
        rows
    };
    let r = p.blocks[0].backup.as_ref().unwrap();
    let cols = [p.cols.x(0, 2, 0), p.cols.x(0, 2, 1)];
    // s = b - A z at z = x(Tp): the rows' linearisation.
    let linearised = |x_end: [f64; 2]| -> Vec<f64> {
        let mut z = vec![0.0; p.n()];
        z[cols[0]] = x_end[0];
        z[cols[1]] = x_end[1];
        let mut s = p.b.clone();
        crate::sparse::add_product(&p.a.matrix, &z, -1.0, &mut s);
        s[r.rows()].to_vec()
    };
    let x_end = [xbar[4], xbar[5]];
    for (a, b) in linearised(x_end).iter().zip(values(x_end)) {
        assert_relative_eq!(*a, b, epsilon = 1e-12);
    }
    let eps = 1e-6;
    for j in 0..2 {
        let (mut hi, mut lo) = (x_end, x_end);
        hi[j] += eps;
        lo[j] -= eps;
        let slope: Vec<f64> = (linearised(hi).iter().zip(linearised(lo)))
            .map(|(h, l)| (h - l) / (2.0 * eps))
            .collect();
        let fd = (values(hi).iter().zip(values(lo)))
            .map(|(h, l)| (h - l) / (2.0 * eps))
            .collect::<Vec<_>>();
        for (a, b) in slope.iter().zip(fd) {
            assert_relative_eq!(*a, b, epsilon = 1e-5, max_relative = 1e-5);
        }
    }
    // On the true rollout: the plan's end brakes clear of the floor.
    assert_eq!(p.backup_violation(0, &x_end, &[]), 0.0);
    assert!(p.backup_violation(0, &[-1.9, -1.5], &[]) > 0.0);
}
