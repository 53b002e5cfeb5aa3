//! Speed benchmarks: one MPC update at the paper's configuration (2025 rollouts, 12 steps,
//! 3 radars in range, real 30 m DEM), in stall mode (4225) and on the oracle path (reference
//! LOS, no sharing) side by side, and Risk-A* on the default and a real-DEM scenario.
//! `cargo bench --bench guidance`; medians are reported in docs/PERFORMANCE.md.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};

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
    let Some(d) = data_dir() else {
        eprintln!(
            "SKIP real-DEM benchmarks: ../shared/data/dem not found (set RISK_GUIDANCE_DATA_DIR)"
        );
        return None;
    };
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/bigtujunga.yaml");
    Some(Scenario::load(&f, Some(&d), None).expect("bigtujunga scenario"))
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
                risk_guidance::kinematics::UavState {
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
    // (name, parameters, terrain, candidates): the fast path, stall mode, and the oracle
    // (reference sampled LOS, no sharing) measured side by side.
    let cases = [
        (
            "update_2025_rollouts_12_steps_3_radars_bigtujunga30m",
            sc.mpc,
            &sc.terrain,
            2025,
        ),
        (
            "update_4225_stall_rollouts_12_steps_3_radars_bigtujunga30m",
            stall,
            &sc.terrain,
            4225,
        ),
        (
            "update_2025_oracle_reference_los_no_sharing_bigtujunga30m",
            oracle,
            &oracle_terrain,
            2025,
        ),
    ];
    for (name, params, terrain, n) in cases {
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
                    altitude_model: sc.sim.altitude_model,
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
    if let Some(sc) = real_scenario() {
        g.bench_function("bigtujunga_srtm30_36x19km", |b| {
            b.iter(|| plan(&sc).expansions)
        });
    }
    g.finish();
}

criterion_group!(benches, mpc_update, risk_astar);
criterion_main!(benches);
