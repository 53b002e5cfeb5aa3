//! Radar detection (MODEL §3) and moving-radar patrols (MODEL §5).

mod detect;
mod equation;
mod forecast;
mod patrol;

pub use detect::{DetectionModel, FusedDetection, LosMemo, MemoMetric, RadarSite};
pub use equation::{RadarEquation, RadarEquationError};
pub use forecast::{
    COVER_SITES, Forecast, GuardedForecast, PointForecast, StaticForecast, TrackForecast,
    UncertainCover,
};
pub use patrol::{
    PatrolMode, PatrolPath, PatrolRandomization, RadarTrack, RadarTrajectory,
    TRACK_CONFIDENCE_SIGMAS, TrackUncertainty,
};
