//! The command-line tool's work as library functions with typed inputs and outputs:
//! [`simulate()`], [`experiment()`], [`plan()`], [`mpc_step()`] and [`export()`]. The binary
//! `risk-guidance` only parses arguments, sets up logging and a progress bar, and prints what
//! these return; tests call them directly.
//!
//! Every function takes a resolved [`Scenario`] ([`load_scenario`]) and writes its files into
//! an output directory it creates; a failure is an [`AppError`] naming the file or argument.

mod experiment;
mod export;
mod figures;
mod mpc_step;
mod plan;
mod replay;
mod simulate;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use experiment::{
    ExperimentOptions, ExperimentOutcome, SHARD_FORMAT, ShardManifest, experiment, experiment_merge,
};
pub use export::{ExportOutcome, ScenarioExport, export};
pub use figures::{
    experiment_boxplots, experiment_figures, experiment_paths, plan_figure, trial_figures,
};
pub use mpc_step::{
    HistoryUpdate, MpcStepReport, MpcStepRequest, PredictedRadar, PredictedRadars, RolloutReport,
    StepState, mpc_step, nominal_or_realized_tracks, request_from_trajectory,
};
pub use plan::{PlanReport, plan};
pub use replay::replay;
pub use simulate::{SimulateOptions, SimulateOutcome, TrialProgress, simulate};

use crate::config::ConfigError;
use crate::kinematics::AltitudeModel;
use crate::planner::PlanError;
use crate::report::bag::BagError;
use crate::report::{CsvError, FigureError};
use crate::sim::Scenario;
use crate::terrain::DemError;

/// Why a command could not do its work.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// An argument is unusable.
    #[error("{field}: {message}")]
    Argument {
        /// The argument (as the command line spells it).
        field: &'static str,
        /// Why, with the value.
        message: String,
    },
    /// The scenario could not be loaded.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Shard directories cannot be merged.
    #[error("{dir}: {field}: {message}")]
    Merge {
        /// The shard directory at fault.
        dir: PathBuf,
        /// The file or manifest field.
        field: &'static str,
        /// Why, with the values.
        message: String,
    },
    /// JSON could not be written.
    #[error("{path}: JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// A CSV file could not be written or read.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] FigureError),
    /// A bag could not be written.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The terrain could not be written.
    #[error(transparent)]
    Dem(#[from] DemError),
    /// Risk-A* found no reference.
    /// (The message carries the planner's error; it is not also a `source`, so that a report of
    /// the error chain does not print it twice.)
    #[error("planning the reference: {0}")]
    Plan(PlanError),
}

impl From<PlanError> for AppError {
    fn from(e: PlanError) -> Self {
        AppError::Plan(e)
    }
}

/// Where a command's scenario comes from.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScenarioSource<'a> {
    /// Scenario YAML (`None`: the embedded default).
    pub scenario: Option<&'a Path>,
    /// Directory against which relative DEM paths resolve.
    pub data_dir: Option<&'a Path>,
    /// A GeoTIFF DEM replacing the scenario's terrain.
    pub dem: Option<&'a Path>,
    /// Overrides the scenario's altitude model.
    pub altitude_model: Option<AltitudeModel>,
}

/// Loads and validates the scenario `src` names.
pub fn load_scenario(src: &ScenarioSource) -> Result<Scenario, AppError> {
    let mut sc = match src.scenario {
        Some(p) => Scenario::load(p, src.data_dir, src.dem)?,
        None if src.dem.is_some() => Scenario::from_yaml(
            crate::sim::DEFAULT_SCENARIO_YAML,
            "<embedded default>",
            src.data_dir,
            src.dem,
        )?,
        None => Scenario::embedded_default()?,
    };
    if let Some(m) = src.altitude_model {
        sc.sim.altitude_model = m;
    }
    Ok(sc)
}

/// One line naming the scenario, its terrain, radars, threshold, altitude model and what the
/// hard constraint knows of the tracks.
pub fn scenario_line(sc: &Scenario) -> String {
    let tracks = match &sc.sim.intel {
        Some(d) => format!("reports every {} s, {}", d.interval_s, d.constraint.label()),
        None => format!("exact tracks, {}", sc.sim.tracks.label()),
    };
    format!(
        "scenario {} | terrain {} ({} x {} @ {:.1} m) | {} radars | eta = {:.1} | altitude model {:?} | {tracks}",
        sc.name,
        sc.terrain_source,
        sc.terrain.rows(),
        sc.terrain.cols(),
        sc.terrain.cell_size_m(),
        sc.radars.len(),
        sc.detection.eta(),
        sc.sim.altitude_model
    )
}

/// Creates `dir` and its parents.
fn create_dir(dir: &Path) -> Result<(), AppError> {
    std::fs::create_dir_all(dir).map_err(|source| AppError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Writes `text` to `path`.
fn write_text(path: &Path, text: &str) -> Result<(), AppError> {
    std::fs::write(path, text).map_err(|source| AppError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `value` as pretty JSON to `path`, creating its directory.
pub fn write_json_file<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), AppError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        create_dir(dir)?;
    }
    let text = serde_json::to_string_pretty(value).map_err(|source| AppError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_text(path, &text)
}

/// The routes of the scenario's radars in map metres (for figures).
fn routes(sc: &Scenario) -> Vec<Vec<(f64, f64)>> {
    sc.radars
        .iter()
        .map(|r| r.route.iter().map(|p| (p.x_m, p.y_m)).collect())
        .collect()
}
