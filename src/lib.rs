//! Distributed safety-critical model predictive control (DSMPC) for
//! multi-agent formation control and obstacle avoidance.
//!
//! Each agent solves, at every step, its own program over a short horizon:
//! a formation cost against the estimates its neighbours share, the
//! discrete-time high-order control barrier condition psi_m(x, u) >= 0 for
//! every obstacle, a compatibility constraint that keeps it near its own
//! estimate, and a discrete-time control Lyapunov decrease at the end of the
//! horizon. The method is stated in `docs/method.md` of the repository.
//!
//! This crate is the facade:
//!
//! - the macros [`model`], [`barrier`] and [`lyapunov`], which turn plain
//!   Rust declarations into generated dynamics, Jacobians and psi chains at
//!   compile time;
//! - the runtime: [`Problem`] and its builder, the methods ([`Method`]:
//!   DSMPC and the paper's baselines), [`run_controller`] (a run with the
//!   nominal plant), [`Controller`] (stepped with measured states),
//!   [`Metrics`];
//! - the built-in vehicles, barriers and formation functions, [`models`];
//! - with feature `app` (default): scenario files, generators, the paper's
//!   table, reports, figures and the replay page;
//! - with feature `cli` (default): the `dsmpc` command line.
//!
//! # Example
//!
//! Two of the built-in double integrators follow a fixed target, one beside
//! the other, past a disk:
//!
//! ```
//! use dsmpc::models::{barriers, double_integrator, formation};
//! use dsmpc::nalgebra::DMatrix;
//! use dsmpc::{AgentBuilder, Method, Metrics, Phi, Problem, Reference, RunSettings, RunStatus, Tuning};
//!
//! let k = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]);
//! let vehicle = |name, y: f64| {
//!     AgentBuilder::new(name, &double_integrator::Model)
//!         .x0(&[-3.0, y, 0.0, 0.0])
//!         .state_bounds(&[-5.0, -5.0, -1.0, -1.0], &[5.0, 5.0, 1.0, 1.0])
//!         .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
//!         .gain(k.clone())
//!         .lyapunov(&formation::double_integrator::Lyapunov, &[])
//!         .phi(Phi::Same(0.5))
//! };
//! let tuning = Tuning { tp: 5, gamma: 0.5, lambda: 0.9 };
//! let problem = Problem::builder("two vehicles", 0.1, 60, tuning)
//!     .agent(vehicle("a", 0.5))
//!     .agent(vehicle("b", -0.5))
//!     .leader("goal", Reference::Constant(vec![3.0, 0.5, 0.0, 0.0]))
//!     .edge("goal", "a", &[0.0, 0.0, 0.0, 0.0])
//!     .edge("a", "b", &[0.0, -1.0, 0.0, 0.0])
//!     .obstacle("disk", &barriers::double_integrator::circle::Barrier, &[("cx", 0.0), ("cy", -1.5), ("r", 0.4)])
//!     .build()?;
//! let run = dsmpc::run_controller(&problem, Method::Dsmpc, &RunSettings::default());
//! let metrics = Metrics::for_controller(&problem, &run, Method::Dsmpc);
//! assert_eq!(metrics.status, RunStatus::Solved);
//! assert!(metrics.min_d.unwrap() >= 0.0);
//! # Ok::<(), dsmpc::ProblemError>(())
//! ```
#![warn(missing_docs)]

/// The built-in vehicle models, barriers and formation functions.
pub use dsmpc_models as models;
/// nalgebra, as used by the generated typed functions.
pub use dsmpc_runtime::__private::nalgebra;
pub use dsmpc_runtime::*;

/// Scenario files, generators, the paper's table, benchmarks, reports and
/// figures (feature `app`, on by default).
#[cfg(feature = "app")]
pub use dsmpc_app::*;

#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "app")]
pub mod interrupt;

// The README's and the guide's Rust blocks run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
mod readme {}

#[cfg(doctest)]
#[doc = include_str!("../docs/guide/your-own-vehicle.md")]
mod guide_your_own_vehicle {}
