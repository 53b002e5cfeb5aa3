//! RRT* (the baseline's default parameters, radar-free) from a scenario's start to its goal
//! for seeds 1..=N: found or not, 3-D length, tree nodes, wall time.
//! `cargo run --release --example rrt_seeds -- [scenario.yaml|default] [N] [one-tree]`
//! (`one-tree`: the earlier baseline, `bidirectional: false, reach_metric: false`; relative DEM
//! paths resolve against `$RISK_GUIDANCE_DATA_DIR` or `../shared/data/dem`).
use risk_guidance::planner::baselines::{RrtStarParams, rrt_star};
use risk_guidance::sim::Scenario;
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
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let one_tree = args.get(3).is_some_and(|a| a == "one-tree");
    let t = &sc.terrain;
    let start = (sc.start.r, sc.start.c, sc.start.h_asl_m);
    let goal = (
        sc.goal.0,
        sc.goal.1,
        t.elevation(sc.goal.0, sc.goal.1) + sc.goal_agl_m,
    );
    let mut found = 0;
    for seed in 1..=n {
        let p = RrtStarParams {
            seed,
            goal_radius_m: sc.goal_radius_m,
            bidirectional: !one_tree,
            reach_metric: !one_tree,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let g = rrt_star(t, &sc.limits, start, goal, &p);
        let el = t0.elapsed().as_secs_f64();
        match g {
            Some(g) => {
                found += 1;
                println!(
                    "seed {seed}: {:.0} m, {} nodes, {el:.2} s",
                    g.cost_m, g.effort
                );
            }
            None => println!("seed {seed}: no path, {el:.2} s"),
        }
    }
    println!(
        "{}: {found}/{n} seeds{}",
        sc.name,
        if one_tree { " (one tree)" } else { "" }
    );
}
