//! D* Lite-MPC trials for seeds 1..=N with the threat-zone D* Lite (the scenario's
//! `sim.dstar_threat_penalty`) and with the radar-free D* Lite (penalty 0) on the same radar
//! realizations: success, exposure, replans, first-plan expansions and wall time per trial.
//! `cargo run --release --example dstar_replans -- [scenario.yaml|default] [N] [repairs]`
//! (`repairs`: incremental repairs against fresh searches at t = 60, 120, 180 s instead).
//! (relative DEM paths resolve against `$RISK_GUIDANCE_DATA_DIR` or `../shared/data/dem`).
use risk_guidance::sim::{Method, Scenario, run_method_trial};
use std::path::{Path, PathBuf};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    let sc = match args.get(1).map(String::as_str) {
        None | Some("default") => Scenario::embedded_default().expect("default"),
        Some(p) => Scenario::load(Path::new(p), Some(&dir), None).expect("scenario"),
    };
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    if args.get(3).is_some_and(|a| a == "repairs") {
        for seed in 1..=n {
            repairs(&sc, seed);
        }
        return;
    }
    let mut free = sc.clone();
    free.sim.dstar_threat_penalty = 0.0;
    for (label, s) in [
        (format!("zones p={}", sc.sim.dstar_threat_penalty), &sc),
        ("radar-free".to_string(), &free),
    ] {
        let mut ok = 0;
        for seed in 1..=n {
            let t0 = std::time::Instant::now();
            let r = run_method_trial(s, seed, Method::DStarLiteMpc, &|_| {}).expect("trial");
            let m = &r.metrics;
            ok += m.success as usize;
            println!(
                "{label} seed {seed}: success {}, exposure {:.1} s (dense {:.1} s), LOS {:.1} s, \
                 T {:.0} s, {} replans, first plan {} expansions in {:.2} s, {} fallbacks, trial {:.1} s",
                m.success,
                m.exposure_time_s,
                m.dense_exposure_time_s,
                m.los_visible_s,
                m.total_time_s,
                r.replans,
                r.plan_expansions,
                r.plan_time_s,
                r.infeasible_updates,
                t0.elapsed().as_secs_f64()
            );
        }
        println!("{}: {label}: {ok}/{n} successful", sc.name);
    }
}

/// Incremental repairs against fresh searches: plan at t = 0, then move the aircraft along the
/// reference and replan at `t` = 60, 120, 180 s with the radars where the trial puts them; a
/// fresh D* Lite from the same state must find the same cost.
fn repairs(sc: &Scenario, seed: u64) {
    use risk_guidance::kinematics::UavState;
    use risk_guidance::sim::{DStarReplanner, baseline_grid, radar_truth, tracks_at};
    let truth = radar_truth(sc, seed);
    let grid = baseline_grid(sc);
    let mut inc = DStarReplanner::new(&grid, sc, sc.start);
    let (mut reference, st) = inc
        .plan(sc, &tracks_at(sc, &truth, 0.0), sc.start, 0.0)
        .expect("first plan");
    println!(
        "seed {seed} t=0: {} zone nodes ({:.2} s), {} expansions ({:.2} s), cost {:.0} m",
        st.threatened_nodes, st.zones_s, st.expansions, st.search_s, st.cost_m
    );
    for t in [60.0, 120.0, 180.0] {
        let (r, c, h) = reference.at(sc.limits.speed_mps * 60.0);
        let state = UavState {
            r,
            c,
            psi_rad: sc.start.psi_rad,
            h_asl_m: h,
        };
        let tracks = tracks_at(sc, &truth, t);
        let (next, a) = inc.plan(sc, &tracks, state, t).expect("repair");
        let (_, b) = DStarReplanner::new(&grid, sc, state)
            .plan(sc, &tracks, state, t)
            .expect("fresh");
        println!(
            "seed {seed} t={t:.0}: {} nodes changed; repair {} expansions ({:.2} s) cost {:.1} m; \
             fresh {} expansions ({:.2} s) cost {:.1} m",
            a.changed_nodes, a.expansions, a.search_s, a.cost_m, b.expansions, b.search_s, b.cost_m
        );
        reference = next;
    }
}
