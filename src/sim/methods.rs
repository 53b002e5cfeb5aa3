//! The compared methods (MODEL §8): reference generators and executors.

use serde::{Deserialize, Serialize};

use super::dstar::{DStarReplanner, baseline_grid};
use super::{Scenario, plan_from};
use crate::kinematics::{UavState, wrap_angle};
use crate::mpc::Control;
use crate::planner::baselines::{RrtStarParams, rrt_star, theta_star};
use crate::planner::{LayeredGrid, NodeId, PlanError, ReferencePath};
use crate::radar::{Forecast, RadarTrack, TrackForecast};
use crate::terrain::GridPoint3;

/// A reference generator + executor pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Risk-A* reference flown by the radar-aware MPC (the paper's method).
    RiskAstarMpc,
    /// Theta* (geometry only) flown by the MPC.
    ThetaStarMpc,
    /// D* Lite (geometry only) flown by the MPC.
    DStarLiteMpc,
    /// RRT* (geometry only, seeded by the trial) flown by the MPC.
    RrtStarMpc,
    /// The straight line start → goal at `h_ref` AGL flown by the MPC.
    MpcAlone,
    /// Risk-A* reference flown by a pure-pursuit follower (no radar-aware MPC).
    RiskAstarAlone,
}

impl Method {
    /// Every method, in the paper's order.
    pub const ALL: [Method; 6] = [
        Method::RiskAstarMpc,
        Method::ThetaStarMpc,
        Method::DStarLiteMpc,
        Method::RrtStarMpc,
        Method::MpcAlone,
        Method::RiskAstarAlone,
    ];
    /// Display name in the paper's style.
    pub fn label(&self) -> &'static str {
        match self {
            Method::RiskAstarMpc => "Risk-A*-MPC",
            Method::ThetaStarMpc => "Theta*-MPC",
            Method::DStarLiteMpc => "D* Lite-MPC",
            Method::RrtStarMpc => "RRT*-MPC",
            Method::MpcAlone => "MPC alone",
            Method::RiskAstarAlone => "Risk-A* alone",
        }
    }
    /// The command-line / YAML spelling (`risk-astar-mpc`, …), as serde writes it.
    pub fn cli_name(&self) -> &'static str {
        match self {
            Method::RiskAstarMpc => "risk-astar-mpc",
            Method::ThetaStarMpc => "theta-star-mpc",
            Method::DStarLiteMpc => "d-star-lite-mpc",
            Method::RrtStarMpc => "rrt-star-mpc",
            Method::MpcAlone => "mpc-alone",
            Method::RiskAstarAlone => "risk-astar-alone",
        }
    }
    /// True when the executor is the MPC.
    pub fn uses_mpc(&self) -> bool {
        !matches!(self, Method::RiskAstarAlone)
    }
    /// True when the reference is radar-aware with time (Risk-A*: replanned when a radar
    /// leaves its predicted track or the aircraft falls behind the schedule). D* Lite replans
    /// on its own rule (its zones moved, [`super::dstar::DStarReplanner::deviation_m`]).
    pub fn radar_aware_reference(&self) -> bool {
        matches!(self, Method::RiskAstarMpc | Method::RiskAstarAlone)
    }
}

/// Why a reference could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// Risk-A* failed (the planner's error is the source, shown after it in a chain).
    #[error("Risk-A*")]
    RiskAstar(#[from] PlanError),
    /// A geometry-only generator found no path.
    #[error("{0}: no path")]
    NoPath(&'static str),
}

/// A polyline resampled into a reference (`t0` [s] the time at its start), each point's
/// margin against the radars where `tracks` predict them at its ETA.
pub(super) fn to_reference(
    sc: &Scenario,
    tracks: &[RadarTrack],
    poly: Vec<(f64, f64, f64)>,
    t0: f64,
) -> ReferencePath {
    let fc = TrackForecast::new(&sc.terrain, tracks);
    let mut buf = Vec::new();
    ReferencePath::from_polyline(
        &poly,
        sc.terrain.cell_size_m(),
        100.0,
        t0,
        sc.limits.speed_mps,
        |r, c, h, t| {
            fc.sites_at(t, &mut buf);
            sc.detection.eta()
                - sc.detection
                    .fused(&sc.terrain, GridPoint3 { r, c, h_asl_m: h }, None, &buf)
                    .metric
        },
    )
}

/// `poly` between the aircraft at `state` and the goal at its altitude (duplicates dropped).
pub(super) fn wrap_polyline(
    sc: &Scenario,
    state: UavState,
    mut poly: Vec<(f64, f64, f64)>,
) -> Vec<(f64, f64, f64)> {
    let goal_h = sc.terrain.elevation(sc.goal.0, sc.goal.1) + sc.goal_agl_m;
    poly.insert(0, (state.r, state.c, state.h_asl_m));
    poly.push((sc.goal.0, sc.goal.1, goal_h));
    poly.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
    poly
}

/// The node of `grid` at the planning cell nearest `(r, c)` and its valid layer nearest
/// `h_asl_m`.
pub(super) fn grid_node_at(grid: &LayeredGrid, r: f64, c: f64, h_asl_m: f64) -> NodeId {
    let (i, j) = grid.cell_of(r, c);
    let (lo, hi) = grid.layer_range(i, j);
    let l = (((h_asl_m - grid.h0_m) / grid.layer_spacing_m).round() as i32).clamp(lo, hi);
    grid.node(i, j, l).expect("clamped layer is valid")
}

/// The reference of `method` from `state` at `t0` [s]; `seed` seeds RRT*. D* Lite plans once
/// here (the runner keeps one [`DStarReplanner`](super::dstar::DStarReplanner) per trial).
pub fn reference_for(
    method: Method,
    sc: &Scenario,
    tracks: &[RadarTrack],
    state: UavState,
    t0: f64,
    seed: u64,
) -> Result<(ReferencePath, usize, f64), ReferenceError> {
    let started = std::time::Instant::now();
    let goal_h = sc.terrain.elevation(sc.goal.0, sc.goal.1) + sc.goal_agl_m;
    let wrap = |poly| wrap_polyline(sc, state, poly);
    let (path, effort) = match method {
        Method::RiskAstarMpc | Method::RiskAstarAlone => {
            let o = plan_from(sc, tracks, state, t0)?;
            (o.path, o.expansions)
        }
        Method::ThetaStarMpc => {
            let grid = baseline_grid(sc);
            let start = grid_node_at(&grid, state.r, state.c, state.h_asl_m);
            let g = theta_star(&grid, start, grid.cell_of(sc.goal.0, sc.goal.1))
                .ok_or(ReferenceError::NoPath("Theta*"))?;
            (to_reference(sc, tracks, wrap(g.points), t0), g.effort)
        }
        Method::DStarLiteMpc => {
            let grid = baseline_grid(sc);
            let (path, stats) =
                DStarReplanner::new(&grid, sc, state).plan(sc, tracks, state, t0)?;
            (path, stats.expansions)
        }
        Method::RrtStarMpc => {
            let rp = RrtStarParams {
                seed,
                goal_radius_m: sc.goal_radius_m,
                ..RrtStarParams::default()
            };
            let g = rrt_star(
                &sc.terrain,
                &sc.limits,
                (state.r, state.c, state.h_asl_m),
                (sc.goal.0, sc.goal.1, goal_h),
                &rp,
            )
            .ok_or(ReferenceError::NoPath("RRT*"))?;
            (to_reference(sc, tracks, wrap(g.points), t0), g.effort)
        }
        Method::MpcAlone => {
            let n = 200;
            let poly = (0..=n)
                .map(|k| {
                    let f = k as f64 / n as f64;
                    let (r, c) = (
                        state.r + f * (sc.goal.0 - state.r),
                        state.c + f * (sc.goal.1 - state.c),
                    );
                    (r, c, sc.terrain.elevation(r, c) + sc.mpc.h_ref_agl_m)
                })
                .collect();
            (to_reference(sc, tracks, poly, t0), 0)
        }
    };
    Ok((path, effort, started.elapsed().as_secs_f64()))
}

/// Pure pursuit within the turn and climb limits: the executor of "Risk-A* alone".
/// Aims at the reference point `lookahead_m` ahead of the closest one; climbs towards the
/// reference altitude there, reached in `lookahead / v` seconds.
pub fn pure_pursuit(
    sc: &Scenario,
    reference: &ReferencePath,
    state: &UavState,
    last_s: &mut f64,
    lookahead_m: f64,
) -> Control {
    let s0 = reference.closest_s(state.r, state.c, *last_s - 1000.0, *last_s + 2000.0);
    *last_s = s0;
    let (r, c, h) = reference.at(s0 + lookahead_m);
    let bearing = (r - state.r).atan2(c - state.c);
    let alpha = wrap_angle(bearing - state.psi_rad);
    let v = sc.limits.speed_mps;
    // Curvature 2 sin(α) / L; ω = v κ.
    let omega = (v * 2.0 * alpha.sin() / lookahead_m)
        .clamp(-sc.limits.omega_max_rad_s, sc.limits.omega_max_rad_s);
    let vz =
        ((h - state.h_asl_m) * v / lookahead_m).clamp(-sc.limits.vz_max_mps, sc.limits.vz_max_mps);
    Control {
        heading_rate_rad_s: omega,
        climb_rate_m_s: vz,
    }
}

#[cfg(test)]
mod tests {
    use super::Method;

    #[test]
    fn cli_names_are_the_serde_names() {
        for m in Method::ALL {
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.cli_name()));
        }
    }
}
