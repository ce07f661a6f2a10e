//! Obstacles: each encoded by one barrier per model, whose declared role
//! gives its geometry (for the metrics and figures).

use super::checks::{error, parameters, Parameters, Result};
use super::error::Place;
use crate::declarations::{BarrierRole, SafetyBarrier, VehicleModel};
use crate::problem::{Obstacle, Shape};

/// A named obstacle and the barriers that encode it, one per model, each
/// with its parameters by name.
#[derive(Clone)]
pub struct ObstacleBuilder {
    /// Its name, unique among obstacles.
    pub name: String,
    /// Its barriers with their parameters.
    pub barriers: Vec<(&'static dyn SafetyBarrier, Parameters)>,
}

impl ObstacleBuilder {
    fn place(&self, index: usize, field: &'static str) -> Place {
        Place::Obstacle {
            index,
            name: self.name.clone(),
            field,
        }
    }

    /// Every barrier's parameters checked and put in the barrier's order,
    /// and the geometry of its first barrier that declares one.
    fn resolve(&self, index: usize) -> Result<Checked> {
        let mut shape = None;
        let mut barriers = Vec::with_capacity(self.barriers.len());
        for (barrier, given) in &self.barriers {
            let p = parameters(
                self.place(index, "params"),
                given,
                barrier.param_names(),
                &describe(*barrier),
            )?;
            match barrier.role() {
                BarrierRole::Circle { center, radius } => {
                    let (r, name) = (p[radius], barrier.param_names()[radius]);
                    if r <= 0.0 {
                        return error(
                            self.place(index, "params"),
                            format!("the radius `{name}` must be positive, found {r}"),
                        );
                    }
                    let center = center.iter().map(|&k| p[k]).collect();
                    shape = shape.or(Some(Shape::Circle { center, radius: r }));
                }
                BarrierRole::Wall { normal, offset } => {
                    let normal: Vec<f64> = normal.iter().map(|&k| p[k]).collect();
                    if normal.iter().all(|v| *v == 0.0) {
                        return error(self.place(index, "params"), "the wall normal must not be zero");
                    }
                    shape = shape.or(Some(Shape::Wall {
                        normal,
                        offset: p[offset],
                    }));
                }
                BarrierRole::General | BarrierRole::BetweenAgents { .. } => {}
            }
            barriers.push((*barrier, p));
        }
        let obstacle = Obstacle {
            name: self.name.clone(),
            shape,
        };
        Ok(Checked { obstacle, barriers })
    }
}

/// A checked obstacle: what the problem keeps of it, and each model's
/// barrier with its parameters in the barrier's order.
pub(super) struct Checked {
    pub obstacle: Obstacle,
    barriers: Vec<(&'static dyn SafetyBarrier, Vec<f64>)>,
}

impl Checked {
    /// Its barrier for `model` (by identity), with its parameters.
    pub(super) fn encoding(&self, model: &dyn VehicleModel) -> Option<(&'static dyn SafetyBarrier, &[f64])> {
        (self.barriers.iter())
            .find(|(b, _)| b.model_id() == model.id())
            .map(|(b, p)| (*b, p.as_slice()))
    }

    /// Its barriers, one per model.
    pub(super) fn barriers(&self) -> impl Iterator<Item = &'static dyn SafetyBarrier> + '_ {
        self.barriers.iter().map(|(b, _)| *b)
    }
}

/// "barrier `circle` of model `unicycle`".
pub(super) fn describe(b: &dyn SafetyBarrier) -> String {
    format!("barrier `{}` of model `{}`", b.name(), b.model_name())
}

/// Why a declaration (`what`, declared for the model called `model_name`)
/// does not fit `model`: another model, or another model of the same name.
pub(super) fn declared_for_another(what: &str, model_name: &str, model: &dyn VehicleModel) -> String {
    match model_name == model.name() {
        true => format!(
            "{what} is declared for another model called `{model_name}` (a different declaration \
             of the same name), not this agent's"
        ),
        false => format!("{what} is declared for model `{model_name}`, not `{}`", model.name()),
    }
}

/// Every obstacle checked: a unique name, one barrier per model, none an
/// inter-agent barrier, parameters complete and finite, a geometry that
/// makes sense.
pub(super) fn checked(obstacles: &[ObstacleBuilder]) -> Result<Vec<Checked>> {
    let mut out: Vec<Checked> = Vec::new();
    for (index, o) in obstacles.iter().enumerate() {
        if out.iter().any(|x| x.obstacle.name == o.name) {
            return error(o.place(index, "name"), format!("duplicate obstacle `{}`", o.name));
        }
        for (k, (barrier, _)) in o.barriers.iter().enumerate() {
            if let BarrierRole::BetweenAgents { .. } = barrier.role() {
                return error(
                    o.place(index, "barrier"),
                    format!(
                        "{} is an inter-agent barrier (declared `between_agents(..)`): \
                             use it for avoidance, not as an obstacle",
                        describe(*barrier)
                    ),
                );
            }
            if o.barriers[..k].iter().any(|(b, _)| b.model_id() == barrier.model_id()) {
                return error(
                    o.place(index, "barrier"),
                    format!("two barriers for model `{}`", barrier.model_name()),
                );
            }
        }
        out.push(o.resolve(index)?);
    }
    Ok(out)
}
