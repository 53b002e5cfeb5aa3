//! Outputs: summaries (JSON), trajectories and paths (CSV), figures (PNG), rosbag2 bags (MCAP).

pub mod bag;
mod figures;
mod summary;

pub use figures::{FigureError, plot_boxplots, plot_heatmap, plot_series, plot_terrain_3d};
pub use summary::{
    FailedTrial, SolveStats, SummaryJson, TrialSummary, reference_csv, trajectory_csv,
};
