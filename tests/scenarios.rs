//! Integration: the shipped scenarios fly with success and zero exposure over several trials
//! (scored by the independent evaluator), their direct routes are detected, and an impossible
//! scenario reports failure honestly. Under the strict model (the default) every flown trial
//! keeps `h_min` and never touches the terrain; Big Tujunga's strict success rate is reported
//! in docs/RESULTS.md (not every realization has a flyable detection-free route there), and its
//! paper reproduction (clip) is checked for success here.

mod common;

use std::path::PathBuf;

use risk_guidance::kinematics::AltitudeModel;
use risk_guidance::sim::intel::IntelConstraint;
use risk_guidance::sim::{Scenario, SimError, run_trial, straight_line_metrics};

fn scenario_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("config/scenarios")
        .join(name)
}

/// Under the strict model: nothing below `h_min`, no terrain contact, no crash.
fn assert_terrain_safe(sc: &Scenario, seed: u64, r: &risk_guidance::sim::TrialResult) {
    let m = &r.metrics;
    assert_eq!(
        m.below_min_samples, 0,
        "{} seed {seed}: {} samples below h_min (lowest AGL {:.1} m)",
        sc.name, m.below_min_samples, m.min_agl_m
    );
    assert!(
        !m.terrain_contact && !r.crashed,
        "{} seed {seed}: terrain contact",
        sc.name
    );
}

/// Reached the goal, never seen at 10 Hz nor in the dense pass.
fn assert_unseen_at_the_goal(r: &risk_guidance::sim::TrialResult) {
    let m = &r.metrics;
    assert_eq!(
        (m.exposure_time_s, m.dense_exposure_time_s),
        (0.0, 0.0),
        "{m:?}"
    );
    assert!(m.success && m.reached_goal, "{m:?}");
}

fn fly_trials(sc: &Scenario, seeds: &[u64]) {
    for &seed in seeds {
        let r =
            run_trial(sc, seed, &|_| {}).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", sc.name));
        if sc.sim.altitude_model == AltitudeModel::Strict {
            assert_terrain_safe(sc, seed, &r);
        }
        let m = &r.metrics;
        assert!(m.reached_goal, "{} seed {seed}: goal not reached", sc.name);
        assert_eq!(m.exposure_time_s, 0.0, "{} seed {seed}: exposed", sc.name);
        assert!(
            m.peak_metric_ratio < 1.0,
            "{} seed {seed}: peak M/eta {}",
            sc.name,
            m.peak_metric_ratio
        );
        assert!(m.success);
        // The executed path is at least the straight-line distance and flown at v_xy.
        let expect_l = m.total_time_s * sc.limits.speed_mps;
        assert!((m.path_length_m - expect_l).abs() < 0.01 * expect_l + 50.0);
        assert!(
            r.samples
                .windows(2)
                .all(|w| w[1].t_s - w[0].t_s <= 0.1 + 1e-9),
            "plant sampled at >= 10 Hz"
        );
    }
}

const SEEDS: [u64; 3] = [1, 2, 3];

#[test]
fn default_scenario_succeeds_unexposed() {
    let sc = Scenario::embedded_default().unwrap();
    assert!(
        straight_line_metrics(&sc, 1, 80.0).exposure_time_s > 0.0,
        "the direct route must be detected"
    );
    fly_trials(&sc, &SEEDS);
}

#[test]
fn bigtujunga_scenario_succeeds_unexposed_in_the_paper_reproduction() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    assert!(straight_line_metrics(&sc, 1, 80.0).exposure_time_s > 0.0);
    sc.sim.altitude_model = AltitudeModel::Clip;
    fly_trials(&sc, &SEEDS);
}

#[test]
fn bigtujunga_strict_flights_keep_the_floor() {
    let Some(dir) = common::dem_dir() else { return };
    let sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    assert_eq!(sc.sim.altitude_model, AltitudeModel::Strict);
    for seed in SEEDS {
        match run_trial(&sc, seed, &|_| {}) {
            Ok(r) => assert_terrain_safe(&sc, seed, &r),
            Err(e) => eprintln!("{} seed {seed}: no flyable plan ({e})", sc.name),
        }
    }
}

/// Soak seed 1015 on Big Tujunga (session 16), with point tracks (`sim.tracks: point`, the
/// default until session 22): from t = 108 s the MPC finds no feasible
/// rollout (a radar moves across the reference) and the schedule-lag replan comes only at
/// 165 s; the aircraft is seen at 123.5 s. Replanning at every infeasible update
/// (`sim.replan_on_fallback_s` = 3 s) avoids it. Not every such trial: seed 1226 is still
/// seen for 1.9 s with it, 9.2 s without, and seeds 13, 26 and 49 of the 50-trial suite are
/// seen only with it — why it is off by default (`docs/RESULTS.md`, sessions 17 and 19).
#[test]
fn bigtujunga_a_replan_at_the_first_infeasible_update_escapes_detection() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    sc.sim.tracks = IntelConstraint::Point;
    assert_eq!(
        sc.sim.replan_on_fallback_s, 0.0,
        "off by default (session 19)"
    );
    sc.sim.replan_on_fallback_s = 3.0;
    let with = run_trial(&sc, 1015, &|_| {}).unwrap();
    sc.sim.replan_on_fallback_s = 0.0;
    let without = run_trial(&sc, 1015, &|_| {}).unwrap();
    let (w, wo) = (&with.metrics, &without.metrics);
    assert!(wo.dense_exposure_time_s > 0.0, "{wo:?}");
    assert!(without.infeasible_updates > 0);
    assert_eq!(
        (w.exposure_time_s, w.dense_exposure_time_s),
        (0.0, 0.0),
        "{w:?}"
    );
    assert!(w.reached_goal, "{w:?}");
    assert!(with.replans > without.replans);
    assert_terrain_safe(&sc, 1015, &with);
}

/// Big Tujunga seed 2 (sessions 12–19): with point tracks the route forecast misses a patrol
/// turn, no rollout is feasible for eight updates and the aircraft is seen. With the radars'
/// maximum speed known (`sim.tracks: aware`, the default) the MPC's checks see every position
/// a radar may reach from its observation and the trial reaches the goal unseen, in the 10 Hz
/// and the dense pass, without an update that fell back.
#[test]
fn bigtujunga_aware_tracks_escape_the_point_track_detection() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    assert_eq!(sc.sim.tracks, IntelConstraint::Aware, "the default");
    let aware = run_trial(&sc, 2, &|_| {}).unwrap();
    sc.sim.tracks = IntelConstraint::Point;
    let point = run_trial(&sc, 2, &|_| {}).unwrap();
    let (a, p) = (&aware.metrics, &point.metrics);
    assert!(p.dense_exposure_time_s > 0.0, "point tracks: {p:?}");
    assert!(point.infeasible_updates > 0);
    assert_eq!(
        (a.exposure_time_s, a.dense_exposure_time_s),
        (0.0, 0.0),
        "aware tracks: {a:?}"
    );
    assert!(a.success && a.reached_goal, "{a:?}");
    assert_eq!(aware.infeasible_updates, 0);
    assert_terrain_safe(&sc, 2, &aware);
}

/// Soak seed 1106 on Big Tujunga with the fallback replan (`sim.replan_on_fallback_s` = 3 s):
/// the update solved again on the new reference used to lose the replay candidate (the
/// previous plan, floor proven), found no rollout keeping `h_min` and climbed out too late
/// (13 samples below `h_min`, lowest AGL 22.8 m). With the plan memory put back the floor holds.
#[test]
fn bigtujunga_a_fallback_replan_keeps_the_floor() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    sc.sim.replan_on_fallback_s = 3.0;
    // Only the fallback replan (the uncertified-cover replan avoids these fallbacks).
    sc.sim.replan_on_uncovered_s = 0.0;
    let r = run_trial(&sc, 1106, &|_| {}).unwrap();
    assert!(r.replans > 1 && r.infeasible_updates > 0, "{:?}", r.metrics);
    assert_terrain_safe(&sc, 1106, &r);
}

/// Soak seeds 1106 and 1198 on Big Tujunga with aware tracks (session 22): the MPC's feasible
/// rollouts narrow for a minute (1106: 95 of 2500 at 126 s, 5 at 135 s, none certified for
/// every position the radars may reach from 141 s), then none is left, and the aircraft is
/// seen (14.5 s and 0.9 s). Replanning when the cover is first lost
/// (`sim.replan_on_uncovered_s`, 6 s, the default) takes both to the goal unseen. Not in a
/// fallback: seed 38, whose first uncovered update is already one, was seen 0.3 s when every
/// such update replanned too.
#[test]
fn bigtujunga_a_replan_when_the_cover_is_lost_escapes_detection() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::load(&scenario_file("bigtujunga.yaml"), Some(&dir), None).unwrap();
    assert_eq!(sc.sim.replan_on_uncovered_s, 6.0, "the default");
    let r = run_trial(&sc, 38, &|_| {}).unwrap();
    assert_eq!(
        r.metrics.dense_exposure_time_s, 0.0,
        "seed 38: {:?}",
        r.metrics
    );
    assert!(r.metrics.success, "seed 38: {:?}", r.metrics);
    for seed in [1106, 1198] {
        sc.sim.replan_on_uncovered_s = 6.0;
        let with = run_trial(&sc, seed, &|_| {}).unwrap();
        sc.sim.replan_on_uncovered_s = 0.0;
        let without = run_trial(&sc, seed, &|_| {}).unwrap();
        let (w, wo) = (&with.metrics, &without.metrics);
        assert!(
            wo.dense_exposure_time_s > 0.0,
            "seed {seed} without: {wo:?}"
        );
        assert_eq!(
            (w.exposure_time_s, w.dense_exposure_time_s),
            (0.0, 0.0),
            "seed {seed} with: {w:?}"
        );
        assert!(w.success && w.reached_goal, "seed {seed}: {w:?}");
        assert_terrain_safe(&sc, seed, &with);
    }
}

/// The RMNP check scenario (`docs/RESULTS.md`): the DEM no scenario was designed on.
const RMNP_YAML: &str = "name: rmnp-unseen
terrain:
  dem: rmnp-dem.tif
mission:
  start: { x_m: 2000.0, y_m: 20000.0, agl_m: 80.0 }
  goal: { x_m: 32000.0, y_m: 22000.0, agl_m: 80.0 }
radars:
  - id: north
    route: [[8000.0, 38000.0], [16000.0, 39000.0], [26000.0, 38000.0]]
  - id: south
    route: [[10000.0, 4000.0], [18000.0, 3000.0], [28000.0, 4500.0]]
  - id: centre-east
    route: [[24000.0, 30000.0], [28000.0, 32000.0], [31000.0, 30500.0]]
";

/// On the RMNP DEM (terrain no scenario was designed on; `docs/RESULTS.md` session 23) a
/// cover-lost replan of seed 4 returned a 100.6 km detour for what was left of a 28 km route,
/// on which no rollout stayed feasible: seen 5.8 s. A replan is adopted only when it is at most
/// `sim.replan_max_detour` (2) times as long as what is left of the current reference or the
/// update on it restores a lost cover; seed 4 then reaches the goal unseen, with at least one
/// replan discarded.
#[test]
fn rmnp_a_long_uncovered_detour_is_not_adopted() {
    let Some(dir) = common::dem_dir() else { return };
    let sc = Scenario::from_yaml(RMNP_YAML, "rmnp", Some(&dir), None).unwrap();
    assert_eq!(sc.sim.replan_max_detour, 2.0, "the default");
    let r = run_trial(&sc, 4, &|_| {}).unwrap();
    assert_unseen_at_the_goal(&r);
    assert!(
        r.replans_discarded >= 1,
        "{} discarded",
        r.replans_discarded
    );
    assert_terrain_safe(&sc, 4, &r);
}

/// RMNP seed 2 (session 26): the reference passes a few kilometres from a radar, certified on
/// its predicted positions, while every rollout's tail was checked against the seven-disc cover
/// of the radius grown 30 s ahead — so every rollout following the reference was refused at
/// its last steps and the aircraft circled in a pocket until the time limit (843 s, unseen;
/// 187 of 281 updates in stall mode; the default `mpc.uncertain_tail: cover` still does).
/// With `predicted_in_stall` the tail of a stalled update is checked on the predicted
/// positions (the interval flown stays certified for every position): the aircraft reaches
/// the goal unseen.
#[test]
fn rmnp_a_stalled_update_checks_its_tail_on_the_predicted_positions() {
    let Some(dir) = common::dem_dir() else { return };
    let mut sc = Scenario::from_yaml(RMNP_YAML, "rmnp", Some(&dir), None).unwrap();
    assert_eq!(
        sc.mpc.uncertain_tail,
        risk_guidance::mpc::UncertainTail::Cover,
        "the default"
    );
    sc.mpc.uncertain_tail = risk_guidance::mpc::UncertainTail::PredictedInStall;
    let r = run_trial(&sc, 2, &|_| {}).unwrap();
    assert_unseen_at_the_goal(&r);
    assert_terrain_safe(&sc, 2, &r);
}

#[test]
fn baja_scenario_succeeds_unexposed() {
    let Some(dir) = common::dem_dir() else { return };
    let sc = Scenario::load(&scenario_file("baja.yaml"), Some(&dir), None).unwrap();
    assert!(straight_line_metrics(&sc, 1, 80.0).exposure_time_s > 0.0);
    fly_trials(&sc, &SEEDS);
}

#[test]
fn impossible_scenario_reports_failure() {
    // A radar parked on the goal: the goal is visible from everywhere near it.
    let yaml = risk_guidance::sim::DEFAULT_SCENARIO_YAML.replace(
        "route: [[30000.0, 33000.0], [38000.0, 34500.0], [45000.0, 33500.0]]",
        "route: [[46000.0, 16823.0], [46100.0, 16823.0]]",
    );
    assert_ne!(yaml, risk_guidance::sim::DEFAULT_SCENARIO_YAML);
    let sc = Scenario::from_yaml(&yaml, "impossible", None, None).unwrap();
    match run_trial(&sc, 1, &|_| {}) {
        Err(SimError::Plan(e)) => {
            let why = std::error::Error::source(&e)
                .map(|s| s.to_string())
                .unwrap_or_default();
            assert!(why.contains("no valid path"), "{e}: {why}");
        }
        Ok(r) => assert!(
            !r.metrics.success && r.metrics.exposure_time_s > 0.0,
            "claimed success next to a radar"
        ),
    }
}

#[test]
fn a_start_in_view_of_a_radar_is_reported_as_detected_at_the_start() {
    use risk_guidance::sim::straight_line_metrics;
    // The default scenario's straight line: the start is hidden (the line may be seen later).
    let sc = Scenario::embedded_default().unwrap();
    let m = straight_line_metrics(&sc, 1, 80.0);
    assert!(!m.exposed_at_start, "the default start is masked");
    // A radar parked 3 km from the start: detected at the first sample, before any command.
    let yaml = risk_guidance::sim::DEFAULT_SCENARIO_YAML.replace(
        "route: [[6000.0, 33500.0], [16000.0, 34000.0], [24000.0, 33000.0]]",
        "route: [[5000.0, 22138.0], [5100.0, 22138.0]]",
    );
    assert_ne!(yaml, risk_guidance::sim::DEFAULT_SCENARIO_YAML);
    let sc = Scenario::from_yaml(&yaml, "start-in-view", None, None).unwrap();
    let m = straight_line_metrics(&sc, 1, 80.0);
    assert!(m.exposed_at_start, "peak M/eta {}", m.peak_metric_ratio);
    assert!(m.exposure_time_s > 0.0 && !m.success);
}

#[test]
fn strict_altitude_model_scores_violations() {
    // Under strict, a level flight into rising ground is an AGL violation and not a success.
    use risk_guidance::geo::Georef;
    use risk_guidance::kinematics::{UavLimits, UavState};
    use risk_guidance::mpc::Control;
    use risk_guidance::sim::{Evaluator, Sample};
    let z: Vec<f32> = (0..50 * 50).map(|i| (i % 50) as f32 * 10.0).collect();
    let t = risk_guidance::terrain::Terrain::new(50, 50, 30.0, z, Georef::synthetic()).unwrap();
    let lim = UavLimits::default();
    let samples: Vec<Sample> = (0..40)
        .map(|k| Sample {
            t_s: k as f64 * 0.1,
            state: UavState {
                r: 25.0,
                c: k as f64,
                psi_rad: 0.0,
                h_asl_m: 100.0,
            },
            h_agl_m: 0.0,
            control: Control::default(),
        })
        .collect();
    let ev = Evaluator::new(
        50,
        50,
        30.0,
        t.samples(),
        Default::default(),
        Default::default(),
        0.0,
        lim,
    );
    let (m, _) = ev.score(&samples, &|_| vec![], true, true);
    assert!(m.agl_violations > 0 && !m.success && m.min_agl_m < 0.0);
    assert!(m.below_min_samples > 0 && m.terrain_contact);
    let (m2, _) = ev.score(&samples, &|_| vec![], true, false);
    assert!(m2.success, "clip mode does not fail on AGL");
}
