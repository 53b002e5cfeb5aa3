//! Speed benchmarks: one MPC update on a real 30 m DEM with 12 steps and 3 radars — the
//! product's strict model (2500 rollouts: 9 rates + pursuit × 5 climb laws per segment, AGL
//! floor proven over every piece) and the paper's configuration (clip, 2025 rollouts) — in stall
//! mode and on the oracle path (reference LOS, no sharing) side by side, and Risk-A* on the default and both real-DEM scenarios (a
//! full plan, and a replan from a third of the way along after a new radar is reported).
//! `cargo bench --bench guidance`; medians are reported in docs/PERFORMANCE.md.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};

use risk_guidance::kinematics::UavState;
use risk_guidance::mpc::{Control, Mpc, MpcInput};
use risk_guidance::radar::TrackForecast;
use risk_guidance::sim::{Scenario, plan_from, radar_truth, tracks_at};

fn data_dir() -> Option<PathBuf> {
    let d = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    d.join("srtm_bigtujunga30m_utm11.tif").exists().then_some(d)
}

fn real_scenario() -> Option<Scenario> {
    real_scenario_named("bigtujunga")
}

fn real_scenario_named(name: &str) -> Option<Scenario> {
    let Some(d) = data_dir() else {
        eprintln!(
            "SKIP real-DEM benchmarks: ../shared/data/dem not found (set RISK_GUIDANCE_DATA_DIR)"
        );
        return None;
    };
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("config/scenarios/{name}.yaml"));
    Some(Scenario::load(&f, Some(&d), None).unwrap_or_else(|e| panic!("{name} scenario: {e}")))
}

/// A replan after a radar-intelligence update: the aircraft a third of the way along the first
/// plan (at its ETA), a new static radar reported beside the point two thirds of the way along
/// it (so the old route is exposed to it): the first of 3 km north, south, east, west, then
/// 6 km, then 9 and 12 km north, south, east, west for which a detection-free route still
/// exists (`None` when none does: the bench is skipped with a message).
fn replan_request(sc: &Scenario) -> Option<(Vec<risk_guidance::radar::RadarTrack>, UavState, f64)> {
    let first = plan(sc).path;
    let n = first.points.len();
    let p = first.points[n / 3];
    let q = first.points[n / 3 + 1];
    let state = UavState {
        r: p.r,
        c: p.c,
        psi_rad: (q.r - p.r).atan2(q.c - p.c),
        h_asl_m: p.h_asl_m,
    };
    let truth = radar_truth(sc, 1);
    let tracks = tracks_at(sc, &truth, p.eta_s);
    let w = first.points[2 * n / 3];
    let g = sc.terrain.geometry();
    let (w_m, h_m) = g.extent_m();
    let at = g.to_map(risk_guidance::geo::GridPoint { r: w.r, c: w.c });
    for (dx, dy) in [
        (0.0, 3000.0),
        (0.0, -3000.0),
        (3000.0, 0.0),
        (-3000.0, 0.0),
        (0.0, 6000.0),
        (0.0, -6000.0),
        (6000.0, 0.0),
        (-6000.0, 0.0),
        (0.0, 9000.0),
        (0.0, -9000.0),
        (0.0, 12000.0),
        (0.0, -12000.0),
    ] {
        let mut with_new = tracks.clone();
        with_new.push(risk_guidance::radar::RadarTrack {
            t_obs_s: p.eta_s,
            position: risk_guidance::geo::MapPoint {
                x_m: (at.x_m + dx).clamp(0.0, w_m - 1.0),
                y_m: (at.y_m + dy).clamp(0.0, h_m - 1.0),
            },
            velocity_mps: (0.0, 0.0),
            antenna_agl_m: 15.0,
            route: None,
            r_max_m: None,
            sigma_ref_m2: None,
            uncertainty: Default::default(),
        });
        if let Ok(o) = plan_from(sc, &with_new, state, p.eta_s) {
            eprintln!(
                "replan case: new radar at ({dx:+}, {dy:+}) m from the route point, {} expansions",
                o.expansions
            );
            return Some((with_new, state, p.eta_s));
        }
    }
    None
}

fn plan(sc: &Scenario) -> risk_guidance::planner::PlanOutcome {
    let truth = radar_truth(sc, 1);
    let tracks = tracks_at(sc, &truth, 0.0);
    plan_from(sc, &tracks, sc.start, 0.0).expect("plan")
}

fn mpc_update(c: &mut Criterion) {
    let Some(sc) = real_scenario() else { return };
    let reference = plan(&sc).path;
    let truth = radar_truth(&sc, 1);
    // States along the reference (at their ETAs), so the set covers masked and exposed ground.
    let states: Vec<_> = (1..=8)
        .map(|k| {
            let p = reference.points[k * reference.points.len() / 9];
            let q = reference.points[k * reference.points.len() / 9 + 1];
            let psi = (q.r - p.r).atan2(q.c - p.c);
            (
                UavState {
                    r: p.r,
                    c: p.c,
                    psi_rad: psi,
                    h_asl_m: p.h_asl_m,
                },
                p.eta_s,
            )
        })
        .collect();
    let mut g = c.benchmark_group("mpc");
    g.sample_size(40);
    let oracle_terrain = sc
        .terrain
        .clone()
        .with_los_mode(risk_guidance::terrain::LosMode::Reference);
    let stall = risk_guidance::mpc::MpcParams {
        grid: sc.mpc.stall_grid,
        ..sc.mpc
    };
    let oracle = risk_guidance::mpc::MpcParams {
        share_los: false,
        ..sc.mpc
    };
    use risk_guidance::kinematics::AltitudeModel::{Clip, Strict};
    // (name, parameters, altitude model, terrain, candidates): the fast path, stall mode, and
    // the oracle (reference sampled LOS, no sharing) measured side by side.
    let cases = [
        (
            "update_strict_2500_rollouts_12_steps_3_radars_bigtujunga30m",
            sc.mpc,
            Strict,
            &sc.terrain,
            2500,
        ),
        (
            "update_2025_rollouts_12_steps_3_radars_bigtujunga30m",
            sc.mpc,
            Clip,
            &sc.terrain,
            2025,
        ),
        (
            "update_4225_stall_rollouts_12_steps_3_radars_bigtujunga30m",
            stall,
            Clip,
            &sc.terrain,
            4225,
        ),
        (
            "update_2025_oracle_reference_los_no_sharing_bigtujunga30m",
            oracle,
            Clip,
            &oracle_terrain,
            2025,
        ),
    ];
    for (name, params, model, terrain, n) in cases {
        let mut mpc = Mpc::new(params);
        let mut k = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                let (state, t) = states[k % states.len()];
                k += 1;
                let tracks = tracks_at(&sc, &truth, t);
                let fc = TrackForecast::new(terrain, &tracks);
                mpc.reset_tracking();
                let out = mpc.update(&MpcInput {
                    terrain,
                    detection: &sc.detection,
                    limits: sc.limits,
                    altitude_model: model,
                    state,
                    time_s: t,
                    prev_control: Control::default(),
                    reference: &reference,
                    forecast: &fc,
                });
                assert_eq!(out.status.candidates, n);
                out.control
            })
        });
    }
    g.finish();
}

fn risk_astar(c: &mut Criterion) {
    let mut g = c.benchmark_group("risk_astar");
    g.sample_size(10);
    let sc = Scenario::embedded_default().expect("default");
    g.bench_function("default_synthetic_48x36km", |b| {
        b.iter(|| plan(&sc).expansions)
    });
    for (name, label) in [
        ("bigtujunga", "bigtujunga_srtm30_36x19km"),
        ("baja", "baja_aster30"),
    ] {
        let Some(sc) = real_scenario_named(name) else {
            break;
        };
        g.bench_function(label, |b| b.iter(|| plan(&sc).expansions));
        let Some((tracks, state, t)) = replan_request(&sc) else {
            eprintln!(
                "SKIP {label}_replan_new_radar: no placement of the new radar leaves a route"
            );
            continue;
        };
        g.bench_function(format!("{label}_replan_new_radar"), |b| {
            b.iter(|| {
                plan_from(&sc, &tracks, state, t)
                    .expect("replan")
                    .expansions
            })
        });
    }
    g.finish();
}

criterion_group!(benches, mpc_update, risk_astar);
criterion_main!(benches);
