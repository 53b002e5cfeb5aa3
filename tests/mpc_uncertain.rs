//! The MPC's graded constraint for uncertain radars: when the seven-disc cover of a radar's
//! uncertainty leaves no rollout certified, the update is the one the radar's predicted
//! position alone gives (same command, same prediction), flagged; when the cover certifies a
//! rollout, nothing is flagged.

use risk_guidance::geo::MapPoint;
use risk_guidance::kinematics::{AltitudeModel, UavState};
use risk_guidance::mpc::{
    ContinuousCheck, Control, Mpc, MpcInput, MpcMode, MpcOutput, MpcParams, UncertainTail,
};
use risk_guidance::planner::ReferencePath;
use risk_guidance::radar::{DetectionModel, RadarTrack, TrackForecast, TrackUncertainty};
use risk_guidance::sim::Scenario;

mod common;

const ROWS: usize = 500;
const CELL_M: f64 = 100.0;

/// Flat ground; one static radar 6 km north of a straight eastbound reference, its 5 km range
/// gate binding (tiny calibration RCS: inside the gate with LOS means detected).
fn update(position_sigma_m: f64) -> MpcOutput {
    update_with(
        TrackUncertainty {
            position_sigma_m,
            ..Default::default()
        },
        MpcParams::default().uncertain_tail,
    )
}

/// [`update`] with any uncertainty of the track and `uncertain_tail`.
fn update_with(uncertainty: TrackUncertainty, tail: UncertainTail) -> MpcOutput {
    updates(uncertainty, tail, 1).pop().unwrap()
}

/// `n` updates `Δt` apart from the same state (an aircraft that makes no progress: the last
/// of five is in stall mode).
fn updates(uncertainty: TrackUncertainty, tail: UncertainTail, n: usize) -> Vec<MpcOutput> {
    let terrain = common::flat(ROWS, ROWS, CELL_M);
    let base = Scenario::embedded_default().unwrap();
    let detection: DetectionModel = base.detection;
    let params = MpcParams {
        continuous_check: ContinuousCheck::On,
        uncertain_tail: tail,
        ..base.mpc
    };
    let (r_radar, c_radar) = (340.0, 250.0);
    let track = RadarTrack {
        t_obs_s: 0.0,
        position: MapPoint {
            x_m: c_radar * CELL_M,
            y_m: (ROWS as f64 - 1.0 - r_radar) * CELL_M,
        },
        velocity_mps: (0.0, 0.0),
        antenna_agl_m: 15.0,
        route: None,
        r_max_m: Some(5000.0),
        sigma_ref_m2: Some(1e-3),
        uncertainty,
    };
    let tracks = [track];
    let fc = TrackForecast::new(&terrain, &tracks);
    let lim = base.limits;
    let path = ReferencePath::from_polyline(
        &[(400.0, 190.0, 100.0), (400.0, 490.0, 100.0)],
        CELL_M,
        100.0,
        0.0,
        lim.speed_mps,
        |_, _, _, _| f64::INFINITY,
    );
    let mut mpc = Mpc::new(params);
    let dt = params.dt_s;
    (0..n)
        .map(|k| {
            mpc.update(&MpcInput {
                terrain: &terrain,
                detection: &detection,
                limits: lim,
                altitude_model: AltitudeModel::Clip,
                state: UavState {
                    r: 400.0,
                    c: 200.0,
                    psi_rad: 0.0,
                    h_asl_m: 100.0,
                },
                time_s: k as f64 * dt,
                prev_control: Control::default(),
                reference: &path,
                forecast: &fc,
            })
        })
        .collect()
}

#[test]
fn nothing_certifiable_under_the_cover_flies_the_predicted_position_update() {
    // 3σ = 9 km: the radar may be anywhere within 9 km, the aircraft inside its gate whatever
    // it does; at its predicted position (6 km) the eastbound route is clear of the 5 km gate.
    let point = update(0.0);
    let graded = update(3000.0);
    assert!(point.feasible && !point.status.uncertainty_uncovered);
    assert!(
        graded.feasible,
        "the predicted-position rollout is flown, not a fallback"
    );
    assert!(graded.status.uncertainty_uncovered);
    assert!(
        graded
            .status
            .reason
            .as_deref()
            .is_some_and(|r| r.starts_with("no rollout certified for every position")),
        "reason: {:?}",
        graded.status.reason
    );
    assert_eq!(graded.control, point.control);
    assert_eq!(graded.predicted, point.predicted);
}

#[test]
fn a_certifiable_cover_is_not_flagged() {
    // 3σ = 30 m: the 6 km offset leaves room under the gate.
    let out = update(10.0);
    assert!(out.feasible);
    assert!(!out.status.uncertainty_uncovered);
    assert!(
        out.status.reason.is_none()
            || !out
                .status
                .reason
                .as_deref()
                .unwrap()
                .starts_with("no rollout certified")
    );
}

#[test]
fn beyond_the_uncertain_horizon_the_tail_sees_the_cover_or_the_predicted_position() {
    // A maximum speed of 55 m/s grows the radius from 195 m at 3 s (the cover certifies the
    // interval flown: 5.8 km from the gate's edge) to 2 km at 36 s, where the cover's ring
    // sites stand 1.7 km closer, inside 5 km of the route.
    let grown = |tail| {
        update_with(
            TrackUncertainty {
                position_sigma_m: 10.0,
                max_speed_m_s: Some(55.0),
                ..Default::default()
            },
            tail,
        )
    };
    let point = update(0.0);
    assert!(point.feasible);
    // `predicted`: the tail is checked and certified on the predicted position, so the update
    // is the exact track's.
    let predicted = grown(UncertainTail::Predicted);
    assert!(predicted.feasible && !predicted.status.uncertainty_uncovered);
    assert_eq!(predicted.control, point.control);
    assert_eq!(predicted.predicted, point.predicted);
    assert_eq!(predicted.status.min_margin, point.status.min_margin);
    // `cover` (and `predicted_in_stall` outside stall mode, the first update): the tail keeps
    // clear of the ring sites, so the straight route is given up before the gate.
    for tail in [UncertainTail::Cover, UncertainTail::PredictedInStall] {
        let cover = grown(tail);
        assert!(
            cover.feasible && !cover.status.uncertainty_uncovered,
            "{tail:?}"
        );
        assert_eq!(cover.predicted[..6], point.predicted[..6], "{tail:?}");
        assert_ne!(cover.predicted, point.predicted, "{tail:?}");
    }
}

#[test]
fn in_stall_mode_the_tail_sees_the_predicted_position() {
    // Five updates from the same state: the fifth is in stall mode, where
    // `predicted_in_stall` checks the tail as `predicted` does, no longer as `cover`.
    let u = TrackUncertainty {
        position_sigma_m: 10.0,
        max_speed_m_s: Some(55.0),
        ..Default::default()
    };
    let run = |tail| updates(u, tail, 5).pop().unwrap();
    let (stall, predicted, cover) = (
        run(UncertainTail::PredictedInStall),
        run(UncertainTail::Predicted),
        run(UncertainTail::Cover),
    );
    for o in [&stall, &predicted, &cover] {
        assert_eq!(o.status.mode, MpcMode::Stall);
        assert!(o.feasible && !o.status.uncertainty_uncovered);
    }
    assert_eq!(stall.predicted, predicted.predicted);
    assert_eq!(stall.control, predicted.control);
    assert_ne!(stall.predicted, cover.predicted);
}
