//! # risk_guidance
//!
//! Detection-risk-aware low-altitude guidance for a fixed-wing UAV flying through mountainous
//! terrain past moving ground radars (Drones 2026, 10(6), 469; restated in `docs/MODEL.md`).
//!
//! The library is pure, synchronous Rust: no ROS, no async. Data flows one way:
//!
//! ```text
//! DEM -> terrain -> radar/rcs (detection) -> planner (Risk-A*) -> reference path
//!     -> mpc (finite-control-set) -> command -> sim (plant -> independent evaluator)
//! ```
//!
//! Coordinates: the numerics work in the paper's continuous *grid* coordinates `(r, c)`
//! (row grows southwards, column eastwards, one unit = one DEM cell of `cell_size_m` metres) and
//! headings `psi` measured from the +column axis towards the +row axis (clockwise on a north-up
//! map). [`geo`] owns the conversions to the ENU `map` frame (metres, x east, y north).
#![deny(missing_docs)]

pub mod app;
pub mod autopilot;
pub mod certify;
pub mod config;
pub mod geo;
pub mod geodesy;
pub mod kinematics;
pub mod mpc;
pub mod planner;
pub mod radar;
pub mod rcs;
pub mod report;
pub mod ros;
pub mod sim;
pub mod terrain;
