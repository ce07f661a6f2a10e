//! The brake derived for a model that declares none
//! (`docs/method.md#derived-backup`): on every built-in model whose inputs
//! move the position within two steps it is the model's declared brake, with
//! its Jacobian, and two user vehicles declared
//! without a backup (a unicycle and a double integrator) keep their
//! distance as they cross, joined by no edge.

use dsmpc::derived_backup::{brake, position_degree};
use dsmpc::models::BUILT_IN;
use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Method, Metrics, Phi, Problem, Reference, RunSettings, RunStatus, Tuning, VehicleModel};

/// Deterministic points in [-1, 1] (xorshift), so failures reproduce.
fn points(seed: u64) -> impl FnMut(usize) -> Vec<f64> {
    let mut s = seed;
    move |n| {
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            })
            .collect()
    }
}

fn params(m: &dyn VehicleModel) -> Vec<f64> {
    (m.param_names().iter())
        .map(|&n| if n == "a" { -3.0 } else { 0.1 })
        .collect()
}

/// The derived brake of `m` at x for the box [-1, 1] per input: (u, du/dx).
fn derived(m: &dyn VehicleModel, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = (vec![-1.0; m.nu()], vec![1.0; m.nu()]);
    let (mut u, mut dudx) = (vec![0.0; m.nu()], vec![0.0; m.nu() * m.nx()]);
    let degree = position_degree(m).unwrap();
    brake(m, degree, x, &params(m), &lo, &hi, &mut u, &mut dudx);
    (u, dudx)
}

#[test]
fn the_derived_brake_is_the_declared_one_where_inputs_move_the_position_within_two_steps() {
    let mut next = points(0x2545f4914f6cdd1d);
    let mut derivable = Vec::new();
    for m in BUILT_IN.iter().map(|v| v.model) {
        let Some(degree) = position_degree(m) else {
            assert_eq!(m.name(), "point_mass_3d", "only the jerk input has no derived brake");
            continue;
        };
        derivable.push((m.name(), degree));
        let (lo, hi) = (vec![-1.0; m.nu()], vec![1.0; m.nu()]);
        for scale in [0.2, 2.0] {
            for _ in 0..40 {
                let x: Vec<f64> = next(m.nx()).iter().map(|v| scale * v).collect();
                let (mut declared, mut gains) = (vec![0.0; m.nu()], vec![0.0; m.nu() * m.nx()]);
                assert!(m.backup(&x, &params(m), &lo, &hi, &mut declared, &mut gains));
                let (u, _) = derived(m, &x);
                for (a, b) in u.iter().zip(&declared) {
                    assert!(
                        (a - b).abs() < 1e-6,
                        "{} at {x:?}: derived {u:?}, declared {declared:?}",
                        m.name()
                    );
                }
            }
        }
    }
    assert_eq!(
        derivable,
        [
            ("paper_vehicle", 2),
            ("double_integrator", 2),
            ("unicycle", 2),
            ("bicycle", 2),
            ("single_integrator", 1)
        ]
    );
}

/// du/dx of the derived brake against the declared brake's generated
/// Jacobian (itself checked against central differences in
/// `tests/tests/generated.rs`), away from the box's kinks.
#[test]
fn the_derived_brakes_jacobian_is_the_declared_ones() {
    let mut next = points(0x5851f42d4c957f2d);
    for m in BUILT_IN
        .iter()
        .map(|v| v.model)
        .filter(|m| position_degree(*m).is_some())
    {
        let (nx, nu) = (m.nx(), m.nu());
        let (lo, hi) = (vec![-1.0; nu], vec![1.0; nu]);
        for _ in 0..40 {
            // Within the box's linear zone and beyond it.
            let x: Vec<f64> = next(nx).iter().map(|v| 0.3 * v).collect();
            let (u, dudx) = derived(m, &x);
            let (mut declared, mut gains) = (vec![0.0; nu], vec![0.0; nu * nx]);
            assert!(m.backup(&x, &params(m), &lo, &hi, &mut declared, &mut gains));
            for i in (0..nu).filter(|&i| (u[i].abs() - 1.0).abs() > 1e-4) {
                for j in 0..nx {
                    let (ours, theirs) = (dudx[j * nu + i], gains[j * nu + i]);
                    assert!(
                        (ours - theirs).abs() < 1e-5,
                        "{} at {x:?}: du{i}/dx{j} {ours} against {theirs}",
                        m.name()
                    );
                }
            }
        }
    }
}

/// A unicycle declared without a backup.
#[dsmpc::model(position = [px, py])]
pub mod plain_unicycle {
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub theta: f64,
        pub v: f64,
    }
    pub struct Input {
        pub omega: f64,
        pub accel: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State {
            px: x.px + 0.1 * x.v * x.theta.cos(),
            py: x.py + 0.1 * x.v * x.theta.sin(),
            theta: x.theta + 0.1 * u.omega,
            v: x.v + 0.1 * u.accel,
        }
    }
}

#[dsmpc::barrier(model = plain_unicycle, between_agents(other = [qx, qy], distance = dmin))]
pub mod unicycle_apart {
    use super::plain_unicycle::State;
    pub struct Params {
        pub qx: f64,
        pub qy: f64,
        pub dmin: f64,
    }
    pub fn h(x: &State, o: &Params) -> f64 {
        (x.px - o.qx).powi(2) + (x.py - o.qy).powi(2) - o.dmin * o.dmin
    }
}

#[dsmpc::lyapunov(model = plain_unicycle)]
pub mod unicycle_place {
    use super::plain_unicycle::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.v * y.v
    }
}

/// A unicycle of the plain model and a double integrator of the tests'
/// fleet (neither declares a backup) swap sides through the middle, each
/// to its own goal, joined by no edge.
fn crossing(avoid: bool) -> Problem {
    crossing_with(avoid, dsmpc::ENCOUNTER_SLOTS)
}

fn crossing_with(avoid: bool, slots: usize) -> Problem {
    use dsmpc_tests::fleets::fleet_b;
    let unicycle = AgentBuilder::new("unicycle", &plain_unicycle::Model)
        .x0(&[-3.0, 0.05, 0.0, 0.0])
        .state_bounds(&[-6.0, -6.0, -10.0, -2.0], &[6.0, 6.0, 10.0, 2.0])
        .input_bounds(&[-1.0, -0.5], &[1.0, 0.5])
        .q_diagonal(&[1.0, 1.0, 0.05, 0.2])
        .r_diagonal(&[0.5, 0.5])
        .gain(DMatrix::from_row_slice(2, 4, &[0.0, 0.0, 1.0, 0.0, 0.5, 0.5, 0.0, 1.0]))
        .lyapunov(&unicycle_place::Lyapunov, &[])
        .phi(Phi::Same(0.5));
    let integrator = AgentBuilder::new("integrator", &fleet_b::vehicle::Model)
        .x0(&[3.0, -0.05, 0.0, 0.0])
        .state_bounds(&[-6.0, -6.0, -1.0, -1.0], &[6.0, 6.0, 1.0, 1.0])
        .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
        .gain(DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]))
        .lyapunov(&fleet_b::formation::Lyapunov, &[])
        .phi(Phi::Same(0.5));
    let tuning = Tuning {
        tp: 8,
        gamma: 0.5,
        lambda: 0.9,
    };
    let mut b = Problem::builder("crossing without backups", 0.1, 200, tuning)
        .agent(unicycle)
        .agent(integrator)
        .leader("east", Reference::Constant(vec![3.0, 0.05, 0.0, 0.0]))
        .leader("west", Reference::Constant(vec![-3.0, -0.05, 0.0, 0.0]))
        .edge("east", "unicycle", &[0.0; 4])
        .edge("west", "integrator", &[0.0; 4]);
    if avoid {
        b = b.avoidance(0.3, 0.5, &[&unicycle_apart::Barrier, &fleet_b::apart::Barrier]);
        b.avoidance.as_mut().unwrap().encounter_slots = slots;
    }
    b.build().unwrap()
}

#[test]
fn vehicles_declared_without_a_backup_keep_their_distance_as_they_cross() {
    let apart = crossing(true);
    assert!(apart.agents().iter().all(|a| !a.model.has_backup() && a.has_backup()));
    let run = dsmpc::run_controller(&apart, Method::Dsmpc, &RunSettings::default());
    let m = Metrics::for_controller(&apart, &run, Method::Dsmpc);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{}", m.summary());
    assert!(
        m.encounter_pairs == 1,
        "the two met in an encounter slot: {}",
        m.summary()
    );
    // Without avoidance they pass through each other: the test has teeth.
    let through = crossing(false);
    let run = dsmpc::run_controller(&through, Method::Dsmpc, &RunSettings::default());
    let closest = (run.states.iter())
        .map(|x| ((x[0][0] - x[1][0]).powi(2) + (x[0][1] - x[1][1]).powi(2)).sqrt())
        .fold(f64::INFINITY, f64::min);
    assert!(closest < 0.3, "without avoidance they come {closest} apart");
}

/// Settings that cannot keep the distance asked of agents not joined by an
/// edge refuse to start, naming the agent, its model and why; formation
/// neighbours only (`encounters = 0`) is never refused.
#[test]
fn settings_that_cannot_keep_the_encounters_refuse_to_start() {
    let apart = crossing(true);
    let mut no_backups = RunSettings::default();
    no_backups.iteration.backup_steps = 0;
    let late = RunSettings {
        estimate_delay: 1,
        ..RunSettings::default()
    };
    for (settings, why) in [(no_backups.clone(), "backup_steps = 0"), (late, "rounds late")] {
        for controller in [Method::Dsmpc, Method::MpcDc] {
            let run = dsmpc::run_controller(&apart, controller, &settings);
            let m = Metrics::for_controller(&apart, &run, controller);
            assert_eq!((m.status, m.steps), (RunStatus::Refused, 0), "{}", m.summary());
            let reason = m.refusal.unwrap();
            assert!(
                reason.contains("agent `unicycle` (model `plain_unicycle`)") && reason.contains(why),
                "{reason}"
            );
        }
    }
    let neighbours_only = crossing_with(true, 0);
    let run = dsmpc::run_controller(&neighbours_only, Method::Dsmpc, &no_backups);
    assert_eq!(run.outcome, dsmpc::Outcome::Completed);
}
