//! The continuous certification sees a track's uncertainty through the forecast the planner
//! and the MPC use (`TrackForecast`), not only through a test forecast: a piece that is clear of
//! the exact track's range gate is refused when the radar may be close enough to see it.

use risk_guidance::certify::{Certifier, PathPiece};
use risk_guidance::geo::{Georef, MapPoint};
use risk_guidance::kinematics::{Integration, UavState};
use risk_guidance::radar::{
    DetectionModel, Forecast, RadarEquation, RadarTrack, TrackForecast, TrackUncertainty,
};
use risk_guidance::rcs::RcsModel;
use risk_guidance::terrain::Terrain;

const CELL_M: f64 = 30.0;
const GATE_M: f64 = 5000.0;

fn flat() -> Terrain {
    let n = 800;
    Terrain::new(n, n, CELL_M, vec![0.0; n * n], Georef::synthetic()).unwrap()
}

/// A static radar at the map centre whose range gate (5 km) binds: its calibration RCS is so
/// small that anything inside the gate with LOS is detected.
fn track(uncertainty: TrackUncertainty) -> RadarTrack {
    RadarTrack {
        t_obs_s: 0.0,
        position: MapPoint {
            x_m: 12_000.0,
            y_m: 12_000.0,
        },
        velocity_mps: (0.0, 0.0),
        antenna_agl_m: 15.0,
        route: None,
        r_max_m: Some(GATE_M),
        sigma_ref_m2: Some(1e-3),
        uncertainty,
    }
}

/// Certifies 50 m flown from 5.3 km south of the radar (flat terrain: LOS everywhere).
fn certify(tr: RadarTrack) -> Result<(), risk_guidance::certify::Uncertified> {
    let terrain = flat();
    let tracks = [tr];
    let fc = TrackForecast::new(&terrain, &tracks);
    let det = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
    let mut sites = Vec::new();
    fc.sites_at(0.0, &mut sites);
    let origin = UavState {
        r: sites[0].r + 5300.0 / CELL_M,
        c: sites[0].c,
        psi_rad: 0.0,
        h_asl_m: 100.0,
    };
    let speed = 50.0;
    let cert = Certifier {
        terrain: &terrain,
        det: &det,
        forecast: &fc,
        hard: det.eta(),
        speed_mps: speed,
        integration: Integration::Arc,
        heading_aware: false,
        min_interval_s: 0.25 / speed,
    };
    let piece = PathPiece {
        origin,
        omega_rad_s: 0.0,
        tau0_s: 0.0,
        tau1_s: 1.0,
        h0_asl_m: 100.0,
        h1_asl_m: 100.0,
        t_origin_s: 0.0,
    };
    let mut end = Vec::new();
    fc.sites_at(1.0, &mut end);
    cert.certify_piece(&piece, &sites, &end)
}

#[test]
fn an_exact_track_outside_its_gate_is_certified() {
    assert!(certify(track(TrackUncertainty::default())).is_ok());
}

#[test]
fn the_same_track_with_a_position_error_is_refused() {
    // 3σ = 600 m: the radar may be 4.7 km away, inside its 5 km gate, with LOS.
    let u = TrackUncertainty {
        position_sigma_m: 200.0,
        ..Default::default()
    };
    let tr = track(u);
    let terrain = flat();
    let tracks = [tr.clone()];
    let fc = TrackForecast::new(&terrain, &tracks);
    assert_eq!(fc.uncertainty_m(0, 3.0), tr.uncertainty_m(3.0));
    assert!(fc.uncertainty_m(0, 3.0) >= 600.0);
    let err = certify(tr).expect_err("a radar that may be inside its gate is not certified");
    assert_eq!(err.radar, 0);
}

#[test]
fn an_old_track_of_a_fast_radar_is_refused() {
    // No position error, but 40 s old and able to move at 10 m/s: it may be 400 m closer.
    let u = TrackUncertainty {
        max_speed_m_s: Some(10.0),
        ..Default::default()
    };
    let mut tr = track(u);
    tr.t_obs_s = -40.0;
    assert!(certify(tr).is_err());
}
