//! `experiment`: methods compared on identical radar realizations per trial.

use std::path::PathBuf;
use std::time::Instant;

use super::{AppError, create_dir, experiment_figures, write_json_file, write_text};
use crate::report;
use crate::sim::Scenario;
use crate::sim::experiment::{ExperimentRow, Suite, run_experiment, tables_markdown};

/// What to run and where to write it.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    /// The suite.
    pub suite: Suite,
    /// Trials per method (≥ 1); trial k uses `seed + k` for every method.
    pub trials: usize,
    /// Base seed.
    pub seed: u64,
    /// Parallel trials (0 = one per core).
    pub jobs: usize,
    /// Output directory (created).
    pub out: PathBuf,
    /// Draw the box plots and the paths of trial 0.
    pub figures: bool,
}

/// What an experiment produced.
#[derive(Debug, Clone)]
pub struct ExperimentOutcome {
    /// One row per (variant, method, trial), as in `trials.csv`.
    pub rows: Vec<ExperimentRow>,
    /// `tables.md`.
    pub markdown: String,
    /// Wall time [s].
    pub wall_s: f64,
}

/// Runs the suite and writes `tables.md`, `trials.csv`, `summary.json` and the figures.
/// `progress()` is called after every finished trial (from worker threads).
pub fn experiment(
    sc: &Scenario,
    opts: &ExperimentOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<ExperimentOutcome, AppError> {
    if opts.trials == 0 {
        return Err(AppError::Argument {
            field: "--trials",
            message: "must be >= 1, got 0".into(),
        });
    }
    create_dir(&opts.out)?;
    let t0 = Instant::now();
    let rows = run_experiment(sc, opts.suite, opts.trials, opts.seed, opts.jobs, progress);
    let title = format!(
        "{} — {:?} suite, {} trials from seed {}, altitude model {:?}",
        sc.name, opts.suite, opts.trials, opts.seed, sc.sim.altitude_model
    );
    let markdown = tables_markdown(&rows, &title);
    let out = &opts.out;
    write_text(&out.join("tables.md"), &markdown)?;
    report::write_csv(&out.join("trials.csv"), &rows)?;
    write_json_file(&out.join("summary.json"), &rows)?;
    if opts.figures {
        experiment_figures(sc, opts.suite, opts.seed, &rows, out)?;
    }
    Ok(ExperimentOutcome {
        rows,
        markdown,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}
