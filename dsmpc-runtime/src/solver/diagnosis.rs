//! What a solve's end means: the status of an iterate (solved, inexact,
//! violated, not converged) and, when the linearised program is
//! infeasible, which constraint group makes it so and whether any input
//! at the current state could help.

use crate::solver::evaluation::Evaluation;
use crate::solver::fallback::safest_input;
use crate::solver::program::{Program, ProgramSpec, SafetyForm, StepInput};
use crate::solver::settings::IterationSettings;
use crate::solver::status::{ConicStatus, Group, SolveStatus, StageZeroFinding};

/// Whether a solve ended without a plan because of the DHCBF rows.
pub fn blocked_by_dhcbf(status: &SolveStatus) -> bool {
    let dhcbf = Some(Group::Safety(SafetyForm::Dhcbf));
    match status {
        SolveStatus::Infeasible { group, .. } => *group == dhcbf,
        SolveStatus::Violated { group, .. } | SolveStatus::IterationLimit { group, .. } => Some(*group) == dhcbf,
        _ => false,
    }
}

/// The status of the accepted iterate evaluated as `e`, after `solves`
/// solves whose last accepted step was `step`.
pub fn classify(
    settings: &IterationSettings,
    e: &Evaluation,
    converged: bool,
    step: f64,
    solves: usize,
) -> SolveStatus {
    let tol = settings.feasibility_tolerance;
    let (group, by) = match e.worst() {
        // The guard is what makes avoidance a guarantee: no tolerance.
        (_, by) if e.guard < 0.0 && by <= 100.0 * tol => (Group::Guard, -e.guard),
        worst => worst,
    };
    if by > 100.0 * tol || e.guard < 0.0 {
        return if converged || solves < settings.max_iterations {
            SolveStatus::Violated { group, by }
        } else {
            SolveStatus::IterationLimit { group, by }
        };
    }
    if by > tol {
        return SolveStatus::InexactlyFeasible { group, by };
    }
    if !converged {
        return SolveStatus::NotConverged { solves, step };
    }
    SolveStatus::Solved
}

/// The constraint group that makes the program linearised at (ubar, xbar,
/// wbar) with trust regions `full` infeasible (the first whose relaxation
/// restores feasibility), with what the stage-zero test finds for safety
/// groups.
pub fn diagnose(
    program: &mut Program,
    (ubar, xbar, wbar): (&[Vec<f64>], &[Vec<f64>], &[Vec<f64>]),
    input: &StepInput,
    full: &[f64],
) -> SolveStatus {
    let safety = program.spec.blocks[0].safety;
    let mut z = vec![0.0; program.n()];
    for group in [
        Group::Compatibility,
        Group::Terminal,
        Group::Safety(safety),
        Group::Backup,
        Group::Guard,
        Group::StateBounds,
    ] {
        program.assemble(ubar, xbar, wbar, input, full);
        let saved = program.relax(group);
        let status = program.solve(&mut z);
        program.restore(saved);
        if status == ConicStatus::Solved {
            let stage_zero = if matches!(group, Group::Guard | Group::Safety(SafetyForm::Dhcbf)) {
                stage_zero(&program.spec, input, group)
            } else {
                StageZeroFinding::NotTested
            };
            return SolveStatus::Infeasible {
                group: Some(group),
                stage_zero,
            };
        }
    }
    SolveStatus::Infeasible {
        group: None,
        stage_zero: StageZeroFinding::NotTested,
    }
}

/// Whether some admissible input meets psi_m(x(0), u) >= 0 for every
/// barrier of every block: if not, no horizon helps (the feasibility
/// assumption, `docs/method.md#feasibility-assumption`, fails at this state).
fn stage_zero(spec: &ProgramSpec, input: &StepInput, group: Group) -> StageZeroFinding {
    let worst = (0..spec.blocks.len())
        .map(|b| {
            let a = &spec.blocks[b].agent;
            let given = &input.blocks[b];
            safest_input(a, &given.x0, &input.targets, &given.reaches, spec.tp, None).1
        })
        .min_by(|a, b| a.margin().total_cmp(&b.margin()));
    match worst {
        Some(s) if !s.is_safe() => StageZeroFinding::NoSafeInput {
            psi: s.psi,
            hard: s.hard,
        },
        Some(_) if group == Group::Guard => StageZeroFinding::GuardsAloneFeasible,
        Some(s) => StageZeroFinding::LaterStages { psi: s.psi },
        None => StageZeroFinding::NotTested,
    }
}
