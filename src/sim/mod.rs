//! Scenario loading, the closed-loop plant, the independent evaluator and trial runs.

mod evaluator;
mod plant;
mod runner;
mod scenario;

pub use evaluator::{EvalSeries, Evaluator, TrialMetrics};
pub use plant::{Plant, Sample};
pub use runner::{
    SimError, TrialResult, evaluate, plan_from, radar_truth, run_trial, straight_line_metrics,
    tracks_at,
};
pub use scenario::{
    DEFAULT_SCENARIO_YAML, OnInfeasible, RadarSpec, Scenario, SimParams, resolve_data_file,
};
