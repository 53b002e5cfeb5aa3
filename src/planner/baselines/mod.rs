//! Geometry-oriented reference generators (MODEL §8 baselines): terrain clearance and climb
//! feasibility; D* Lite also avoids the radars' current threat zones ([`threatened_nodes`]). Each returns a polyline `(r, c, h_asl)` in DEM grid coordinates.

mod buckets;
mod dstar_lite;
mod rrt_star;
mod theta_star;
mod threat;

pub use dstar_lite::{DStarLite, edge_cost};
pub use rrt_star::{RrtStarParams, rrt_star};
pub use theta_star::theta_star;
pub use threat::threatened_nodes;

/// A geometry-only path.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoPath {
    /// Vertices `(r, c, h_asl_m)` in DEM grid coordinates.
    pub points: Vec<(f64, f64, f64)>,
    /// Path cost (3-D length) [m].
    pub cost_m: f64,
    /// Search effort (expansions or iterations).
    pub effort: usize,
}
