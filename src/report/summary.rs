//! Summary JSON and CSV writers.

use serde::Serialize;

use crate::sim::{Scenario, TrialMetrics, TrialResult};

/// MPC solve-time statistics [ms].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SolveStats {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Number of updates.
    pub count: usize,
}

impl SolveStats {
    /// Statistics of `ms` (all zero when empty).
    pub fn of(ms: &[f64]) -> Self {
        if ms.is_empty() {
            return SolveStats {
                mean: 0.0,
                median: 0.0,
                p95: 0.0,
                p99: 0.0,
                max: 0.0,
                count: 0,
            };
        }
        let mut v = ms.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        SolveStats {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            median: rank(0.5),
            p95: rank(0.95),
            p99: rank(0.99),
            max: v[v.len() - 1],
            count: v.len(),
        }
    }
}

/// One trial in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct TrialSummary {
    /// Trial index.
    pub trial: usize,
    /// Seed of the radar realization.
    pub seed: u64,
    /// Evaluator metrics.
    #[serde(flatten)]
    pub metrics: TrialMetrics,
    /// Initial plan time [s].
    pub plan_time_s: f64,
    /// Initial plan expansions.
    pub plan_expansions: usize,
    /// Replans (references flown).
    pub replans: usize,
    /// Cover-lost replans discarded (the update on them was not covered either).
    pub replans_discarded: usize,
    /// MPC updates with no feasible rollout.
    pub infeasible_updates: usize,
    /// MPC updates in stall mode.
    pub stall_updates: usize,
    /// Per-trial MPC solve time.
    pub mpc_solve_ms: SolveStats,
}

/// A trial that could not fly.
#[derive(Debug, Clone, Serialize)]
pub struct FailedTrial {
    /// Trial index.
    pub trial: usize,
    /// Seed.
    pub seed: u64,
    /// Why.
    pub error: String,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryJson {
    /// Scenario name.
    pub scenario: String,
    /// Terrain source.
    pub terrain: String,
    /// Altitude model.
    pub altitude_model: crate::kinematics::AltitudeModel,
    /// What the hard constraint knew of the tracks (`sim.tracks`, or `sim.intel.constraint`).
    pub tracks: crate::sim::intel::IntelConstraint,
    /// Threshold η.
    pub eta: f64,
    /// Trials.
    pub trials: Vec<TrialSummary>,
    /// Successful trials.
    pub successes: usize,
    /// Trials that could not fly (no initial plan): counted as failures.
    pub failed_to_start: Vec<FailedTrial>,
    /// MPC solve time over all updates of all trials.
    pub mpc_solve_ms: SolveStats,
}

impl SummaryJson {
    /// Builds the summary of `results`.
    pub fn new(sc: &Scenario, results: &[TrialResult]) -> Self {
        let trials = results
            .iter()
            .enumerate()
            .map(|(i, r)| TrialSummary {
                trial: i,
                seed: r.seed,
                metrics: r.metrics.clone(),
                plan_time_s: r.plan_time_s,
                plan_expansions: r.plan_expansions,
                replans: r.replans,
                replans_discarded: r.replans_discarded,
                infeasible_updates: r.infeasible_updates,
                stall_updates: r.stall_updates,
                mpc_solve_ms: SolveStats::of(&r.mpc_solve_ms),
            })
            .collect();
        let all: Vec<f64> = results
            .iter()
            .flat_map(|r| r.mpc_solve_ms.iter().copied())
            .collect();
        SummaryJson {
            scenario: sc.name.clone(),
            terrain: sc.terrain_source.clone(),
            altitude_model: sc.sim.altitude_model,
            tracks: sc.sim.intel.map_or(sc.sim.tracks, |d| d.constraint),
            eta: sc.detection.eta(),
            successes: results.iter().filter(|r| r.metrics.success).count(),
            failed_to_start: Vec::new(),
            trials,
            mpc_solve_ms: SolveStats::of(&all),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_stats_nearest_rank() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        let s = SolveStats::of(&v);
        assert_eq!(
            (s.mean, s.median, s.p95, s.p99, s.max, s.count),
            (10.5, 10.0, 19.0, 20.0, 20.0, 20)
        );
    }
}
