//! `simulate`: closed-loop trials of one method (Risk-A* + MPC by default) with the
//! independent evaluator.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use super::{AppError, create_dir, scenario_line, trial_figures, write_json_file, write_text};
use crate::report::{self, FailedTrial, SummaryJson};
use crate::sim::{Method, Scenario, TrialResult, run_method_trial};

/// What to run and where to write it.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Trials (radar realizations), ≥ 1.
    pub trials: usize,
    /// Base seed; trial k uses `seed + k`.
    pub seed: u64,
    /// Output directory (created).
    pub out: PathBuf,
    /// Draw the PNG figures of the first trial.
    pub figures: bool,
    /// Also write the first trial as a rosbag2 MCAP bag into this new directory.
    pub bag: Option<PathBuf>,
    /// The method flown (reference generator + executor).
    pub method: Method,
}

/// Progress of a simulation, reported to the caller's callback.
#[derive(Debug, Clone, Copy)]
pub enum TrialProgress {
    /// Trial `trial` has flown `fraction` of its time budget.
    Flying {
        /// Trial index.
        trial: usize,
        /// Fraction in `[0, 1]`.
        fraction: f64,
    },
    /// Trial `trial` is over.
    Done {
        /// Trial index.
        trial: usize,
        /// Whether it succeeded (`None`: it could not fly).
        success: Option<bool>,
    },
}

/// What a simulation produced.
#[derive(Debug, Clone)]
pub struct SimulateOutcome {
    /// `summary.json` as written.
    pub summary: SummaryJson,
    /// Every trial that flew.
    pub results: Vec<TrialResult>,
    /// Messages per topic of the bag, when one was written.
    pub bag_counts: Option<BTreeMap<String, u64>>,
    /// Wall time [s].
    pub wall_s: f64,
}

impl SimulateOutcome {
    /// `README.md` of the output directory: what ran, how each trial ended, what each file is.
    pub fn readme(&self, sc: &Scenario, opts: &SimulateOptions) -> String {
        let mut s = format!(
            "# simulate: {} trial(s) of {} from seed {}\n\n{}\n\n",
            opts.trials,
            opts.method.label(),
            opts.seed,
            scenario_line(sc)
        );
        for t in &self.summary.trials {
            let m = &t.metrics;
            let verdict = if m.success {
                "success".to_string()
            } else {
                let mut why = Vec::new();
                if !m.reached_goal {
                    why.push("goal not reached".to_string());
                }
                if m.exposure_time_s > 0.0 {
                    why.push(format!("detected for {:.1} s", m.exposure_time_s));
                }
                if m.exposed_at_start {
                    why.push("already detected at the start, before any command".into());
                }
                if m.below_min_samples > 0 {
                    why.push(format!("{:.1} s below h_min", m.below_min_time_s));
                }
                if m.terrain_contact {
                    why.push("reached the terrain".into());
                }
                if m.dense_exposure_time_s > 0.0 && m.exposure_time_s == 0.0 {
                    why.push(format!(
                        "detected for {:.2} s between samples (dense pass)",
                        m.dense_exposure_time_s
                    ));
                }
                format!("FAILED ({})", why.join(", "))
            };
            let _ = writeln!(
                s,
                "- trial {} (seed {}): {verdict}; {:.1} s, {:.1} km, LOS-visible {:.1} s, lowest {:.1} m AGL; dense pass ({} points, <= {} m apart): peak M/eta {:.3}, exposed {:.2} s, lowest {:.1} m AGL; {} replans ({} discarded), {} updates without a feasible rollout",
                t.trial,
                t.seed,
                m.total_time_s,
                m.path_length_m / 1000.0,
                m.los_visible_s,
                m.min_agl_m,
                m.dense_points,
                crate::sim::DENSE_SPACING_M,
                m.dense_peak_metric_ratio,
                m.dense_exposure_time_s,
                m.dense_min_agl_m,
                t.replans,
                t.replans_discarded,
                t.infeasible_updates
            );
        }
        for f in &self.summary.failed_to_start {
            let _ = writeln!(
                s,
                "- trial {} (seed {}): could not fly: {}",
                f.trial, f.seed, f.error
            );
        }
        s.push_str(
            "\n## Files\n\n\
             - `summary.json`: every trial's metrics (independent evaluator) and MPC solve times.\n\
             - `trajectory_NNN.csv`: trial NNN's plant samples (full precision; `mpc-step --trajectory` reads a row back).\n\
             - `reference_000.csv`: trial 0's first reference path (`mpc-step --reference` reads it).\n\
             - `references_000.csv`: every reference trial 0 flew (`reference` index, `adopted_s`, then the columns of `reference_000.csv`).\n",
        );
        if opts.figures {
            s.push_str(
                "- `risk_heatmap.png`: trial 0's reference and flown path over the risk at t = 0.\n\
                 - `terrain_3d.png`: the flown path over the terrain.\n\
                 - `metric.png`: fused detectability M/eta over time (detected where >= 1).\n\
                 - `agl.png`: height above terrain against the AGL band.\n\
                 - `los.png`, `sigma.png`: line of sight to a radar; RCS towards it.\n",
            );
        }
        if let Some(b) = &opts.bag {
            let _ = writeln!(s, "- `{}`: trial 0 as a rosbag2 MCAP bag.", b.display());
        }
        s
    }

    /// The per-trial table and the success / solve-time line, as printed by the CLI.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:>5} {:>8} {:>8} {:>8} {:>10} {:>8} {:>8} {:>10} {:>9} {:>7} {:>6}\n",
            "trial",
            "success",
            "goal",
            "T [s]",
            "L [m]",
            "LOS [s]",
            "Texp [s]",
            "min marg",
            "dense M/η",
            "replan",
            "infeas"
        );
        for t in &self.summary.trials {
            let m = &t.metrics;
            let _ = writeln!(
                s,
                "{:>5} {:>8} {:>8} {:>8.1} {:>10.0} {:>8.1} {:>8.1} {:>10.1} {:>9.3} {:>7} {:>6}",
                t.trial,
                m.success,
                m.reached_goal,
                m.total_time_s,
                m.path_length_m,
                m.los_visible_s,
                m.exposure_time_s,
                m.min_margin,
                m.dense_peak_metric_ratio,
                t.replans,
                t.infeasible_updates
            );
        }
        for f in &self.summary.failed_to_start {
            let _ = writeln!(s, "{:>5} {:>8} {}", f.trial, "false", f.error);
        }
        let m = self.summary.mpc_solve_ms;
        let _ = write!(
            s,
            "success {}/{} | MPC solve ms: mean {:.1}, median {:.1}, p95 {:.1}, p99 {:.1}, max {:.1} over {} updates | wall {:.1} s",
            self.summary.successes,
            self.summary.trials.len() + self.summary.failed_to_start.len(),
            m.mean,
            m.median,
            m.p95,
            m.p99,
            m.max,
            m.count,
            self.wall_s
        );
        s
    }
}

/// Runs `opts.trials` trials one after another (each MPC update is itself parallel) and writes
/// `summary.json`, `trajectory_NNN.csv`, `reference_000.csv`, the figures and the bag.
pub fn simulate(
    sc: &Scenario,
    opts: &SimulateOptions,
    progress: &dyn Fn(TrialProgress),
) -> Result<SimulateOutcome, AppError> {
    if opts.trials == 0 {
        return Err(AppError::Argument {
            field: "--trials",
            message: "must be >= 1, got 0".into(),
        });
    }
    if let Some(b) = opts.bag.as_deref().filter(|b| b.exists()) {
        return Err(AppError::Argument {
            field: "--bag",
            message: format!(
                "{}: already exists (a bag directory must be new)",
                b.display()
            ),
        });
    }
    create_dir(&opts.out)?;
    let t0 = Instant::now();
    let mut results: Vec<TrialResult> = Vec::with_capacity(opts.trials);
    let mut failures = Vec::new();
    for k in 0..opts.trials {
        let seed = opts.seed + k as u64;
        let flying = |fraction| progress(TrialProgress::Flying { trial: k, fraction });
        match run_method_trial(sc, seed, opts.method, &flying) {
            Ok(r) => {
                progress(TrialProgress::Done {
                    trial: k,
                    success: Some(r.metrics.success),
                });
                results.push(r);
            }
            Err(e) => {
                let mut msg = e.to_string();
                let mut src = std::error::Error::source(&e);
                while let Some(s) = src {
                    let _ = write!(msg, ": {s}");
                    src = s.source();
                }
                log::error!("trial {k} (seed {seed}) could not fly: {msg}");
                progress(TrialProgress::Done {
                    trial: k,
                    success: None,
                });
                failures.push(FailedTrial {
                    trial: k,
                    seed,
                    error: msg,
                });
            }
        }
    }
    let mut summary = SummaryJson::new(sc, &results);
    summary.failed_to_start = failures;
    for (t, r) in summary.trials.iter_mut().zip(&results) {
        // Trial indices count the failed ones too.
        t.trial = (r.seed - opts.seed) as usize;
    }
    let out = &opts.out;
    write_json_file(&out.join("summary.json"), &summary)?;
    for (k, r) in results.iter().enumerate() {
        report::write_csv(
            &out.join(format!("trajectory_{k:03}.csv")),
            &report::trajectory_rows(sc, r),
        )?;
    }
    let mut bag_counts = None;
    if let Some(r) = results.first() {
        report::write_csv(
            &out.join("reference_000.csv"),
            &report::reference_rows(sc.terrain.geometry(), &r.reference),
        )?;
        report::write_csv(
            &out.join("references_000.csv"),
            &report::flown_reference_rows(sc.terrain.geometry(), r),
        )?;
        if let Some(b) = &opts.bag {
            bag_counts = Some(report::bag::write_trial_bag(sc, r, b)?);
        }
        if opts.figures {
            trial_figures(sc, r, out)?;
        }
    }
    let outcome = SimulateOutcome {
        summary,
        results,
        bag_counts,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    write_text(&out.join("README.md"), &outcome.readme(sc, opts))?;
    Ok(outcome)
}
