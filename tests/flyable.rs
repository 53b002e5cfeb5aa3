//! Flyable references under the strict model: every Risk-A* reference, flown open loop by the
//! strict plant from its legs (no controller, no help), keeps `h_min` over the terrain at every
//! 10 Hz plant sample and at every metre between them, checked with a bilinear terrain written
//! here (not the library's). Also: the turn geometry (heading changes of 0 or ±45° only, turn
//! rate `turn_rate_fraction · ω_max`) and the climb limit of every leg.

mod common;

use risk_guidance::kinematics::{AltitudeModel, Integration, UavLimits, advance_horizontal};
use risk_guidance::mpc::Control;
use risk_guidance::planner::{PlanOutcome, PlanRequest, RiskAstarParams, plan_risk_astar};
use risk_guidance::radar::{StaticForecast, TrackForecast};
use risk_guidance::sim::{Plant, Sample, Scenario, radar_truth, tracks_at};
use risk_guidance::terrain::Terrain;

/// Bilinear elevation written from MODEL §1, independent of `Terrain::elevation`.
fn height(t: &Terrain, r: f64, c: f64) -> f64 {
    let (rows, cols) = (t.rows(), t.cols());
    let r = r.clamp(0.0, (rows - 1) as f64);
    let c = c.clamp(0.0, (cols - 1) as f64);
    let i = (r.floor() as usize).min(rows - 2);
    let j = (c.floor() as usize).min(cols - 2);
    let (a, b) = (r - i as f64, c - j as f64);
    let z = |ii: usize, jj: usize| t.samples()[ii * cols + jj] as f64;
    (1.0 - a) * ((1.0 - b) * z(i, j) + b * z(i, j + 1))
        + a * ((1.0 - b) * z(i + 1, j) + b * z(i + 1, j + 1))
}

/// Flies the plan's legs open loop with the strict plant; returns the 10 Hz samples and the
/// lowest AGL found at 1 m spacing along the legs.
fn fly_open_loop(t: &Terrain, lim: &UavLimits, plan: &PlanOutcome) -> (Vec<Sample>, f64) {
    let first = plan.legs.first().expect("a flyable plan has legs");
    let mut plant = Plant::new(t, *lim, AltitudeModel::Strict, first.start, 0.0);
    let mut samples = Vec::new();
    let mut dense_min = f64::INFINITY;
    let speed_px = lim.speed_mps / t.cell_size_m();
    for leg in &plan.legs {
        // The plant starts each leg where the previous ended (continuity of the legs).
        let st = plant.state;
        assert!(
            (st.r - leg.start.r).abs() < 1e-6 && (st.c - leg.start.c).abs() < 1e-6,
            "legs are not continuous: {st:?} vs {:?}",
            leg.start
        );
        assert!((st.h_asl_m - leg.start.h_asl_m).abs() < 1e-6);
        let n = ((leg.duration_s * lim.speed_mps).ceil() as usize).max(1);
        for k in 0..=n {
            let tau = leg.duration_s * k as f64 / n as f64;
            let (r, c, _) =
                advance_horizontal(&st, leg.heading_rate_rad_s, speed_px, tau, Integration::Arc);
            let h = st.h_asl_m + leg.climb_rate_m_s * tau;
            dense_min = dense_min.min(h - height(t, r, c));
        }
        plant.fly(
            Control {
                heading_rate_rad_s: leg.heading_rate_rad_s,
                climb_rate_m_s: leg.climb_rate_m_s,
            },
            leg.duration_s,
            0.1,
            &mut samples,
        );
    }
    (samples, dense_min)
}

fn check_plan(t: &Terrain, lim: &UavLimits, p: &RiskAstarParams, plan: &PlanOutcome, what: &str) {
    assert!(
        plan.flyable,
        "{what}: the strict model plans flyable references"
    );
    let turn_rate = p.turn_rate_fraction * lim.omega_max_rad_s;
    for leg in &plan.legs {
        assert!(
            leg.heading_rate_rad_s.abs() <= turn_rate + 1e-9,
            "{what}: leg turns at {} rad/s > {turn_rate}",
            leg.heading_rate_rad_s
        );
        assert!(
            leg.climb_rate_m_s.abs() <= lim.vz_max_mps + 1e-9,
            "{what}: leg climbs at {} m/s",
            leg.climb_rate_m_s
        );
    }
    let (samples, dense_min) = fly_open_loop(t, lim, plan);
    let worst = samples
        .iter()
        .map(|s| s.state.h_asl_m - height(t, s.state.r, s.state.c))
        .fold(f64::INFINITY, f64::min);
    assert!(
        worst >= lim.h_min_agl_m - 1e-6 && dense_min >= lim.h_min_agl_m - 1e-6,
        "{what}: the reference flown open loop goes below h_min = {}: lowest AGL {worst:.2} m at 10 Hz, {dense_min:.2} m at 1 m",
        lim.h_min_agl_m
    );
    // The legs run from the first to the last searched node.
    let (r0, c0, _, _) = plan.nodes[0];
    let first = plan.legs[0].start;
    assert!((first.r - r0).abs() < 1e-9 && (first.c - c0).abs() < 1e-9);
    // The search's time labels follow the flown (filleted) path: from the first to the last
    // searched node the legs take the time the search assumed (the radar tests of the search
    // and the reference's ETAs then see the radars at the same instants).
    let flown_s: f64 = plan.legs.iter().map(|l| l.duration_s).sum();
    let searched_s = plan.nodes.last().unwrap().3 - plan.nodes[0].3;
    assert!(
        (flown_s - searched_s).abs() <= 0.05 + 1e-4 * flown_s,
        "{what}: the legs fly {flown_s:.3} s between the first and last searched node, the search assumed {searched_s:.3} s"
    );
    // Heading changes between consecutive searched moves are 0 or ±45°.
    let dirs: Vec<f64> = plan
        .nodes
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).atan2(w[1].1 - w[0].1))
        .collect();
    for d in dirs.windows(2) {
        let dd = risk_guidance::kinematics::wrap_angle(d[1] - d[0]).abs();
        assert!(
            dd < 1e-9 || (dd - std::f64::consts::FRAC_PI_4).abs() < 1e-9,
            "{what}: heading change {dd} rad between moves"
        );
    }
}

/// Random hills with a valley: radar-free plans from west to east.
#[test]
fn references_on_random_hills_are_flyable_open_loop() {
    let mut planned = 0;
    for seed in 0..12u64 {
        let bumps: Vec<(f64, f64, f64, f64)> = (0..10)
            .map(|k| {
                let x = ((seed * 31 + k * 17) % 97) as f64 / 97.0;
                let y = ((seed * 13 + k * 29) % 89) as f64 / 89.0;
                (x * 200.0, y * 300.0, 150.0 + 250.0 * x * y, 12.0 + 10.0 * y)
            })
            .collect();
        let t = common::hills(200, 300, &bumps);
        let lim = UavLimits::default();
        let p = RiskAstarParams::default();
        let det = Scenario::embedded_default().unwrap().detection;
        let fc = StaticForecast(Vec::new());
        let start_h = t.elevation(100.0, 3.0) + 80.0;
        let req = PlanRequest {
            terrain: &t,
            detection: &det,
            limits: lim,
            start: risk_guidance::kinematics::UavState {
                r: 100.0,
                c: 3.0,
                psi_rad: 0.0,
                h_asl_m: start_h,
            },
            start_time_s: 0.0,
            goal: (100.0, 290.0),
            goal_agl_m: 80.0,
            forecast: &fc,
            cancel: &|| false,
            altitude_model: AltitudeModel::Strict,
        };
        if let Ok(plan) = plan_risk_astar(&req, &p) {
            planned += 1;
            check_plan(&t, &lim, &p, &plan, &format!("hills seed {seed}"));
        }
    }
    assert!(
        planned >= 6,
        "only {planned} of 12 hill terrains had a plan"
    );
}

/// The scenarios (synthetic default and the real DEMs), with their radars at t = 0.
#[test]
fn scenario_references_are_flyable_open_loop() {
    let mut scenarios = vec![Scenario::embedded_default().unwrap()];
    match common::dem_dir() {
        Some(dir) => {
            for f in ["bigtujunga.yaml", "baja.yaml"] {
                let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("config/scenarios")
                    .join(f);
                scenarios.push(Scenario::load(&path, Some(&dir), None).unwrap());
            }
        }
        None => eprintln!("real DEMs not found: only the synthetic default is checked"),
    }
    for sc in &scenarios {
        assert_eq!(sc.sim.altitude_model, AltitudeModel::Strict);
        for seed in [1u64, 2] {
            let truth = radar_truth(sc, seed);
            let tracks = tracks_at(sc, &truth, 0.0);
            let fc = TrackForecast::new(&sc.terrain, &tracks);
            let req = PlanRequest {
                terrain: &sc.terrain,
                detection: &sc.detection,
                limits: sc.limits,
                start: sc.start,
                start_time_s: 0.0,
                goal: sc.goal,
                goal_agl_m: sc.goal_agl_m,
                forecast: &fc,
                cancel: &|| false,
                altitude_model: AltitudeModel::Strict,
            };
            match plan_risk_astar(&req, &sc.planner) {
                Ok(plan) => check_plan(
                    &sc.terrain,
                    &sc.limits,
                    &sc.planner,
                    &plan,
                    &format!("{} seed {seed}", sc.name),
                ),
                Err(e) => eprintln!("{} seed {seed}: no plan ({e})", sc.name),
            }
        }
    }
}
