//! Experiment suites (MODEL §8): every method flies every trial against the same radar
//! realization (one seed per trial, shared); trials run in parallel.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::intel::{IntelConstraint, IntelDelivery};
use super::stats::{describe, welch_p};
use super::{Method, Scenario, run_method_trial};
use crate::mpc::MpcRcs;
use crate::radar::DetectionModel;
use crate::rcs::RcsModel;

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Suite {
    /// Risk-A*-MPC vs Theta*-, D* Lite- and RRT*-MPC (Tables 1–3).
    Compare,
    /// Risk-A*-MPC vs MPC alone and Risk-A* alone (Tables 4–5).
    Ablation,
    /// Risk-A*-MPC at UAV 400/800 km/h and radar 6/10 m/s (Tables 6–9).
    Sensitivity,
    /// Risk-A*-MPC with radar reports every 10 s and 60 s, late and noisy (`sim.intel`, else
    /// its defaults): the uncertainty-aware MPC constraint vs point tracks, on the same reports.
    Intel,
    /// Risk-A*-MPC alone on the scenario as it is (long soak campaigns).
    Soak,
    /// The paper's §4.4 dynamic-RCS ablation: Risk-A*-MPC whose MPC uses `σ(α)` vs the same
    /// MPC with `σ_max` at every aspect (`mpc.rcs: max`); the world and the evaluator keep
    /// `σ(α)`. Theta*-MPC too (since session 16): its radar-free reference runs into the
    /// radars' LOS, where the MPC's use of the aspect shows even when Risk-A*'s corridor is
    /// masked throughout.
    Rcs,
    /// Risk-A*-MPC over the RCS parameters (world, planner, MPC and evaluator alike):
    /// `σ_ref` 1 / 2 / 4 m² with `η` kept (the peak power scaled by `σ_ref,0 / σ_ref`) and
    /// `σ_front` 0.05 / 0.1 / 0.2 m².
    RcsSensitivity,
}

impl Suite {
    /// The methods of the suite.
    pub fn methods(&self) -> Vec<Method> {
        match self {
            Suite::Compare => vec![
                Method::RiskAstarMpc,
                Method::ThetaStarMpc,
                Method::DStarLiteMpc,
                Method::RrtStarMpc,
            ],
            Suite::Ablation => vec![
                Method::RiskAstarMpc,
                Method::MpcAlone,
                Method::RiskAstarAlone,
            ],
            // The paper's method, and a geometry-only reference that leads the MPC into the
            // radars' LOS, where only the aspect keeps it undetected.
            Suite::Rcs => vec![Method::RiskAstarMpc, Method::ThetaStarMpc],
            Suite::Sensitivity | Suite::Intel | Suite::Soak | Suite::RcsSensitivity => {
                vec![Method::RiskAstarMpc]
            }
        }
    }
    /// Scenario variants `(label, scenario)`.
    pub fn variants(&self, sc: &Scenario) -> Vec<(String, Scenario)> {
        match self {
            Suite::Compare | Suite::Ablation | Suite::Soak => {
                vec![("nominal".into(), sc.clone())]
            }
            Suite::Intel => {
                let base = sc.sim.intel.unwrap_or_default();
                let mut v = Vec::new();
                for interval_s in [10.0, 60.0] {
                    for constraint in [IntelConstraint::Aware, IntelConstraint::Point] {
                        let mut s = sc.clone();
                        s.sim.intel = Some(IntelDelivery {
                            interval_s,
                            constraint,
                            ..base
                        });
                        let kind = constraint.label();
                        v.push((format!("reports every {interval_s:.0} s, {kind}"), s));
                    }
                }
                v
            }
            Suite::Rcs => {
                let mut fixed = sc.clone();
                fixed.mpc.rcs = MpcRcs::Max;
                vec![
                    ("MPC sigma(alpha)".into(), sc.clone()),
                    ("MPC sigma_max".into(), fixed),
                ]
            }
            Suite::RcsSensitivity => {
                let base = sc.detection;
                let mut v = Vec::new();
                for sigma_ref in [1.0, 2.0, 4.0] {
                    let mut eq = base.equation;
                    eq.peak_power_w *= base.equation.sigma_ref_m2 / sigma_ref;
                    eq.sigma_ref_m2 = sigma_ref;
                    let mut s = sc.clone();
                    s.detection = DetectionModel::new(eq, base.rcs, base.los_clearance_m);
                    v.push((format!("sigma_ref {sigma_ref} m2"), s));
                }
                for front in [0.05, 0.2] {
                    let rcs = RcsModel {
                        sigma_front_m2: front,
                        ..base.rcs
                    };
                    let mut s = sc.clone();
                    s.detection = base.with_rcs(rcs);
                    v.push((format!("sigma_front {front} m2"), s));
                }
                v
            }
            Suite::Sensitivity => {
                let mut v = Vec::new();
                for kmh in [400.0, 800.0] {
                    let mut s = sc.clone();
                    s.limits.speed_mps = kmh / 3.6;
                    v.push((format!("UAV {kmh:.0} km/h"), s));
                }
                for mps in [6.0, 10.0] {
                    let mut s = sc.clone();
                    s.radars.iter_mut().for_each(|r| r.speed_mps = mps);
                    v.push((format!("radar {mps:.0} m/s"), s));
                }
                v
            }
        }
    }
}

/// One (variant, method, trial) outcome: a row of `trials.csv` and of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentRow {
    /// Scenario variant.
    pub variant: String,
    /// Method label.
    pub method: String,
    /// Trial index.
    pub trial: usize,
    /// Seed of the radar realization.
    pub seed: u64,
    /// Success.
    pub success: bool,
    /// Goal reached.
    pub reached_goal: bool,
    /// Total time [s].
    pub total_time_s: f64,
    /// Path length [m].
    pub path_length_m: f64,
    /// Exposure time [s].
    pub exposure_time_s: f64,
    /// LOS-visible duration [s].
    pub los_visible_s: f64,
    /// Minimum margin.
    pub min_margin: f64,
    /// MPC updates without a feasible rollout.
    pub infeasible_updates: usize,
    /// MPC updates flown on the uncertain radars' predicted positions only.
    #[serde(default)]
    pub uncovered_updates: usize,
    /// Time below `h_min` [s].
    pub below_min_time_s: f64,
    /// Time above `h_max` [s].
    pub above_max_time_s: f64,
    /// Lowest AGL flown [m].
    pub min_agl_m: f64,
    /// Reached the terrain (the trial ended there).
    pub crashed: bool,
    /// Time exposed in the evaluator's dense pass (≤ 5 m apart) [s].
    #[serde(default)]
    pub dense_exposure_time_s: f64,
    /// Largest `M/η` of the dense pass.
    #[serde(default)]
    pub dense_peak_metric_ratio: f64,
    /// Detected at the first sample, before any command (no flight could be detection-free;
    /// [`crate::sim::TrialMetrics::exposed_at_start`]).
    #[serde(default)]
    pub exposed_at_start: bool,
    /// MPC solve times [ms].
    #[serde(skip)]
    pub solve_ms: Vec<f64>,
    /// Radar truth fingerprint (the same for every method of a trial).
    pub truth_fingerprint: u64,
    /// Why the trial could not fly, if it could not.
    pub error: Option<String>,
}

/// A deterministic slice of a campaign's trials: shard `index` of `count` runs the trials
/// `k` with `k % count == index` (interleaved, so that slow and fast trials spread evenly).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice, `0 ≤ index < count`.
    pub index: usize,
    /// How many slices.
    pub count: usize,
}

/// Why a shard specification is unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("shard {value:?}: {reason}")]
pub struct ShardSpecError {
    /// The text as given.
    pub value: String,
    /// Why.
    pub reason: &'static str,
}

/// The largest shard count accepted (one shard per trial of the largest campaign is far below).
pub const MAX_SHARDS: usize = 100_000;

impl Shard {
    /// The whole campaign as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` (0-based `i`, `0 ≤ i < N ≤` [`MAX_SHARDS`]).
    pub fn parse(text: &str) -> Result<Shard, ShardSpecError> {
        let err = |reason| ShardSpecError {
            value: text.to_string(),
            reason,
        };
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| err("expected INDEX/COUNT, e.g. 0/4"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| err("INDEX is not a non-negative integer"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| err("COUNT is not a positive integer"))?;
        if count == 0 || count > MAX_SHARDS {
            return Err(err("COUNT must be in [1, 100000]"));
        }
        if index >= count {
            return Err(err(
                "INDEX must be below COUNT (shards are numbered from 0)",
            ));
        }
        Ok(Shard { index, count })
    }

    /// The trials of this shard among `0..trials`, ascending.
    pub fn trials(&self, trials: usize) -> Vec<usize> {
        (self.index..trials).step_by(self.count).collect()
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Runs `suite` on `sc`: `trials` trials with seeds `seed + k`, on `jobs` threads (0 = all).
/// `progress()` is called after every finished trial.
pub fn run_experiment(
    sc: &Scenario,
    suite: Suite,
    trials: usize,
    seed: u64,
    jobs: usize,
    progress: &(dyn Fn() + Sync),
) -> Vec<ExperimentRow> {
    let all: Vec<usize> = (0..trials).collect();
    run_experiment_trials(sc, suite, &all, seed, jobs, progress)
}

/// Runs the trials `trial_indices` (each with seed `seed + k`) of `suite` on `sc`; the rows are
/// those [`run_experiment`] gives for these trials, in the same order. `progress()` is called
/// after every finished trial.
pub fn run_experiment_trials(
    sc: &Scenario,
    suite: Suite,
    trial_indices: &[usize],
    seed: u64,
    jobs: usize,
    progress: &(dyn Fn() + Sync),
) -> Vec<ExperimentRow> {
    let variants = suite.variants(sc);
    let methods = suite.methods();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .expect("thread pool");
    let mut rows: Vec<ExperimentRow> = pool.install(|| {
        trial_indices
            .par_iter()
            .flat_map_iter(|&k| {
                let s = seed + k as u64;
                let mut out = Vec::new();
                for (label, vsc) in &variants {
                    for &m in &methods {
                        let row = match run_method_trial(vsc, s, m, &|_| {}) {
                            Ok(r) => ExperimentRow {
                                variant: label.clone(),
                                method: m.label().into(),
                                trial: k,
                                seed: s,
                                success: r.metrics.success,
                                reached_goal: r.metrics.reached_goal,
                                total_time_s: r.metrics.total_time_s,
                                path_length_m: r.metrics.path_length_m,
                                exposure_time_s: r.metrics.exposure_time_s,
                                los_visible_s: r.metrics.los_visible_s,
                                min_margin: r.metrics.min_margin,
                                infeasible_updates: r.infeasible_updates,
                                uncovered_updates: r.uncovered_updates,
                                below_min_time_s: r.metrics.below_min_time_s,
                                above_max_time_s: r.metrics.above_max_time_s,
                                min_agl_m: r.metrics.min_agl_m,
                                crashed: r.crashed,
                                dense_exposure_time_s: r.metrics.dense_exposure_time_s,
                                dense_peak_metric_ratio: r.metrics.dense_peak_metric_ratio,
                                exposed_at_start: r.metrics.exposed_at_start,
                                solve_ms: r.mpc_solve_ms,
                                truth_fingerprint: r.truth_fingerprint,
                                error: None,
                            },
                            Err(e) => ExperimentRow {
                                variant: label.clone(),
                                method: m.label().into(),
                                trial: k,
                                seed: s,
                                success: false,
                                reached_goal: false,
                                total_time_s: f64::NAN,
                                path_length_m: f64::NAN,
                                exposure_time_s: f64::NAN,
                                los_visible_s: f64::NAN,
                                min_margin: f64::NAN,
                                infeasible_updates: 0,
                                uncovered_updates: 0,
                                below_min_time_s: f64::NAN,
                                above_max_time_s: f64::NAN,
                                min_agl_m: f64::NAN,
                                crashed: false,
                                dense_exposure_time_s: f64::NAN,
                                dense_peak_metric_ratio: f64::NAN,
                                exposed_at_start: false,
                                solve_ms: Vec::new(),
                                truth_fingerprint: super::runner::truth_fingerprint(
                                    &super::radar_truth(vsc, s),
                                ),
                                error: Some(format!("{:#}", anyhow_like(&e))),
                            },
                        };
                        out.push(row);
                    }
                }
                progress();
                out
            })
            .collect()
    });
    let order = |r: &ExperimentRow| {
        (
            variants.iter().position(|v| v.0 == r.variant),
            methods.iter().position(|m| m.label() == r.method),
            r.trial,
        )
    };
    rows.sort_by_key(order);
    rows
}

fn anyhow_like(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(x) = src {
        s.push_str(": ");
        s.push_str(&x.to_string());
        src = x.source();
    }
    s
}

fn fmt_stat(x: &[f64], prec: usize) -> String {
    let d = describe(x);
    match d.n {
        0 => "N/A".into(),
        1 => format!("{:.*}", prec, d.mean),
        _ => format!(
            "{:.*} ± {:.*} [{:.*}, {:.*}]",
            prec,
            d.mean,
            prec,
            d.sd,
            prec,
            d.mean - d.ci95_half,
            prec,
            d.mean + d.ci95_half
        ),
    }
}

fn fmt_p(p: Option<f64>) -> String {
    match p {
        Some(p) if p < 1e-4 => "< 1e-4".into(),
        Some(p) => format!("{p:.4}"),
        None => "N/A".into(),
    }
}

/// Markdown tables in the paper's format, one block per variant.
pub fn tables_markdown(rows: &[ExperimentRow], title: &str) -> String {
    let mut md = format!("# {title}\n\n");
    let mut variants: Vec<&str> = Vec::new();
    for r in rows {
        if !variants.contains(&r.variant.as_str()) {
            variants.push(&r.variant);
        }
    }
    for v in variants {
        let vr: Vec<&ExperimentRow> = rows.iter().filter(|r| r.variant == v).collect();
        let mut methods: Vec<&str> = Vec::new();
        for r in &vr {
            if !methods.contains(&r.method.as_str()) {
                methods.push(&r.method);
            }
        }
        let col = |m: &str, f: &dyn Fn(&ExperimentRow) -> f64| -> Vec<f64> {
            vr.iter()
                .filter(|r| r.method == m && r.error.is_none())
                .map(|r| f(r))
                .collect()
        };
        // T and L over the trials that reached the goal (a time-out's T is the time limit);
        // LOS-visible over every flown trial.
        let reached = |m: &str, f: &dyn Fn(&ExperimentRow) -> f64| -> Vec<f64> {
            vr.iter()
                .filter(|r| r.method == m && r.error.is_none() && r.reached_goal)
                .map(|r| f(r))
                .collect()
        };
        md.push_str(&format!("## {v}\n\nSR: success with the fallback (an update without a feasible rollout flies the least-detectable terrain-safe one); SR (paper): an update without a feasible rollout is a failure, as in the paper (the same as `on_infeasible: stop`). T and L over the trials that reached the goal.\n\n| Method | SR | SR (paper) | T [s] mean ± SD [95% CI] | T_exp [s] (exposed trials) | n_exp | L [m] | LOS-visible [s] |\n|---|---|---|---|---|---|---|---|\n"));
        for &m in &methods {
            let n = vr.iter().filter(|r| r.method == m).count();
            let k = vr.iter().filter(|r| r.method == m && r.success).count();
            let k_paper = vr
                .iter()
                .filter(|r| r.method == m && r.success && r.infeasible_updates == 0)
                .count();
            let exposed: Vec<f64> = vr
                .iter()
                .filter(|r| r.method == m && r.exposure_time_s > 0.0)
                .map(|r| r.exposure_time_s)
                .collect();
            let texp = if exposed.is_empty() {
                "N/A".to_string()
            } else {
                let d = describe(&exposed);
                if d.n > 1 {
                    format!("{:.1} ± {:.1}", d.mean, d.sd)
                } else {
                    format!("{:.1}", d.mean)
                }
            };
            md.push_str(&format!(
                "| {m} | {k}/{n} | {k_paper}/{n} | {} | {texp} | {} | {} | {} |\n",
                fmt_stat(&reached(m, &|r| r.total_time_s), 1),
                exposed.len(),
                fmt_stat(&reached(m, &|r| r.path_length_m), 0),
                fmt_stat(&col(m, &|r| r.los_visible_s), 1)
            ));
        }
        if methods.len() > 1 {
            md.push_str(&format!("\nWelch's t-test (two-sided) vs {} (T and L over the trials that reached the goal):\n\n| Method | p(T) | p(L) | p(LOS-visible) |\n|---|---|---|---|\n", methods[0]));
            for &m in &methods[1..] {
                let p = |f: &dyn Fn(&ExperimentRow) -> f64| {
                    fmt_p(welch_p(&col(methods[0], f), &col(m, f)))
                };
                let p_reached = |f: &dyn Fn(&ExperimentRow) -> f64| {
                    fmt_p(welch_p(&reached(methods[0], f), &reached(m, f)))
                };
                md.push_str(&format!(
                    "| {m} | {} | {} | {} |\n",
                    p_reached(&|r| r.total_time_s),
                    p_reached(&|r| r.path_length_m),
                    p(&|r| r.los_visible_s)
                ));
            }
        }
        md.push_str("\nAltitude band and fallbacks (flown trials):\n\n| Method | trials below h_min | time below h_min [s] | terrain contact | min AGL [m] | time above h_max [s] | updates without a feasible rollout | updates not covering uncertain radars | dense pass: exposed trials, peak M/η | detected at the start (t = 0) |\n|---|---|---|---|---|---|---|---|---|---|\n");
        for &m in &methods {
            let flown: Vec<&&ExperimentRow> = vr
                .iter()
                .filter(|r| r.method == m && r.error.is_none())
                .collect();
            let below = flown.iter().filter(|r| r.below_min_time_s > 0.0).count();
            let crashes = flown.iter().filter(|r| r.crashed).count();
            let min_agl = flown
                .iter()
                .map(|r| r.min_agl_m)
                .fold(f64::INFINITY, f64::min);
            let infeasible: usize = flown.iter().map(|r| r.infeasible_updates).sum();
            let uncovered: usize = flown.iter().map(|r| r.uncovered_updates).sum();
            let dense_exposed = flown
                .iter()
                .filter(|r| r.dense_exposure_time_s > 0.0)
                .count();
            let dense_peak = flown
                .iter()
                .map(|r| r.dense_peak_metric_ratio)
                .fold(0.0f64, f64::max);
            let at_start = flown.iter().filter(|r| r.exposed_at_start).count();
            md.push_str(&format!(
                "| {m} | {below}/{} | {} | {crashes} | {} | {} | {infeasible} | {uncovered} | {dense_exposed}, {dense_peak:.3} | {at_start} |\n",
                flown.len(),
                fmt_stat(&col(m, &|r| r.below_min_time_s), 1),
                if min_agl.is_finite() {
                    format!("{min_agl:.1}")
                } else {
                    "N/A".into()
                },
                fmt_stat(&col(m, &|r| r.above_max_time_s), 1),
            ));
        }
        md.push_str("\nMPC solve time per update [ms]:\n\n| Method | mean ± SD | p95 | max | updates |\n|---|---|---|---|---|\n");
        for &m in &methods {
            let mut all: Vec<f64> = vr
                .iter()
                .filter(|r| r.method == m)
                .flat_map(|r| r.solve_ms.iter().copied())
                .collect();
            if all.is_empty() {
                md.push_str(&format!("| {m} | N/A | N/A | N/A | 0 |\n"));
                continue;
            }
            all.sort_by(f64::total_cmp);
            let d = describe(&all);
            let p95 = all[((0.95 * all.len() as f64).ceil() as usize).clamp(1, all.len()) - 1];
            md.push_str(&format!(
                "| {m} | {:.1} ± {:.1} | {:.1} | {:.1} | {} |\n",
                d.mean,
                d.sd,
                p95,
                all[all.len() - 1],
                all.len()
            ));
        }
        let failed: Vec<&&ExperimentRow> = vr.iter().filter(|r| r.error.is_some()).collect();
        if !failed.is_empty() {
            md.push_str("\nTrials that could not fly (counted as failures):\n\n");
            for r in failed {
                md.push_str(&format!(
                    "- {} trial {} (seed {}): {}\n",
                    r.method,
                    r.trial,
                    r.seed,
                    r.error.as_deref().unwrap_or("")
                ));
            }
        }
        md.push('\n');
    }
    md
}
