//! Scenario loading, the closed-loop plant, the independent evaluator and trial runs.

mod dstar;
mod evaluator;
pub mod experiment;
pub mod intel;
mod methods;
mod plant;
mod runner;
mod scenario;
pub mod stats;

pub use dstar::{DStarPlanStats, DStarReplanner, baseline_grid};
pub use evaluator::{DENSE_SPACING_M, EvalSeries, Evaluator, TrialMetrics};
pub use methods::{Method, ReferenceError, pure_pursuit, reference_for};
pub use plant::{Plant, Sample};
pub use runner::{
    SimError, TrialResult, evaluate, lattice_tracks, plan_from, radar_truth, run_method_trial,
    run_trial, states_along, straight_line_metrics, tracks_at, truth_fingerprint,
};
pub use scenario::{
    DEFAULT_SCENARIO_YAML, OnInfeasible, RadarSpec, Scenario, SimParams, resolve_data_file,
    validate_intel, validate_mpc,
};
