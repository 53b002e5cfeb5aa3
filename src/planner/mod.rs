//! Global planning: Risk-A* on a layered 3-D grid (MODEL §6) and the reference path it emits.

pub mod baselines;
mod flyable;
mod grid;
mod reference;
mod risk_astar;
mod split;

pub use flyable::{
    DIRS, FlightLeg, PieceBounds, PieceMemo, TurnGeometry, band_ok_straight, band_ok_turn,
    band_ok_with, fillet_legs, piece_bounds, sample_legs,
};
pub use grid::{LayeredGrid, NodeId};
pub use reference::{RefPoint, ReferencePath};
pub use risk_astar::{PlanError, PlanOutcome, PlanRequest, RiskAstarParams, plan_risk_astar};
