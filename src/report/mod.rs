//! Outputs: summaries (JSON), trajectories, paths and experiment rows (CSV, read back exactly), figures (PNG), rosbag2 bags (MCAP).

pub mod bag;
mod csv_files;
mod figures;
mod summary;

pub use csv_files::{
    CsvError, FlownReferenceRow, ReferenceAdoption, ReferenceRow, TrajectoryRow, csv_string,
    flown_reference_rows, read_csv, read_reference_csv, reference_from_rows, reference_rows,
    trajectory_rows, write_csv,
};
pub use figures::{FigureError, YScale, plot_boxplots, plot_heatmap, plot_series, plot_terrain_3d};
pub use summary::{FailedTrial, SolveStats, SummaryJson, TrialSummary};
