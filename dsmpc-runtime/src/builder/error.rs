//! A rejected problem: where (the problem, an agent, leader, edge or
//! obstacle, and its field) and what is wrong.

use std::fmt;

/// What [`ProblemBuilder::build`](crate::ProblemBuilder::build) rejected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{place}: {message}")]
pub struct ProblemError {
    /// Where.
    pub place: Place,
    /// What is wrong.
    pub message: String,
}

/// The part of a problem an error is about. `field` is the builder's (and
/// the scenario file's) name for it; empty for the item as a whole.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Place {
    /// A setting of the problem itself (`delta`, `steps`, `controller.tp`, ...).
    Problem(&'static str),
    /// The agent at `index`.
    Agent {
        /// Its index among the agents.
        index: usize,
        /// Its name.
        name: String,
        /// The field.
        field: &'static str,
    },
    /// The leader at `index`.
    Leader {
        /// Its index among the leaders.
        index: usize,
        /// Its name.
        name: String,
        /// The field.
        field: &'static str,
    },
    /// The edge at `index`.
    Edge {
        /// Its index among the edges.
        index: usize,
        /// Its sender's name.
        from: String,
        /// Its receiver's name.
        to: String,
        /// The field.
        field: &'static str,
    },
    /// The obstacle at `index`.
    Obstacle {
        /// Its index among the obstacles.
        index: usize,
        /// Its name.
        name: String,
        /// The field.
        field: &'static str,
    },
    /// Inter-agent avoidance.
    Avoidance(&'static str),
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (item, field) = match self {
            Place::Problem(field) => return f.write_str(field),
            Place::Avoidance("") => return f.write_str("avoidance"),
            Place::Avoidance(field) => return write!(f, "avoidance.{field}"),
            Place::Agent { name, field, .. } => (format!("agent `{name}`"), field),
            Place::Leader { name, field, .. } => (format!("leader `{name}`"), field),
            Place::Edge { from, to, field, .. } => (format!("edge {from} -> {to}"), field),
            Place::Obstacle { name, field, .. } => (format!("obstacle `{name}`"), field),
        };
        match *field {
            "" => f.write_str(&item),
            field => write!(f, "{item}, field `{field}`"),
        }
    }
}
