//! Many radars (issue 14 part 4): one MPC update's p50 / p99 / max with 3, 10 and 30 radars at
//! the paper's configuration (clip, 9 × 5 rates per segment = 2025 rollouts, 12 steps of 3 s,
//! checks ≤ 100 m apart) on Big Tujunga, and Risk-A* with the same radars.
//!
//! Two layouts of the extra radars (static, on a deterministic lattice over the map):
//! - *unknown to the planner*: the reference is planned around the scenario's 3 radars only, so
//!   the aircraft is in view of the lattice from most states and nearly every update is a
//!   fallback that evaluates every check of every rollout (the worst case);
//! - *known to the planner*: the reference is planned around all of them (the product's case).
//!
//! `cargo bench --bench many_radars`; a bench binary printing Markdown tables. Each layout: 48
//! states along the reference at their ETAs × 3 timed passes (after one untimed pass) = 144
//! updates; p99 is the nearest-rank 99th percentile of those. Figures are reported in
//! docs/PERFORMANCE.md, never asserted.

use std::path::PathBuf;
use std::time::Instant;

use risk_guidance::kinematics::AltitudeModel;
use risk_guidance::mpc::{Control, Mpc, MpcInput};
use risk_guidance::planner::ReferencePath;
use risk_guidance::radar::{RadarTrack, TrackForecast};
use risk_guidance::sim::{
    Scenario, lattice_tracks, plan_from, radar_truth, states_along, tracks_at,
};

const STATES: usize = 48;
const PASSES: usize = 3;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// The scenario's radars at `t` plus `extra` lattice radars.
fn radars_at(sc: &Scenario, extra: usize, t: f64) -> Vec<RadarTrack> {
    let truth = radar_truth(sc, 1);
    let mut tracks = tracks_at(sc, &truth, t);
    tracks.extend(lattice_tracks(sc, extra, t));
    tracks
}

/// The scenario's radars as reported 5 s before `t` with a 30 m (1 σ) position error and their
/// patrol speed as maximum speed: uncertain tracks (radius 90 m + 16 m/s · age). `extra` unused.
fn uncertain_at(sc: &Scenario, _extra: usize, t: f64) -> Vec<RadarTrack> {
    let truth = radar_truth(sc, 1);
    let mut tracks = tracks_at(sc, &truth, t - 5.0);
    for (tr, spec) in tracks.iter_mut().zip(&sc.radars) {
        tr.uncertainty = risk_guidance::radar::TrackUncertainty {
            position_sigma_m: 30.0,
            velocity_sigma_m_s: 0.0,
            max_speed_m_s: Some(spec.speed_mps),
            drop_after_s: None,
        };
    }
    tracks
}

/// The scenario's radars at `t` plus `extra` static radars evenly spaced along the north and
/// south edges of the map (3 % inside), alternating: an air-defence belt on both sides of
/// the corridor that a hidden route can still pass.
fn perimeter_at(sc: &Scenario, extra: usize, t: f64) -> Vec<RadarTrack> {
    let truth = radar_truth(sc, 1);
    let mut tracks = tracks_at(sc, &truth, t);
    let (xm, ym) = sc.terrain.geometry().extent_m();
    let template = lattice_tracks(sc, 1, t).remove(0);
    for k in 0..extra {
        let side = k % 2;
        let slot = k / 2;
        let per_side = extra.div_ceil(2);
        tracks.push(RadarTrack {
            position: risk_guidance::geo::MapPoint {
                x_m: xm * (0.03 + 0.94 * (slot as f64 + 0.5) / per_side as f64),
                y_m: if side == 0 { 0.03 * ym } else { 0.97 * ym },
            },
            ..template.clone()
        });
    }
    tracks
}

struct Figures {
    p50: f64,
    p99: f64,
    max: f64,
    fallbacks: usize,
    updates: usize,
    /// Rollouts rejected by the continuous check (summed over the timed updates).
    uncertified: usize,
    /// Rollouts of the fallback updates, and of those the ones left out as not terrain-safe
    /// (pruned with no violation counted; summed over the timed updates).
    fallback_rollouts: usize,
    left_out_unsafe: usize,
}

type Layout = fn(&Scenario, usize, f64) -> Vec<RadarTrack>;

fn mpc_figures(sc: &Scenario, reference: &ReferencePath, layout: Layout, extra: usize) -> Figures {
    let states = states_along(reference, STATES);
    let mut mpc = Mpc::new(sc.mpc);
    let mut times = Vec::new();
    let mut fallbacks = 0;
    let mut uncertified = 0;
    let (mut fallback_rollouts, mut left_out_unsafe) = (0, 0);
    for pass in 0..=PASSES {
        for &(state, t) in &states {
            let tracks = layout(sc, extra, t);
            let fc = TrackForecast::new(&sc.terrain, &tracks);
            mpc.reset_tracking();
            let t0 = Instant::now();
            let out = mpc.update(&MpcInput {
                terrain: &sc.terrain,
                detection: &sc.detection,
                limits: sc.limits,
                altitude_model: sc.sim.altitude_model,
                state,
                time_s: t,
                prev_control: Control::default(),
                reference,
                forecast: &fc,
            });
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            if pass > 0 {
                times.push(ms);
                fallbacks += (!out.feasible) as usize;
                uncertified += out.status.uncertified;
                if !out.feasible {
                    fallback_rollouts += mpc.last_rollouts().len();
                    left_out_unsafe += mpc
                        .last_rollouts()
                        .iter()
                        .filter(|e| e.pruned && e.violations == 0)
                        .count();
                }
            }
        }
    }
    times.sort_by(f64::total_cmp);
    Figures {
        p50: percentile(&times, 0.5),
        p99: percentile(&times, 0.99),
        max: times[times.len() - 1],
        fallbacks,
        updates: times.len(),
        uncertified,
        fallback_rollouts,
        left_out_unsafe,
    }
}

fn main() {
    // `cargo test --all-targets` runs bench binaries without `--bench`: nothing to measure then.
    if !std::env::args().any(|a| a == "--bench") {
        println!("many_radars: run with `cargo bench --bench many_radars`");
        return;
    }
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/bigtujunga.yaml");
    let mut sc = match Scenario::load(&f, Some(&dir), None) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("SKIP many_radars bench: {e}");
            return;
        }
    };
    // RISK_GUIDANCE_BENCH_ONLY = certify | planner | mpc runs one part (unset: all three).
    let only = std::env::var("RISK_GUIDANCE_BENCH_ONLY").ok();
    let part = |name: &str| only.as_deref().is_none_or(|o| o == name);
    if part("certify") {
        certify_rows(&sc);
    }
    if part("planner") {
        planner_rows();
    }
    if !part("mpc") {
        return;
    }
    sc.sim.altitude_model = AltitudeModel::Clip;
    let threads = rayon::current_num_threads();
    println!(
        "## MPC update with many radars (Big Tujunga, clip, 2025 rollouts, {} updates per row, {threads} threads)\n",
        STATES * PASSES
    );
    println!(
        "| radars | layout | p50 [ms] | p99 [ms] | max [ms] | fallback updates | Risk-A* [s] (expansions) |\n|---|---|---|---|---|---|---|"
    );
    let truth = radar_truth(&sc, 1);
    let own = plan_from(&sc, &tracks_at(&sc, &truth, 0.0), sc.start, 0.0)
        .expect("plan around the scenario's radars")
        .path;
    for total in [3usize, 10, 30] {
        let extra = total - 3;
        if extra > 0 {
            let fg = mpc_figures(&sc, &own, radars_at, extra);
            println!(
                "| {total} | lattice, unknown to the planner | {:.2} | {:.2} | {:.2} | {}/{} | — |",
                fg.p50, fg.p99, fg.max, fg.fallbacks, fg.updates
            );
        }
        let layouts: [(&str, Layout); 2] = [
            ("lattice, known to the planner", radars_at),
            ("north/south belts, known to the planner", perimeter_at),
        ];
        for (name, layout) in layouts {
            if extra == 0 && name.starts_with("lattice") {
                continue;
            }
            let t0 = Instant::now();
            let planned = plan_from(&sc, &layout(&sc, extra, 0.0), sc.start, 0.0);
            let plan_s = t0.elapsed().as_secs_f64();
            match planned {
                Ok(o) => {
                    let fg = mpc_figures(&sc, &o.path, layout, extra);
                    println!(
                        "| {total} | {name} | {:.2} | {:.2} | {:.2} | {}/{} | {plan_s:.2} ({}) |",
                        fg.p50, fg.p99, fg.max, fg.fallbacks, fg.updates, o.expansions
                    );
                }
                Err(e) => println!("| {total} | {name} | — | — | — | — | {plan_s:.2}: {e} |"),
            }
        }
    }
}

/// The cost of the continuous check (issue 11 part 1): the same updates with the chosen rollout
/// certified between its checks or not, at the paper's configuration (clip, 2025 rollouts) and
/// the product's (strict, terrain-following candidates), the scenario's 3 radars known to the
/// planner. `RISK_GUIDANCE_BENCH_ONLY=certify` runs only this table.
fn certify_rows(base: &Scenario) {
    use risk_guidance::mpc::ContinuousCheck;
    let threads = rayon::current_num_threads();
    println!(
        "## Continuous check: MPC update cost (Big Tujunga, 3 radars, {} updates per row, {threads} threads)\n",
        STATES * PASSES
    );
    println!(
        "| altitude model | candidates | continuous check | p50 [ms] | p99 [ms] | max [ms] | fallback updates | rollouts not certified | fallback rollouts left out as not terrain-safe |\n|---|---|---|---|---|---|---|---|---|"
    );
    for model in [AltitudeModel::Clip, AltitudeModel::Strict] {
        let mut sc = base.clone();
        sc.sim.altitude_model = model;
        let truth = radar_truth(&sc, 1);
        let Ok(o) = plan_from(&sc, &tracks_at(&sc, &truth, 0.0), sc.start, 0.0) else {
            println!("| {model:?} | — | — | no plan | | | | | |");
            continue;
        };
        let row = |label: &str, check: ContinuousCheck, fg: Figures| {
            println!(
                "| {model:?} | {label} | {check:?} | {:.2} | {:.2} | {:.2} | {}/{} | {} | {} of {} |",
                fg.p50,
                fg.p99,
                fg.max,
                fg.fallbacks,
                fg.updates,
                fg.uncertified,
                fg.left_out_unsafe,
                fg.fallback_rollouts
            )
        };
        let candidates = if model == AltitudeModel::Clip {
            "paper (9 × 5 rates)"
        } else {
            "product (terrain following)"
        };
        for check in [ContinuousCheck::Off, ContinuousCheck::On] {
            sc.mpc.continuous_check = check;
            row(candidates, check, mpc_figures(&sc, &o.path, radars_at, 0));
        }
        // The same updates evaluating every rollout (the exact reference of branch and bound).
        sc.mpc.branch_and_bound = false;
        row(
            &format!("{candidates}, branch and bound off"),
            ContinuousCheck::On,
            mpc_figures(&sc, &o.path, radars_at, 0),
        );
        sc.mpc.branch_and_bound = true;
        if model == AltitudeModel::Strict {
            sc.mpc.continuous_check = ContinuousCheck::On;
            let label = format!(
                "product, tracks 5 s old, σ 30 m, v_max (7-disc cover, uncertain over {} s)",
                sc.mpc.uncertain_horizon_s
            );
            row(
                &label,
                ContinuousCheck::On,
                mpc_figures(&sc, &o.path, uncertain_at, 0),
            );
        }
    }
    println!();
}

/// Risk-A* alone on the embedded default scenario (48 × 36 km) with its 3 radars plus radar
/// belts along the north and south edges (known to the planner): time and expansions.
fn planner_rows() {
    let mut sc = Scenario::embedded_default().expect("default scenario");
    sc.sim.altitude_model = AltitudeModel::Clip;
    println!("## Risk-A* with many radars (default scenario, clip, north/south belts)\n");
    println!("| radars | time [s] | expansions | path [km] |\n|---|---|---|---|");
    for total in [3usize, 10, 30] {
        let tracks = perimeter_at(&sc, total - 3, 0.0);
        let t0 = Instant::now();
        let r = plan_from(&sc, &tracks, sc.start, 0.0);
        let t = t0.elapsed().as_secs_f64();
        match r {
            Ok(o) => println!(
                "| {total} | {t:.2} | {} | {:.1} |",
                o.expansions,
                o.path.length_m() / 1000.0
            ),
            Err(e) => println!("| {total} | {t:.2} | — | {e} |"),
        }
    }
    println!();
}
