//! `trajectory.csv` holds any team: a single integrator (relative degree 1
//! about the rock) listed before a paper vehicle (degree 2) gets a column
//! group per model, every row as many fields as the header, and the rock's
//! psi levels up to the highest degree.

use dsmpc::models::{barriers, formation, paper_vehicle, single_integrator};
use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Phi, Problem, Reference, Tuning};

fn mixed() -> Problem {
    let tuning = Tuning {
        tp: 5,
        gamma: 0.1,
        lambda: 0.9,
    };
    let rock = [("cx", 0.0), ("cy", 0.0), ("r", 0.4)];
    let walker = AgentBuilder::new("walker", &single_integrator::Model)
        .x0(&[-3.0, -1.0])
        .state_bounds(&[-5.0, -5.0], &[5.0, 5.0])
        .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
        .gain(DMatrix::identity(2, 2))
        .lyapunov(&formation::single_integrator::Lyapunov, &[])
        .phi(Phi::Same(0.3));
    let vehicle = AgentBuilder::new("vehicle", &paper_vehicle::Model)
        .params(&[("a", -3.0)])
        .x0(&[-3.0, 1.0, 0.0, 0.0])
        .state_bounds(&[-5.0, -5.0, -2.0, -2.0], &[5.0, 5.0, 2.0, 2.0])
        .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
        .gain(DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]))
        .lyapunov(&formation::paper_vehicle::Lyapunov, &[])
        .phi(Phi::Same(0.3));
    Problem::builder("mixed", 0.1, 5, tuning)
        .agent(walker)
        .agent(vehicle)
        .leader("goal-2d", Reference::Constant(vec![3.0, -1.0]))
        .leader("goal", Reference::Constant(vec![3.0, 1.0, 0.0, 0.0]))
        .edge("goal-2d", "walker", &[0.0; 2])
        .edge("goal", "vehicle", &[0.0; 4])
        .obstacle("rock", &barriers::single_integrator::circle::Barrier, &rock)
        .obstacle("rock", &barriers::paper_vehicle::circle::Barrier, &rock)
        .build()
        .expect("a valid mixed team")
}

#[test]
fn a_mixed_team_has_a_column_group_per_model_and_no_ragged_row() {
    let p = mixed();
    let run = dsmpc::run_dsmpc(&p, &dsmpc::RunSettings::default());
    let file = std::env::temp_dir().join(format!("dsmpc-trajectory-{}.csv", std::process::id()));
    dsmpc::write_trajectory(&file, &p, &run).unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let _ = std::fs::remove_file(&file);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "step",
            "agent",
            "single_integrator.px",
            "single_integrator.py",
            "single_integrator.vx",
            "single_integrator.vy",
            "paper_vehicle.px",
            "paper_vehicle.py",
            "paper_vehicle.vx",
            "paper_vehicle.vy",
            "paper_vehicle.ux",
            "paper_vehicle.uy",
            "rock_psi0",
            "rock_psi1",
            "rock_psi2",
        ]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * (run.steps() + 1));
    for row in &rows {
        assert_eq!(row.len(), header.len(), "{row:?}");
    }
    let (walker, vehicle) = (&rows[0], &rows[1]);
    assert_eq!(walker[1], "walker");
    assert_eq!(walker[2].parse::<f64>().unwrap(), -3.0);
    assert!(walker[6..12].iter().all(|c| c.is_empty()), "{walker:?}");
    assert!(walker[14].is_empty(), "a degree-1 barrier has no psi_2: {walker:?}");
    assert_eq!(vehicle[1], "vehicle");
    assert!(vehicle[2..6].iter().all(|c| c.is_empty()), "{vehicle:?}");
    assert_eq!(vehicle[7].parse::<f64>().unwrap(), 1.0);
    assert!(vehicle[14].parse::<f64>().is_ok(), "the vehicle's psi_2: {vehicle:?}");
}
