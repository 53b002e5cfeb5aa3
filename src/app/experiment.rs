//! `experiment`: methods compared on identical radar realizations per trial — a whole campaign
//! on one machine, one deterministic shard of it (`--shard i/N`), or the merge of shards run
//! anywhere (`experiment merge DIR…`) into the tables of the whole campaign.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{
    AppError, create_dir, experiment_boxplots, experiment_paths, write_json_file, write_text,
};
use crate::report;
use crate::sim::Scenario;
use crate::sim::experiment::{ExperimentRow, Shard, Suite, run_experiment_trials, tables_markdown};

/// What to run and where to write it.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    /// The suite.
    pub suite: Suite,
    /// Trials per method (≥ 1) of the whole campaign; trial k uses `seed + k` for every method.
    pub trials: usize,
    /// Base seed.
    pub seed: u64,
    /// Parallel trials (0 = one per core).
    pub jobs: usize,
    /// Output directory (created).
    pub out: PathBuf,
    /// Draw the box plots and the paths of trial 0.
    pub figures: bool,
    /// Run only this slice of the trials and write a shard directory for
    /// [`experiment_merge`]; `None` runs the whole campaign.
    pub shard: Option<Shard>,
}

/// What an experiment (or a merge) produced.
#[derive(Debug, Clone)]
pub struct ExperimentOutcome {
    /// One row per (variant, method, trial), as in `trials.csv`.
    pub rows: Vec<ExperimentRow>,
    /// `tables.md`.
    pub markdown: String,
    /// Wall time [s].
    pub wall_s: f64,
}

/// The identification a shard directory carries in `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// The crate version that ran it.
    pub crate_version: String,
    /// The suite.
    pub suite: Suite,
    /// Trials of the whole campaign.
    pub trials: usize,
    /// Base seed of the whole campaign.
    pub seed: u64,
    /// Which slice this is.
    pub shard: Shard,
    /// The trials this shard ran (ascending).
    pub shard_trials: Vec<usize>,
    /// Scenario name.
    pub scenario_name: String,
    /// [`Scenario::fingerprint`] as 16 hex digits.
    pub scenario_fingerprint: String,
    /// The title of the whole campaign's `tables.md`.
    pub title: String,
}

/// The `format` of `shard.json`.
pub const SHARD_FORMAT: &str = "risk_guidance experiment shard v1";

/// One MPC solve time of `solve_times.csv` (wall time: differs from run to run).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SolveTimeRow {
    variant: String,
    method: String,
    trial: usize,
    update: usize,
    solve_ms: f64,
}

fn campaign_title(sc: &Scenario, suite: Suite, trials: usize, seed: u64) -> String {
    format!(
        "{} — {:?} suite, {} trials from seed {}, altitude model {:?}",
        sc.name, suite, trials, seed, sc.sim.altitude_model
    )
}

/// Runs the campaign (or the shard `opts.shard` of it) and writes `tables.md`, `trials.csv`,
/// `summary.json`, `solve_times.csv` and the figures; a shard also writes `shard.json` and
/// draws only `paths.png`, and only if it holds trial 0. `progress()` is called after every
/// finished trial (from worker threads).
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
    let shard = opts.shard.unwrap_or(Shard::WHOLE);
    let shard_trials = shard.trials(opts.trials);
    if shard_trials.is_empty() {
        return Err(AppError::Argument {
            field: "--shard",
            message: format!(
                "shard {shard} of {} trials holds no trial (use at most {} shards)",
                opts.trials, opts.trials
            ),
        });
    }
    create_dir(&opts.out)?;
    let t0 = Instant::now();
    let rows = run_experiment_trials(
        sc,
        opts.suite,
        &shard_trials,
        opts.seed,
        opts.jobs,
        progress,
    );
    let title = campaign_title(sc, opts.suite, opts.trials, opts.seed);
    let out = &opts.out;
    let markdown = match opts.shard {
        None => tables_markdown(&rows, &title),
        Some(s) => tables_markdown(&rows, &format!("{title} — shard {s} only")),
    };
    write_outputs(out, &rows, &markdown)?;
    if let Some(s) = opts.shard {
        let manifest = ShardManifest {
            format: SHARD_FORMAT.into(),
            crate_version: env!("CARGO_PKG_VERSION").into(),
            suite: opts.suite,
            trials: opts.trials,
            seed: opts.seed,
            shard: s,
            shard_trials: shard_trials.clone(),
            scenario_name: sc.name.clone(),
            scenario_fingerprint: format!("{:016x}", sc.fingerprint()),
            title,
        };
        write_json_file(&out.join("shard.json"), &manifest)?;
    } else if opts.figures {
        experiment_boxplots(&rows, out)?;
    }
    if opts.figures && shard_trials.first() == Some(&0) {
        experiment_paths(sc, opts.suite, opts.seed, out)?;
    }
    Ok(ExperimentOutcome {
        rows,
        markdown,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// `tables.md`, `trials.csv`, `summary.json` and `solve_times.csv`.
fn write_outputs(out: &Path, rows: &[ExperimentRow], markdown: &str) -> Result<(), AppError> {
    write_text(&out.join("tables.md"), markdown)?;
    report::write_csv(&out.join("trials.csv"), rows)?;
    write_json_file(&out.join("summary.json"), rows)?;
    let solves: Vec<SolveTimeRow> = rows
        .iter()
        .flat_map(|r| {
            r.solve_ms
                .iter()
                .enumerate()
                .map(|(update, &solve_ms)| SolveTimeRow {
                    variant: r.variant.clone(),
                    method: r.method.clone(),
                    trial: r.trial,
                    update,
                    solve_ms,
                })
        })
        .collect();
    report::write_csv(&out.join("solve_times.csv"), &solves)?;
    Ok(())
}

fn merge_error(dir: &Path, field: &'static str, message: String) -> AppError {
    AppError::Merge {
        dir: dir.to_path_buf(),
        field,
        message,
    }
}

fn read_manifest(dir: &Path) -> Result<ShardManifest, AppError> {
    let path = dir.join("shard.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        merge_error(
            dir,
            "shard.json",
            format!("not a shard directory ({e}; write one with experiment --shard I/N --out DIR)"),
        )
    })?;
    let m: ShardManifest = serde_json::from_str(&text)
        .map_err(|e| merge_error(dir, "shard.json", format!("does not parse: {e}")))?;
    if m.format != SHARD_FORMAT {
        return Err(merge_error(
            dir,
            "format",
            format!("{:?} is not {SHARD_FORMAT:?}", m.format),
        ));
    }
    Ok(m)
}

/// Merges shard directories written by [`experiment`] with `shard: Some(..)` into `out`: the
/// same `tables.md`, `trials.csv` and `summary.json` as the whole campaign run at once
/// (byte-identical apart from the MPC solve times, which are wall times), `solve_times.csv`,
/// the box plots, and `paths.png` copied from the shard that flew trial 0.
///
/// Every shard `0..N` must be there exactly once, and all must agree on the crate version,
/// suite, trial count, seed, shard count and scenario fingerprint; every (variant, method)
/// must have exactly one row per trial. Otherwise nothing is written and the error names the
/// directory and the field.
pub fn experiment_merge(dirs: &[PathBuf], out: &Path) -> Result<ExperimentOutcome, AppError> {
    let t0 = Instant::now();
    let Some(first_dir) = dirs.first() else {
        return Err(AppError::Argument {
            field: "DIR",
            message: "no shard directory given".into(),
        });
    };
    let first = read_manifest(first_dir)?;
    let mut by_index: BTreeMap<usize, (&PathBuf, ShardManifest)> = BTreeMap::new();
    for dir in dirs {
        let m = read_manifest(dir)?;
        let differs = |field: &'static str, a: String, b: String| {
            merge_error(
                dir,
                field,
                format!("{a} differs from {b} in {}", first_dir.display()),
            )
        };
        macro_rules! same {
            ($field:ident, $name:literal) => {
                if m.$field != first.$field {
                    return Err(differs(
                        $name,
                        format!("{:?}", m.$field),
                        format!("{:?}", first.$field),
                    ));
                }
            };
        }
        same!(crate_version, "crate_version");
        same!(suite, "suite");
        same!(trials, "trials");
        same!(seed, "seed");
        same!(scenario_fingerprint, "scenario_fingerprint");
        same!(title, "title");
        if m.shard.count != first.shard.count {
            return Err(differs(
                "shard.count",
                m.shard.count.to_string(),
                first.shard.count.to_string(),
            ));
        }
        if m.shard_trials != m.shard.trials(m.trials) {
            return Err(merge_error(
                dir,
                "shard_trials",
                format!(
                    "{:?} are not the trials of shard {} of {}",
                    m.shard_trials, m.shard, m.trials
                ),
            ));
        }
        if let Some((other, _)) = by_index.get(&m.shard.index) {
            return Err(merge_error(
                dir,
                "shard.index",
                format!(
                    "shard {} is also in {} (each shard once)",
                    m.shard,
                    other.display()
                ),
            ));
        }
        by_index.insert(m.shard.index, (dir, m));
    }
    if let Some(missing) = (0..first.shard.count).find(|i| !by_index.contains_key(i)) {
        return Err(merge_error(
            first_dir,
            "shard.index",
            format!(
                "shard {missing}/{} is missing (got {} of {} shards)",
                first.shard.count,
                by_index.len(),
                first.shard.count
            ),
        ));
    }

    let methods: Vec<&str> = first.suite.methods().iter().map(|m| m.label()).collect();
    let mut variants: Vec<String> = Vec::new();
    let mut rows: Vec<ExperimentRow> = Vec::new();
    for (dir, m) in by_index.values() {
        let mut shard_rows: Vec<ExperimentRow> = report::read_csv(&dir.join("trials.csv"))?;
        let solves: Vec<SolveTimeRow> = report::read_csv(&dir.join("solve_times.csv"))?;
        attach_solve_times(dir, &mut shard_rows, solves)?;
        check_shard_rows(dir, m, &methods, &mut variants, &shard_rows)?;
        rows.extend(shard_rows);
    }
    rows.sort_by_key(|r| {
        (
            variants.iter().position(|v| *v == r.variant),
            methods.iter().position(|m| *m == r.method),
            r.trial,
        )
    });
    create_dir(out)?;
    let markdown = tables_markdown(&rows, &first.title);
    write_outputs(out, &rows, &markdown)?;
    experiment_boxplots(&rows, out)?;
    let (dir0, _) = &by_index[&0];
    let paths = dir0.join("paths.png");
    if paths.exists() {
        std::fs::copy(&paths, out.join("paths.png")).map_err(|source| AppError::Io {
            path: paths.clone(),
            source,
        })?;
    }
    Ok(ExperimentOutcome {
        rows,
        markdown,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Puts every solve time back on its row, in update order.
fn attach_solve_times(
    dir: &Path,
    rows: &mut [ExperimentRow],
    solves: Vec<SolveTimeRow>,
) -> Result<(), AppError> {
    for s in solves {
        let Some(r) = rows
            .iter_mut()
            .find(|r| r.variant == s.variant && r.method == s.method && r.trial == s.trial)
        else {
            return Err(merge_error(
                dir,
                "solve_times.csv",
                format!(
                    "a solve time of {} / {} trial {} has no row in trials.csv",
                    s.variant, s.method, s.trial
                ),
            ));
        };
        if s.update != r.solve_ms.len() {
            return Err(merge_error(
                dir,
                "solve_times.csv",
                format!(
                    "{} / {} trial {}: update {} where {} was expected",
                    s.variant,
                    s.method,
                    s.trial,
                    s.update,
                    r.solve_ms.len()
                ),
            ));
        }
        r.solve_ms.push(s.solve_ms);
    }
    Ok(())
}

/// Every (variant, method) of the suite has exactly one row per trial of the shard; the
/// variants are the same in every shard (their order is taken from the first).
fn check_shard_rows(
    dir: &Path,
    m: &ShardManifest,
    methods: &[&str],
    variants: &mut Vec<String>,
    rows: &[ExperimentRow],
) -> Result<(), AppError> {
    let mut these: Vec<String> = Vec::new();
    for r in rows {
        if !these.contains(&r.variant) {
            these.push(r.variant.clone());
        }
    }
    if variants.is_empty() {
        *variants = these.clone();
    } else if *variants != these {
        return Err(merge_error(
            dir,
            "variant",
            format!("variants {these:?} differ from {variants:?} of shard 0"),
        ));
    }
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            return Err(merge_error(
                dir,
                "method",
                format!("{:?} is not a method of the {:?} suite", r.method, m.suite),
            ));
        }
        if !m.shard_trials.contains(&r.trial) || r.seed != m.seed + r.trial as u64 {
            return Err(merge_error(
                dir,
                "trial",
                format!(
                    "trial {} (seed {}) does not belong to shard {} from seed {}",
                    r.trial, r.seed, m.shard, m.seed
                ),
            ));
        }
    }
    let expected = these.len() * methods.len() * m.shard_trials.len();
    let mut keys: Vec<(&str, &str, usize)> = rows
        .iter()
        .map(|r| (r.variant.as_str(), r.method.as_str(), r.trial))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    if keys.len() != rows.len() || rows.len() != expected {
        return Err(merge_error(
            dir,
            "trials.csv",
            format!(
                "{} rows ({} distinct) where {} variants x {} methods x {} trials = {expected} were expected",
                rows.len(),
                keys.len(),
                these.len(),
                methods.len(),
                m.shard_trials.len()
            ),
        ));
    }
    Ok(())
}
