//! Human-readable descriptions for `dsmpc check` and `dsmpc models`.

use dsmpc_runtime::{Node, Problem, Reference};
use dsmpc_runtime::{SafetyBarrier, VehicleModel};
use std::fmt::Write as _;

/// One model with its barriers: states, inputs, parameters, relative degrees.
pub fn describe_model(model: &dyn VehicleModel, barriers: &[&dyn SafetyBarrier]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} ({:?} dynamics)", model.name(), model.structure());
    let _ = writeln!(s, "  states: {}", model.state_names().join(", "));
    let _ = writeln!(s, "  inputs: {}", model.input_names().join(", "));
    let _ = writeln!(s, "  params: {}", model.param_names().join(", "));
    for b in barriers {
        let _ = writeln!(
            s,
            "  barrier {}({}): relative degree {}, psi_m {:?}",
            b.name(),
            b.param_names().join(", "),
            b.relative_degree(),
            b.psi_structure()
        );
    }
    s
}

/// What a validated scenario describes.
pub fn describe_problem(p: &Problem) -> String {
    let mut s = String::new();
    let steps = dsmpc_runtime::IterationSettings::default().backup_steps;
    for u in dsmpc_runtime::unviable_starts(p, steps) {
        let _ = writeln!(s, "unviable start: {u}");
    }
    let _ = writeln!(s, "scenario {}: {} steps of {} s", p.name(), p.steps(), p.delta());
    let _ = writeln!(
        s,
        "controller: Tp = {}, gamma = {}, lambda = {}",
        p.tuning().tp,
        p.tuning().gamma,
        p.tuning().lambda
    );
    for a in p.agents() {
        let _ = writeln!(s, "agent {}: model {}, x0 = {:?}", a.name, a.model.name(), a.x0);
        let _ = writeln!(
            s,
            "  state bounds {:?} .. {:?}, input bounds {:?} .. {:?}",
            a.x_min, a.x_max, a.u_min, a.u_max
        );
        if let Some(plant) = &a.plant {
            let _ = writeln!(
                s,
                "  plant: params {:?}, input gain {:?}, disturbance {:?} ({}, x{}), noise {:?}, lag {} s, delay {} steps, seed {}",
                plant.params,
                plant.input_gain,
                plant.disturbance,
                plant.disturbance_kind.name(),
                plant.excess,
                plant.noise,
                plant.lag,
                plant.delay,
                plant.seed
            );
        }
        for b in &a.barriers {
            let _ = writeln!(
                s,
                "  avoids {} with barrier {} (relative degree {}, phi {:?})",
                b.label,
                b.barrier.name(),
                b.barrier.relative_degree(),
                b.phi
            );
        }
    }
    for l in p.leaders() {
        match &l.reference {
            Reference::Constant(x) => {
                let _ = writeln!(s, "leader {}: constant {:?}", l.name, x);
            }
            Reference::Waypoints(w) => {
                let _ = writeln!(
                    s,
                    "leader {}: {} waypoints from t = {} to t = {}",
                    l.name,
                    w.len(),
                    w[0].0,
                    w[w.len() - 1].0
                );
            }
        }
    }
    for e in p.edges() {
        let from = match e.from {
            Node::Agent(j) => p.agents()[j].name.clone(),
            Node::Leader(l) => p.leaders()[l].name.clone(),
        };
        let _ = writeln!(
            s,
            "edge {from} -> {}: weight {}, offset {:?}",
            p.agents()[e.to].name,
            e.weight,
            e.offset
        );
    }
    for o in p.obstacles() {
        match &o.shape {
            Some(shape) => writeln!(s, "obstacle {}: {shape:?}", o.name),
            None => writeln!(s, "obstacle {}: no declared geometry", o.name),
        }
        .ok();
    }
    s
}
