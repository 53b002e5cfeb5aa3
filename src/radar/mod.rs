//! Radar detection (MODEL §3) and moving-radar patrols (MODEL §5).

pub mod certify;
mod detect;
mod equation;
mod forecast;
mod patrol;

pub use certify::{Certifier, ContinuousCheck, PathPiece, Uncertified};
pub use detect::{DetectionModel, FusedDetection, LosMemo, MemoMetric, RadarSite};
pub use equation::{RadarEquation, RadarEquationError};
pub use forecast::{Forecast, StaticForecast, TrackForecast};
pub use patrol::{PatrolMode, PatrolPath, PatrolRandomization, RadarTrack, RadarTrajectory};
