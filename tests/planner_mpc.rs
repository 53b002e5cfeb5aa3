//! Planner errors and budgets; MPC determinism across thread counts, fallback and stall modes.

use risk_guidance::geo::Georef;
use risk_guidance::kinematics::{AltitudeModel, UavLimits, UavState};
use risk_guidance::mpc::{Control, Mpc, MpcInput, MpcMode, MpcParams};
use risk_guidance::planner::{
    PlanError, PlanRequest, ReferencePath, RiskAstarParams, plan_risk_astar,
};
use risk_guidance::radar::{DetectionModel, RadarEquation, RadarSite, StaticForecast};
use risk_guidance::rcs::RcsModel;
use risk_guidance::sim::Scenario;
use risk_guidance::terrain::Terrain;

fn flat(rows: usize, cols: usize, z: f32) -> Terrain {
    Terrain::new(rows, cols, 30.0, vec![z; rows * cols], Georef::synthetic()).unwrap()
}

fn det() -> DetectionModel {
    DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0)
}

#[test]
fn planner_typed_errors() {
    let t = flat(50, 50, 100.0);
    let d = det();
    let fc = StaticForecast(vec![]);
    let lim = UavLimits::default();
    let start = UavState {
        r: 25.0,
        c: 2.0,
        psi_rad: 0.0,
        h_asl_m: 180.0,
    };
    let base = |start: UavState, goal: (f64, f64)| PlanRequest {
        terrain: &t,
        detection: &d,
        limits: lim,
        start,
        start_time_s: 0.0,
        goal,
        goal_agl_m: 80.0,
        forecast: &fc,
        cancel: &|| false,
        altitude_model: AltitudeModel::Clip,
    };
    let p = RiskAstarParams::default();
    assert!(matches!(
        plan_risk_astar(&base(UavState { r: -1.0, ..start }, (25.0, 45.0)), &p),
        Err(PlanError::StartOutsideMap { .. })
    ));
    assert!(matches!(
        plan_risk_astar(&base(start, (25.0, 60.0)), &p),
        Err(PlanError::GoalOutsideMap { .. })
    ));
    assert!(matches!(
        plan_risk_astar(
            &base(
                UavState {
                    h_asl_m: 110.0,
                    ..start
                },
                (25.0, 45.0)
            ),
            &p
        ),
        Err(PlanError::StartInTerrain { .. })
    ));
    let tight = RiskAstarParams {
        max_expansions: 1,
        downsample: 1,
        ..p
    };
    // Budgets are checked every 4096 expansions: a large open map exhausts a 1-expansion budget.
    let big = flat(400, 400, 100.0);
    let req = PlanRequest {
        terrain: &big,
        goal: (200.0, 395.0),
        start: UavState {
            r: 200.0,
            c: 2.0,
            psi_rad: 0.0,
            h_asl_m: 180.0,
        },
        ..base(start, (0.0, 0.0))
    };
    assert!(matches!(
        plan_risk_astar(&req, &tight),
        Err(PlanError::BudgetExhausted { .. })
    ));
    let cancelled = PlanRequest {
        cancel: &|| true,
        ..req
    };
    assert_eq!(
        plan_risk_astar(&cancelled, &RiskAstarParams { downsample: 1, ..p }).unwrap_err(),
        PlanError::Cancelled
    );
    // A radar in the open next to the goal: no valid path.
    let site = RadarSite::on_terrain(&t, 25.0, 47.0, 15.0);
    let fc2 = StaticForecast(vec![site]);
    let req = PlanRequest {
        forecast: &fc2,
        ..base(start, (25.0, 45.0))
    };
    assert!(matches!(
        plan_risk_astar(
            &req,
            &RiskAstarParams {
                start_escape_m: 0.0,
                ..p
            }
        ),
        Err(PlanError::NoValidPath { .. })
    ));
    // A plan succeeds on open ground without radars, with arc-length resampled points.
    let o = plan_risk_astar(&base(start, (25.0, 45.0)), &p).unwrap();
    assert!(
        o.path
            .points
            .windows(2)
            .all(|w| w[1].s_m - w[0].s_m <= p.resample_step_m + 1e-9)
    );
    // Straight 43 cells, plus at most the snap to the down-sampled cells at both ends.
    let l = o.path.length_m();
    assert!(
        (43.0 * 30.0 - 1e-6..=43.0 * 30.0 + 2.0 * 7.0 * 30.0 * std::f64::consts::SQRT_2)
            .contains(&l),
        "{l}"
    );
}

/// The radar-test budget is deterministic and exact: a plan that spent `n` radar tests
/// succeeds with the same path under a budget of `n + 1` and is refused under `n / 2`
/// (the wall clock plays no part: `deterministic()`).
#[test]
fn planner_radar_test_budget_is_deterministic() {
    // A radar behind a 1,900 m wall (rows 10-12) that masks the corridor along row 60.
    let z: Vec<f32> = (0..120 * 120)
        .map(|k| {
            if (10..=12).contains(&(k / 120)) {
                2000.0
            } else {
                100.0
            }
        })
        .collect();
    let t = Terrain::new(120, 120, 30.0, z, Georef::synthetic()).unwrap();
    let d = det();
    let fc = StaticForecast(vec![RadarSite::on_terrain(&t, 3.0, 60.0, 15.0)]);
    let req = PlanRequest {
        terrain: &t,
        detection: &d,
        limits: UavLimits::default(),
        start: UavState {
            r: 60.0,
            c: 2.0,
            psi_rad: 0.0,
            h_asl_m: 180.0,
        },
        start_time_s: 0.0,
        goal: (60.0, 117.0),
        goal_agl_m: 80.0,
        forecast: &fc,
        cancel: &|| false,
        altitude_model: AltitudeModel::Strict,
    };
    let p = RiskAstarParams::default().deterministic();
    assert!(p.max_time_s.is_infinite());
    let a = plan_risk_astar(&req, &p).unwrap();
    let b = plan_risk_astar(&req, &p).unwrap();
    assert!(a.radar_tests > 100, "{}", a.radar_tests);
    assert_eq!((a.radar_tests, a.expansions), (b.radar_tests, b.expansions));
    let enough = RiskAstarParams {
        max_radar_tests: a.radar_tests + 1,
        ..p
    };
    let c = plan_risk_astar(&req, &enough).unwrap();
    assert_eq!(c.path.points.len(), a.path.points.len());
    assert_eq!(c.radar_tests, a.radar_tests);
    let half = RiskAstarParams {
        max_radar_tests: a.radar_tests / 2,
        ..p
    };
    match plan_risk_astar(&req, &half) {
        Err(PlanError::BudgetExhausted { radar_tests, .. }) => {
            assert!(radar_tests >= a.radar_tests / 2 && radar_tests < a.radar_tests)
        }
        other => panic!("expected BudgetExhausted, got {other:?}"),
    }
}

fn default_case() -> (Scenario, ReferencePath) {
    let sc = Scenario::embedded_default().unwrap();
    let poly = [
        (sc.start.r, sc.start.c, sc.start.h_asl_m),
        (sc.goal.0, sc.goal.1, sc.start.h_asl_m),
    ];
    let path = ReferencePath::from_polyline(
        &poly,
        sc.terrain.cell_size_m(),
        100.0,
        0.0,
        sc.limits.speed_mps,
        |_, _, _, _| 0.0,
    );
    (sc, path)
}

#[test]
fn mpc_is_deterministic_across_thread_counts() {
    let (sc, path) = default_case();
    let truth = risk_guidance::sim::radar_truth(&sc, 1);
    let tracks = risk_guidance::sim::tracks_at(&sc, &truth, 0.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let fc = risk_guidance::radar::TrackForecast::new(&sc.terrain, &tracks);
            let mut mpc = Mpc::new(sc.mpc);
            let out = mpc.update(&MpcInput {
                terrain: &sc.terrain,
                detection: &sc.detection,
                limits: sc.limits,
                altitude_model: AltitudeModel::Clip,
                state: sc.start,
                time_s: 0.0,
                prev_control: Control::default(),
                reference: &path,
                forecast: &fc,
            });
            (
                out.control,
                out.status.feasible_count,
                out.status.best_cost.to_bits(),
                mpc.last_rollouts().to_vec(),
            )
        })
    };
    let (a, b, c) = (run(1), run(2), run(3));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.3, b.3);
    assert_eq!(a.0, c.0);
    assert_eq!(a.3, c.3);
}

#[test]
fn mpc_falls_back_flagged_when_nothing_is_feasible() {
    // Flat open ground, a radar 5 km ahead: every rollout is seen head-on inside 22 km.
    let t = flat(400, 400, 100.0);
    let d = det();
    let site = RadarSite::on_terrain(&t, 200.0, 370.0, 15.0);
    let fc = StaticForecast(vec![site]);
    let lim = UavLimits::default();
    let state = UavState {
        r: 200.0,
        c: 200.0,
        psi_rad: 0.0,
        h_asl_m: 180.0,
    };
    let poly = [(200.0, 200.0, 180.0), (200.0, 390.0, 180.0)];
    let path =
        ReferencePath::from_polyline(&poly, 30.0, 100.0, 0.0, lim.speed_mps, |_, _, _, _| 0.0);
    let mut mpc = Mpc::new(MpcParams {
        n1: 2,
        n2: 2,
        ..MpcParams::default()
    });
    let out = mpc.update(&MpcInput {
        terrain: &t,
        detection: &d,
        limits: lim,
        altitude_model: AltitudeModel::Clip,
        state,
        time_s: 0.0,
        prev_control: Control::default(),
        reference: &path,
        forecast: &fc,
    });
    assert!(!out.feasible);
    assert_eq!(out.status.mode, MpcMode::Fallback);
    assert_eq!(out.status.feasible_count, 0);
    assert!(
        out.status
            .reason
            .as_deref()
            .unwrap()
            .contains("no feasible rollout")
    );
    assert!(out.control.heading_rate_rad_s.is_finite() && out.predicted.len() == 4);
    // The returned rollout is the least detectable: no other has fewer violating checks, or as
    // few with a lower peak M/eta.
    let all = mpc.last_rollouts();
    let chosen = all
        .iter()
        .min_by(|x, y| {
            x.violations
                .cmp(&y.violations)
                .then(x.peak_ratio.total_cmp(&y.peak_ratio))
        })
        .unwrap();
    let controls = MpcParams::default()
        .grid
        .controls(lim.omega_max_rad_s, lim.vz_max_mps);
    assert_eq!(controls[chosen.first].0, out.control.heading_rate_rad_s);
    assert!(all.iter().all(|e| e.violations >= chosen.violations));
}

#[test]
fn mpc_enters_stall_mode_without_progress() {
    // Feed the same state repeatedly: no progress along the reference -> stall grid (4225).
    let t = flat(400, 400, 100.0);
    let d = det();
    let fc = StaticForecast(vec![]);
    let lim = UavLimits::default();
    let state = UavState {
        r: 200.0,
        c: 50.0,
        psi_rad: 0.0,
        h_asl_m: 180.0,
    };
    let poly = [(200.0, 50.0, 180.0), (200.0, 390.0, 180.0)];
    let path =
        ReferencePath::from_polyline(&poly, 30.0, 100.0, 0.0, lim.speed_mps, |_, _, _, _| 0.0);
    let mut mpc = Mpc::new(MpcParams {
        n1: 2,
        n2: 2,
        ..MpcParams::default()
    });
    let mut modes = Vec::new();
    for k in 0..6 {
        let out = mpc.update(&MpcInput {
            terrain: &t,
            detection: &d,
            limits: lim,
            altitude_model: AltitudeModel::Clip,
            state,
            time_s: 3.0 * k as f64,
            prev_control: Control::default(),
            reference: &path,
            forecast: &fc,
        });
        modes.push((out.status.mode, out.status.candidates));
    }
    assert_eq!(modes[0], (MpcMode::Normal, 2025));
    assert_eq!(*modes.last().unwrap(), (MpcMode::Stall, 4225));
}
