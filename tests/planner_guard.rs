//! The planner's uncertainty guard (`planner.uncertainty_guard_s`): with a radar whose track
//! has a maximum speed, the reference keeps clear of every position of the radar's cover grown
//! over the guard, not only of the predicted position; exact tracks plan as before.
//!
//! Flat terrain (LOS everywhere) and a static radar whose 5 km range gate binds (its
//! calibration RCS is so small that anything inside the gate is detected). Start and goal lie
//! on a line 5.3 km from the radar: clear of the exact radar, but not of a radar that may have
//! moved 720 m (36 s at 20 m/s) towards it — the guard's radius at ETAs 36 s or more after the
//! start, as the closest approach (about 60 s of flight from the start) is.

use risk_guidance::geo::{Georef, MapPoint};
use risk_guidance::kinematics::{AltitudeModel, UavLimits, UavState};
use risk_guidance::planner::{PlanRequest, ReferencePath, RiskAstarParams, plan_risk_astar};
use risk_guidance::radar::{
    DetectionModel, Forecast, RadarEquation, RadarTrack, TrackForecast, TrackUncertainty,
};
use risk_guidance::rcs::RcsModel;
use risk_guidance::terrain::Terrain;

const CELL_M: f64 = 30.0;
const ROWS: usize = 500;
const COLS: usize = 700;
const GATE_M: f64 = 5000.0;
const MAX_SPEED_M_S: f64 = 20.0;
const OFFSET_M: f64 = 5300.0;

fn flat() -> Terrain {
    Terrain::new(
        ROWS,
        COLS,
        CELL_M,
        vec![0.0; ROWS * COLS],
        Georef::synthetic(),
    )
    .unwrap()
}

fn track(max_speed_m_s: Option<f64>) -> RadarTrack {
    RadarTrack {
        t_obs_s: 0.0,
        position: MapPoint {
            x_m: 10_500.0,
            y_m: 10_000.0,
        },
        velocity_mps: (0.0, 0.0),
        antenna_agl_m: 15.0,
        route: None,
        r_max_m: Some(GATE_M),
        sigma_ref_m2: Some(1e-3),
        uncertainty: TrackUncertainty {
            max_speed_m_s,
            ..Default::default()
        },
    }
}

/// The smallest distance [m] from the reference, sampled every ≤ 1 m, to any of `points`.
fn closest_m(path: &ReferencePath, points: &[(f64, f64)]) -> f64 {
    let mut best = f64::INFINITY;
    for w in path.points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let n = (((b.r - a.r).hypot(b.c - a.c) * CELL_M).ceil() as usize).max(1);
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let (r, c) = (a.r + f * (b.r - a.r), a.c + f * (b.c - a.c));
            for &(pr, pc) in points {
                best = best.min((r - pr).hypot(c - pc) * CELL_M);
            }
        }
    }
    best
}

/// Plans from west to east 5.3 km from the radar with `guard_s`.
fn plan(tr: RadarTrack, guard_s: f64) -> (risk_guidance::planner::PlanOutcome, (f64, f64)) {
    let terrain = flat();
    let tracks = [tr];
    let fc = TrackForecast::new(&terrain, &tracks);
    let mut sites = Vec::new();
    fc.sites_at(0.0, &mut sites);
    let radar = (sites[0].r, sites[0].c);
    let row = radar.0 + OFFSET_M / CELL_M;
    let det = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
    let req = PlanRequest {
        terrain: &terrain,
        detection: &det,
        limits: UavLimits::default(),
        start: UavState {
            r: row,
            c: 20.0,
            psi_rad: 0.0,
            h_asl_m: 80.0,
        },
        start_time_s: 0.0,
        goal: (row, COLS as f64 - 20.0),
        goal_agl_m: 80.0,
        forecast: &fc,
        cancel: &|| false,
        altitude_model: AltitudeModel::Strict,
    };
    let p = RiskAstarParams {
        uncertainty_guard_s: guard_s,
        ..RiskAstarParams::default()
    };
    (plan_risk_astar(&req, &p).expect("a plan"), radar)
}

/// The centre and the six ring positions (at `√3/2 ρ`, 60° apart) of the seven-disc cover of a
/// disc of radius `rho_m` around `(r, c)` [cells].
fn cover_positions((r, c): (f64, f64), rho_m: f64) -> Vec<(f64, f64)> {
    let ring = rho_m / CELL_M * 3f64.sqrt() / 2.0;
    let mut v = vec![(r, c)];
    for k in 1..=6 {
        let a = std::f64::consts::FRAC_PI_3 * k as f64;
        v.push((r + ring * a.sin(), c + ring * a.cos()));
    }
    v
}

#[test]
fn the_guarded_reference_keeps_clear_of_every_position_the_radar_may_reach() {
    let rho_m = MAX_SPEED_M_S * 36.0;
    let (free, radar) = plan(track(Some(MAX_SPEED_M_S)), 0.0);
    let (guarded, _) = plan(track(Some(MAX_SPEED_M_S)), 36.0);
    assert_eq!(free.guard_s, 0.0);
    assert_eq!(guarded.guard_s, 36.0);
    let cover = cover_positions(radar, rho_m);
    let free_m = closest_m(&free.path, &cover);
    let guarded_m = closest_m(&guarded.path, &cover);
    // Without the guard the route passes inside the gate of a cover position; with it, the
    // whole reference stays outside the gate of all seven.
    assert!(
        free_m < GATE_M,
        "unguarded route {free_m:.0} m from the cover"
    );
    assert!(
        guarded_m > GATE_M,
        "guarded route {guarded_m:.0} m from the cover"
    );
    assert!(closest_m(&guarded.path, &[radar]) > GATE_M + 0.7 * rho_m);
}

#[test]
fn an_exact_track_plans_the_same_with_and_without_the_guard() {
    let (a, _) = plan(track(None), 0.0);
    let (b, _) = plan(track(None), 36.0);
    assert_eq!(b.guard_s, 0.0);
    assert_eq!(a.path.points.len(), b.path.points.len());
    for (p, q) in a.path.points.iter().zip(&b.path.points) {
        assert_eq!((p.r, p.c, p.h_asl_m), (q.r, q.c, q.h_asl_m));
    }
}
