//! Safety barriers h(x, p) >= 0 for every model: a circular obstacle, a
//! minimum distance to another agent (its position as a run-time parameter,
//! for inter-agent avoidance from neighbours' estimates), and a half-plane
//! wall, each declaring its role. Relative degrees and psi chains are
//! derived at compile time.
#![allow(missing_docs)]

/// The planar barrier set of a model whose state has `px` and `py`.
macro_rules! planar_barriers {
    ($model:ident) => {
        #[doc = concat!("Barriers for [`crate::", stringify!($model), "`].")]
        pub mod $model {
            /// Outside a disk: (px - cx)^2 + (py - cy)^2 - r^2 >= 0.
            #[dsmpc::barrier(model = crate::$model, circle(center = [cx, cy], radius = r))]
            pub mod circle {
                use crate::$model::State;
                /// Centre and radius of the obstacle.
                pub struct Params {
                    pub cx: f64,
                    pub cy: f64,
                    pub r: f64,
                }
                pub fn h(x: &State, o: &Params) -> f64 {
                    (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
                }
            }

            /// At least `dmin` from another agent at (qx, qy).
            #[dsmpc::barrier(model = crate::$model, between_agents(other = [qx, qy], distance = dmin))]
            pub mod agent_distance {
                use crate::$model::State;
                /// The other agent's (estimated) position and the minimum distance.
                pub struct Params {
                    pub qx: f64,
                    pub qy: f64,
                    pub dmin: f64,
                }
                pub fn h(x: &State, q: &Params) -> f64 {
                    let dx = x.px - q.qx;
                    let dy = x.py - q.qy;
                    dx * dx + dy * dy - q.dmin.powi(2)
                }
            }

            /// On the allowed side of a wall: nx px + ny py - offset >= 0.
            #[dsmpc::barrier(model = crate::$model, wall(normal = [nx, ny], offset = offset))]
            pub mod wall {
                use crate::$model::State;
                /// Normal (pointing into the allowed side) and offset.
                pub struct Params {
                    pub nx: f64,
                    pub ny: f64,
                    pub offset: f64,
                }
                pub fn h(x: &State, w: &Params) -> f64 {
                    w.nx * x.px + w.ny * x.py - w.offset
                }
            }
        }
    };
}

planar_barriers!(paper_vehicle);
planar_barriers!(double_integrator);
planar_barriers!(unicycle);
planar_barriers!(bicycle);
planar_barriers!(single_integrator);

/// Barriers for [`crate::point_mass_3d`].
pub mod point_mass_3d {
    /// Outside a ball: |p - c|^2 - r^2 >= 0.
    #[dsmpc::barrier(model = crate::point_mass_3d, circle(center = [cx, cy, cz], radius = r))]
    pub mod circle {
        use crate::point_mass_3d::State;
        /// Centre and radius of the obstacle.
        pub struct Params {
            pub cx: f64,
            pub cy: f64,
            pub cz: f64,
            pub r: f64,
        }
        pub fn h(x: &State, o: &Params) -> f64 {
            (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) + (x.pz - o.cz).powi(2) - o.r * o.r
        }
    }

    /// At least `dmin` from another agent at (qx, qy, qz).
    #[dsmpc::barrier(model = crate::point_mass_3d, between_agents(other = [qx, qy, qz], distance = dmin))]
    pub mod agent_distance {
        use crate::point_mass_3d::State;
        /// The other agent's (estimated) position and the minimum distance.
        pub struct Params {
            pub qx: f64,
            pub qy: f64,
            pub qz: f64,
            pub dmin: f64,
        }
        pub fn h(x: &State, q: &Params) -> f64 {
            (x.px - q.qx).powi(2) + (x.py - q.qy).powi(2) + (x.pz - q.qz).powi(2) - q.dmin.powi(2)
        }
    }

    /// On the allowed side of a plane: n . p - offset >= 0.
    #[dsmpc::barrier(model = crate::point_mass_3d, wall(normal = [nx, ny, nz], offset = offset))]
    pub mod wall {
        use crate::point_mass_3d::State;
        /// Normal (pointing into the allowed side) and offset.
        pub struct Params {
            pub nx: f64,
            pub ny: f64,
            pub nz: f64,
            pub offset: f64,
        }
        pub fn h(x: &State, w: &Params) -> f64 {
            w.nx * x.px + w.ny * x.py + w.nz * x.pz - w.offset
        }
    }
}
