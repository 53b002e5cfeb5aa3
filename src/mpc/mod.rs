//! Finite-control-set MPC (MODEL §7).
//!
//! Every update enumerates two-segment rollouts `(u_a for N1 steps, u_b for N2 steps)` from a
//! grid of heading-rate × climb-rate pairs (`(9·5)² = 2025` normally, `(13·5)² = 4225` in stall
//! mode), propagates them with the kinematics, rejects a rollout at its first violating check
//! (map, AGL bounds under `strict`, `M ≥ η` with the heading-dependent `σ(α)`), checks every
//! step at sub-steps no more than `max_check_spacing_m` apart, scores the feasible ones with
//! named cost terms and applies the first control of the cheapest (ties by candidate index).

mod adoption;
mod candidates;
mod cost;
mod rollout;
mod safe;
mod solver;
mod stall;

/// Re-exported: the MPC's `continuous_check` parameter.
pub use crate::certify::ContinuousCheck;
pub use adoption::{Discarded, adopt_replan, retry_replan};
pub use candidates::CandidateGrid;
pub use cost::{CostBreakdown, CostWeights};
pub use rollout::{Horizontal, Reject, RejectReason, RolloutEval, TerrainFollowParams, Vertical};
pub use safe::{CLIMB_OUT_HORIZON_S, SafeKind, SafeManoeuvre, safe_manoeuvre};
pub use solver::{
    AltitudeReference, Ceiling, ClimbLaw, Control, MAX_CERTIFY_ATTEMPTS, Mpc, MpcInput, MpcMemory,
    MpcMode, MpcOutput, MpcParams, MpcRcs, MpcStatus, PathFollowing, PlanMemory, TrackingMode,
    UncertainTail,
};
pub use stall::StallParams;
