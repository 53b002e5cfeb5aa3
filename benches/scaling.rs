//! Scaling of one MPC update with candidates, radars and sub-steps, of Risk-A* with route
//! length, and peak memory (issue 5). A bench binary that prints Markdown tables:
//! `cargo bench --bench scaling`. Medians over 8 states × 5 repetitions; machine figures are
//! reported in docs/PERFORMANCE.md, never asserted.

use std::path::PathBuf;
use std::time::Instant;

use risk_guidance::kinematics::UavState;
use risk_guidance::mpc::{CandidateGrid, Control, Mpc, MpcInput, MpcParams};
use risk_guidance::radar::TrackForecast;
use risk_guidance::sim::{Scenario, lattice_tracks, plan_from, radar_truth, tracks_at};

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map(|kib| kib / 1024.0)
        .unwrap_or(f64::NAN)
}

/// Resets this process's peak RSS to its current RSS (Linux: `5` to `/proc/self/clear_refs`),
/// so that the next reading is the peak of what ran in between.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn states_along(sc: &Scenario) -> (risk_guidance::planner::ReferencePath, Vec<(UavState, f64)>) {
    let truth = radar_truth(sc, 1);
    let reference = plan_from(sc, &tracks_at(sc, &truth, 0.0), sc.start, 0.0)
        .expect("plan")
        .path;
    let n = reference.points.len();
    let states = (1..=8)
        .map(|k| {
            let (p, q) = (reference.points[k * n / 9], reference.points[k * n / 9 + 1]);
            (
                UavState {
                    r: p.r,
                    c: p.c,
                    psi_rad: (q.r - p.r).atan2(q.c - p.c),
                    h_asl_m: p.h_asl_m,
                },
                p.eta_s,
            )
        })
        .collect();
    (reference, states)
}

/// Median update time [ms] of `params` with `extra` static radars added to the scenario's.
fn mpc_ms(sc: &Scenario, params: MpcParams, extra: usize) -> (f64, usize, usize) {
    mpc_ms_along(sc, &states_along(sc), params, extra)
}

/// [`mpc_ms`] over given reference states.
fn mpc_ms_along(
    sc: &Scenario,
    along: &(risk_guidance::planner::ReferencePath, Vec<(UavState, f64)>),
    params: MpcParams,
    extra: usize,
) -> (f64, usize, usize) {
    let (reference, states) = (&along.0, &along.1);
    let truth = radar_truth(sc, 1);
    let mut mpc = Mpc::new(params);
    let mut times = Vec::new();
    let mut candidates = 0;
    let mut fallbacks = 0;
    for rep in 0..5 {
        for &(state, t) in states {
            let mut tracks = tracks_at(sc, &truth, t);
            // Extra radars on a deterministic lattice over the map (static).
            tracks.extend(lattice_tracks(sc, extra, t));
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
            if rep > 0 {
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                fallbacks += (!out.feasible) as usize;
            }
            candidates = out.status.candidates;
        }
    }
    (median(times), candidates, fallbacks)
}

fn main() {
    // `cargo test --all-targets` runs bench binaries without `--bench`: nothing to measure then.
    if !std::env::args().any(|a| a == "--bench") {
        println!("scaling: run with `cargo bench --bench scaling`");
        return;
    }
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/bigtujunga.yaml");
    let mut sc = match Scenario::load(&f, Some(&dir), None) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("SKIP scaling bench: {e}");
            return;
        }
    };
    // The scaling tables are of the paper's configuration (clip: the 9 x 5 rate grid); the
    // strict product update is measured in the guidance bench.
    sc.sim.altitude_model = risk_guidance::kinematics::AltitudeModel::Clip;
    let rss0 = peak_rss_mib();
    let base = sc.mpc;
    // The reference and states come from a Risk-A* plan: computed before the MPC's peak is taken.
    let along = states_along(&sc);
    let peak_reset = reset_peak_rss();
    println!("## MPC update vs candidates (Big Tujunga, 3 radars, 5 checks per step)\n");
    println!(
        "| candidates | grid per segment | median [ms] | per 1000 candidates [ms] | fallback updates of 32 |\n|---|---|---|---|---|"
    );
    for (no, nv) in [(9, 5), (13, 5), (13, 7)] {
        let p = MpcParams {
            grid: CandidateGrid {
                n_omega: no,
                n_vz: nv,
            },
            ..base
        };
        let (ms, n, fb) = mpc_ms_along(&sc, &along, p, 0);
        println!(
            "| {n} | {no} × {nv} | {ms:.2} | {:.2} | {fb} |",
            ms / n as f64 * 1e3
        );
    }
    let rss_mpc = peak_rss_mib();
    let mut rss_plans = Vec::new();
    println!(
        "\n## MPC update vs radars (2025 candidates; the scenario's 3 plus static radars on a lattice)\n"
    );
    println!(
        "| radars | median [ms] | per radar [ms] | fallback updates of 32 |\n|---|---|---|---|"
    );
    for total in [1usize, 3, 10, 30] {
        let (ms, _, fb) = if total == 1 {
            // One radar: the scenario's first only.
            let mut one = sc.clone();
            one.radars.truncate(1);
            mpc_ms(&one, base, 0)
        } else {
            mpc_ms(&sc, base, total - 3)
        };
        println!("| {total} | {ms:.2} | {:.2} | {fb} |", ms / total as f64);
    }
    println!("\n## MPC update vs sub-steps per control step (2025 candidates, 3 radars)\n");
    println!(
        "| checks per step | max_check_spacing_m | median [ms] | fallback updates of 32 |\n|---|---|---|---|"
    );
    let step_m = sc.limits.speed_mps * base.dt_s;
    for n_sub in [1usize, 5, 10] {
        let spacing = step_m / n_sub as f64 + 1e-6;
        let p = MpcParams {
            max_check_spacing_m: spacing,
            ..base
        };
        let (ms, _, fb) = mpc_ms(&sc, p, 0);
        println!("| {n_sub} | {spacing:.1} | {ms:.2} | {fb} |");
    }
    println!("\n## Risk-A* vs route length (goal moved along the start → goal line)\n");
    println!(
        "| scenario | straight distance [km] | expansions | time [s] | expansions/s | down-sampling |\n|---|---|---|---|---|---|"
    );
    let default = Scenario::embedded_default().expect("default");
    for (name, s0) in [("bigtujunga", &sc), ("default", &default)] {
        let truth = radar_truth(s0, 1);
        let tracks = tracks_at(s0, &truth, 0.0);
        reset_peak_rss();
        for frac in [0.25, 0.5, 0.75, 1.0] {
            let mut s1 = s0.clone();
            s1.goal = (
                s0.start.r + frac * (s0.goal.0 - s0.start.r),
                s0.start.c + frac * (s0.goal.1 - s0.start.c),
            );
            let d_km = ((s1.goal.0 - s0.start.r).powi(2) + (s1.goal.1 - s0.start.c).powi(2)).sqrt()
                * s0.terrain.cell_size_m()
                / 1000.0;
            let t0 = Instant::now();
            match plan_from(&s1, &tracks, s0.start, 0.0) {
                Ok(o) => {
                    let t = t0.elapsed().as_secs_f64();
                    println!(
                        "| {name} | {d_km:.1} | {} | {t:.2} | {:.0} | {} |",
                        o.expansions,
                        o.expansions as f64 / t,
                        o.downsample
                    );
                }
                Err(e) => println!("| {name} | {d_km:.1} | — | — | — | {e} |"),
            }
        }
        rss_plans.push((name, s0.terrain.rows(), s0.terrain.cols(), peak_rss_mib()));
    }
    println!("\n## Peak memory (VmHWM of this process)\n");
    if !peak_reset {
        println!(
            "(/proc/self/clear_refs not writable: each figure includes everything before it)\n"
        );
    }
    println!("| phase | peak RSS [MiB] |\n|---|---|");
    println!("| loading Big Tujunga (DEM, pyramid) | {rss0:.1} |");
    println!(
        "| MPC updates on Big Tujunga, up to 8281 candidates (peak reset after planning the reference) | {rss_mpc:.1} |"
    );
    for (name, rows, cols, rss) in rss_plans {
        println!(
            "| Risk-A* on {name} ({rows} × {cols} DEM), 4 goals (peak reset before) | {rss:.1} |"
        );
    }
}
