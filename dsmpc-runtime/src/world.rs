//! A simulated world: every agent's plant (`plant.rs`; its model where none
//! is declared) stepped with the inputs the controllers command, and
//! measured with its noise. What happened is the world's states; what the
//! controllers believed is what they measured and planned.

use crate::plant::{DisturbanceKind, Plant};
use crate::problem::Problem;
use crate::rng::Rng;
use std::collections::VecDeque;

/// The states of every agent's plant, and what its actuators hold.
pub struct World<'p> {
    problem: &'p Problem,
    plants: Vec<Plant>,
    /// x_i(t) as it is.
    states: Vec<Vec<f64>>,
    /// Each agent's commands not yet received (delay), oldest first.
    queued: Vec<VecDeque<Vec<f64>>>,
    /// Each agent's input as its actuators apply it (after the lag).
    actuated: Vec<Vec<f64>>,
    disturbance: Vec<Rng>,
    noise: Vec<Rng>,
    /// Scratch: the input the plant receives, and its next state.
    received: Vec<f64>,
    next: Vec<f64>,
}

impl<'p> World<'p> {
    /// Every agent at its initial state, its actuators at rest (the input
    /// nearest zero in its box).
    pub fn new(problem: &'p Problem) -> World<'p> {
        let agents = problem.agents();
        let plants: Vec<Plant> = (agents.iter())
            .map(|a| {
                a.plant
                    .clone()
                    .unwrap_or_else(|| Plant::nominal(&a.params, a.nx(), a.nu()))
            })
            .collect();
        let rest = |i: usize| -> Vec<f64> {
            let a = &agents[i];
            (a.u_min.iter().zip(&a.u_max))
                .map(|(lo, hi)| 0.0f64.clamp(*lo, *hi))
                .collect()
        };
        // Two streams per agent, so a noise declared or not leaves the
        // disturbance's draws as they are.
        let stream = |p: &Plant, i: usize, k: u64| Rng::new(p.seed ^ ((i as u64 + 1) << 32) ^ k);
        World {
            problem,
            states: agents.iter().map(|a| a.x0.clone()).collect(),
            queued: (0..agents.len())
                .map(|i| std::iter::repeat_n(rest(i), plants[i].delay).collect())
                .collect(),
            actuated: (0..agents.len()).map(rest).collect(),
            disturbance: plants.iter().enumerate().map(|(i, p)| stream(p, i, 1)).collect(),
            noise: plants.iter().enumerate().map(|(i, p)| stream(p, i, 2)).collect(),
            plants,
            received: Vec::new(),
            next: Vec::new(),
        }
    }

    /// Every agent's state as it is.
    pub fn states(&self) -> &[Vec<f64>] {
        &self.states
    }

    /// Every agent's state as measured now: the state plus its noise.
    pub fn measure(&mut self) -> Vec<Vec<f64>> {
        (self.states.iter().zip(&self.plants).zip(&mut self.noise))
            .map(|((x, p), rng)| {
                (x.iter().zip(&p.noise))
                    .map(|(x, &v)| if v > 0.0 { x + rng.uniform(-v, v) } else { *x })
                    .collect()
            })
            .collect()
    }

    /// One step of every plant with the inputs commanded now.
    pub fn apply(&mut self, commands: &[Vec<f64>]) {
        let delta = self.problem.delta();
        for (i, a) in self.problem.agents().iter().enumerate() {
            let p = &self.plants[i];
            self.queued[i].push_back(commands[i].clone());
            let command = self.queued[i].pop_front().unwrap_or_else(|| commands[i].clone());
            if p.lag > 0.0 {
                // The exact discretisation of a first-order lag over the step.
                let follow = 1.0 - (-delta / p.lag).exp();
                for (a, c) in self.actuated[i].iter_mut().zip(&command) {
                    *a += follow * (c - *a);
                }
            } else {
                self.actuated[i].clone_from(&command);
            }
            self.received.clear();
            (self.received).extend(self.actuated[i].iter().zip(&p.input_gain).map(|(a, g)| g * a));
            self.next.resize(a.nx(), 0.0);
            a.model.step(&self.states[i], &self.received, &p.params, &mut self.next);
            let rng = &mut self.disturbance[i];
            for ((x, &next), &bound) in self.states[i].iter_mut().zip(&self.next).zip(&p.disturbance) {
                let w = bound * p.excess;
                *x = next
                    + match p.disturbance_kind {
                        _ if w == 0.0 => 0.0,
                        DisturbanceKind::Uniform => rng.uniform(-w, w),
                        DisturbanceKind::Bias => w,
                    };
            }
        }
    }
}
