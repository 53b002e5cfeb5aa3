//! Baseline reference generators: Theta* never costs more than 8-connected A* and its segments
//! are collision-free; D* Lite repairs to A*'s cost after map changes; RRT* is feasible, its
//! cost does not grow with more samples (fixed seed), and it finds a flyable path wherever the
//! radar-free grid search does (≥ 90 % of random pairs on every DEM and the synthetic terrain).

mod common;

use common::hills;
use proptest::prelude::*;

use risk_guidance::kinematics::UavLimits;
use risk_guidance::planner::baselines::{
    DStarLite, RrtStarParams, edge_cost, rrt_star, theta_star, threatened_nodes,
};
use risk_guidance::planner::{LayeredGrid, NodeId};
use risk_guidance::radar::{DetectionModel, RadarEquation, RadarSite};
use risk_guidance::rcs::RcsModel;
use risk_guidance::terrain::{GridPoint3, Terrain};

fn lim() -> UavLimits {
    UavLimits {
        speed_mps: 100.0,
        omega_max_rad_s: 0.4,
        vz_max_mps: 20.0,
        h_min_agl_m: 35.0,
        h_max_agl_m: 250.0,
    }
}

/// Plain Dijkstra over the layered grid to any node of `goal_cell` (or to `goal_node`), each
/// edge costing `edge_cost(d3, p_u, p_v)` with node penalties `penalty` (`+∞` blocks).
fn dijkstra(
    grid: &LayeredGrid,
    start: NodeId,
    goal_cell: (usize, usize),
    goal_node: Option<NodeId>,
    penalty: &[f64],
) -> Option<f64> {
    let mut dist = vec![f64::INFINITY; grid.node_count()];
    let mut heap = std::collections::BinaryHeap::new();
    dist[start as usize] = 0.0;
    heap.push(std::cmp::Reverse((0u64, start)));
    while let Some(std::cmp::Reverse((db, n))) = heap.pop() {
        let d = f64::from_bits(db);
        if d > dist[n as usize] {
            continue;
        }
        let (i, j, _) = grid.decode(n);
        if goal_node.map_or((i, j) == goal_cell, |g| g == n) {
            return Some(d);
        }
        let pn = penalty[n as usize];
        if pn.is_infinite() {
            continue;
        }
        grid.for_each_successor(n, |m, _, d3| {
            let pm = penalty[m as usize];
            let c = edge_cost(d3, pn, pm);
            if pm.is_finite() && d + c < dist[m as usize] {
                dist[m as usize] = d + c;
                heap.push(std::cmp::Reverse(((d + c).to_bits(), m)));
            }
        });
    }
    None
}

fn bumps() -> impl Strategy<Value = Vec<(f64, f64, f64, f64)>> {
    prop::collection::vec(
        (0.0..40.0f64, 0.0..60.0f64, 50.0..300.0f64, 4.0..12.0f64),
        1..5,
    )
}

fn start_node(grid: &LayeredGrid, t: &Terrain, r: f64, c: f64) -> NodeId {
    let (i, j) = grid.cell_of(r, c);
    let (lo, hi) = grid.layer_range(i, j);
    let l = (((t.elevation(r, c) + 80.0 - grid.h0_m) / grid.layer_spacing_m).round() as i32)
        .clamp(lo, hi);
    grid.node(i, j, l).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn theta_star_no_costlier_than_astar_and_collision_free(b in bumps()) {
        let t = hills(40, 60, &b);
        let grid = LayeredGrid::new(&t, 2, 10.0, lim(), true);
        let s = start_node(&grid, &t, 20.0, 2.0);
        let goal = grid.cell_of(20.0, 56.0);
        let free = vec![0.0; grid.node_count()];
        let a = dijkstra(&grid, s, goal, None, &free);
        let th = theta_star(&grid, s, goal);
        match (a, th) {
            (Some(a), Some(th)) => {
                prop_assert!(th.cost_m <= a + 1e-6, "theta* {} > A* {}", th.cost_m, a);
                for w in th.points.windows(2) {
                    // Re-check every segment independently of the planner's test.
                    let ((r0, c0, h0), (r1, c1, h1)) = (w[0], w[1]);
                    let d = ((r1 - r0).powi(2) + (c1 - c0).powi(2)).sqrt();
                    prop_assert!((h1 - h0).abs() <= lim().vz_max_mps * d * 30.0 / lim().speed_mps + 1e-6);
                    for k in 0..=(4 * d.ceil() as usize) {
                        let f = k as f64 / (4.0 * d.ceil()).max(1.0);
                        let agl = h0 + f * (h1 - h0) - t.elevation(r0 + f * (r1 - r0), c0 + f * (c1 - c0));
                        // Sampled 4x denser than the planner: allow the bilinear curvature between samples.
                        prop_assert!(agl >= lim().h_min_agl_m - 15.0, "agl {agl}");
                    }
                }
            }
            (None, None) => {}
            (a, th) => prop_assert!(false, "A* {:?} vs theta* {:?}", a, th.map(|p| p.cost_m)),
        }
    }

    #[test]
    fn dstar_lite_matches_astar_after_map_changes(b in bumps(), changes in prop::collection::vec((0usize..20, 1usize..29, any::<bool>()), 1..8)) {
        let t = hills(40, 60, &b);
        let grid = LayeredGrid::new(&t, 2, 10.0, lim(), true);
        let s = start_node(&grid, &t, 20.0, 2.0);
        let gc = grid.cell_of(20.0, 56.0);
        let (lo, hi) = grid.layer_range(gc.0, gc.1);
        let g = grid.node(gc.0, gc.1, (lo + hi) / 2).unwrap();
        let mut d = DStarLite::new(&grid, s, g);
        d.compute();
        let mut penalty = vec![0.0; grid.node_count()];
        let a0 = dijkstra(&grid, s, gc, Some(g), &penalty).unwrap_or(f64::INFINITY);
        prop_assert!((d.cost() - a0).abs() <= 1e-6 * a0.max(1.0) || (a0.is_infinite() && d.cost().is_infinite()));
        for (i, j, block) in changes {
            if (i, j) == grid.cell_of(20.0, 2.0) || (i, j) == gc {
                continue;
            }
            d.set_blocked(&[(i, j)], block);
            let (lo, hi) = grid.layer_range(i, j);
            for n in (lo..=hi).filter_map(|l| grid.node(i, j, l)) {
                penalty[n as usize] = if block { f64::INFINITY } else { 0.0 };
            }
            let a = dijkstra(&grid, s, gc, Some(g), &penalty).unwrap_or(f64::INFINITY);
            let c = d.cost();
            prop_assert!((c - a).abs() <= 1e-6 * a.max(1.0) || (a.is_infinite() && c.is_infinite()), "D* Lite {c} vs A* {a}");
            if let Some(p) = d.path() {
                prop_assert!((p.cost_m - c).abs() <= 1e-6 * c.max(1.0));
            }
        }
    }

    #[test]
    fn dstar_lite_repairs_to_dijkstra_under_penalties_and_a_moving_start(
        b in bumps(),
        steps in prop::collection::vec(
            (prop::collection::vec((0.0..1.0f64, prop_oneof![Just(0.0), 0.5..20.0f64, Just(f64::INFINITY)], any::<bool>()), 1..12), 0usize..20, 0usize..6),
            1..8,
        ),
    ) {
        let t = hills(40, 60, &b);
        let grid = LayeredGrid::new(&t, 2, 10.0, lim(), true);
        let mut s = start_node(&grid, &t, 20.0, 2.0);
        let gc = grid.cell_of(20.0, 56.0);
        let (lo, hi) = grid.layer_range(gc.0, gc.1);
        let g = grid.node(gc.0, gc.1, (lo + hi) / 2).unwrap();
        let mut d = DStarLite::new(&grid, s, g);
        d.compute();
        let mut penalty = vec![0.0; grid.node_count()];
        for (changes, si, sj) in steps {
            // The start moves along the middle row (it is never blocked), then the map changes.
            let (ci, cj) = grid.cell_of(20.0, 2.0);
            let (ni, nj) = ((ci + si).min(grid.rows - 1), (cj + sj).min(grid.cols - 1));
            let (slo, shi) = grid.layer_range(ni, nj);
            if slo <= shi {
                s = grid.node(ni, nj, (slo + shi) / 2).unwrap();
                d.move_start(s);
            }
            // Changes land on the current path (a node, or its whole cell), where they matter.
            let on_path: Vec<NodeId> = d.path().map_or(Vec::new(), |p| {
                p.points.iter().map(|&(r, c, h)| {
                    let (i, j) = grid.cell_of(r, c);
                    let l = ((h - grid.h0_m) / grid.layer_spacing_m).round() as i32;
                    grid.node(i, j, l).unwrap()
                }).collect()
            });
            let mut set = Vec::new();
            for (frac, p, column) in changes {
                let Some(&n0) = on_path.get((frac * on_path.len() as f64) as usize) else {
                    continue;
                };
                let (i, j, _) = grid.decode(n0);
                let (lo, hi) = grid.layer_range(i, j);
                let nodes: Vec<NodeId> = if column {
                    (lo..=hi).filter_map(|l| grid.node(i, j, l)).collect()
                } else {
                    vec![n0]
                };
                for n in nodes {
                    if n == s || n == g {
                        continue;
                    }
                    penalty[n as usize] = p;
                    set.push((n, p));
                }
            }
            d.set_penalties(&set);
            let a = dijkstra(&grid, s, gc, Some(g), &penalty).unwrap_or(f64::INFINITY);
            let c = d.cost();
            prop_assert!((c - a).abs() <= 1e-6 * a.max(1.0) || (a.is_infinite() && c.is_infinite()), "D* Lite {c} vs Dijkstra {a}");
            prop_assert!(d.check_invariants().is_ok(), "{:?}", d.check_invariants());
            if let Some(p) = d.path() {
                prop_assert!((p.cost_m - c).abs() <= 1e-6 * c.max(1.0), "path {} vs cost {c}", p.cost_m);
                let (si0, sj0, _) = grid.decode(s);
                prop_assert_eq!(grid.cell_of(p.points[0].0, p.points[0].1), (si0, sj0));
            }
        }
    }

    #[test]
    fn threat_zones_are_every_node_a_radar_detects_at_sigma_max(
        b in bumps(),
        radars in prop::collection::vec((0.0..39.0f64, 0.0..59.0f64, 5.0..30.0f64, prop::option::of(300.0..1500.0f64)), 1..4),
    ) {
        let t = hills(40, 60, &b);
        let grid = LayeredGrid::new(&t, 2, 10.0, lim(), true);
        let det = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
        let sites: Vec<RadarSite> = radars
            .iter()
            .map(|&(r, c, agl, gate)| RadarSite::on_terrain(&t, r, c, agl).with_overrides(gate, None))
            .collect();
        let zones = threatened_nodes(&grid, &t, &det, &sites);
        // Every node tested on its own.
        let mut brute = Vec::new();
        for n in 0..grid.node_count() as NodeId {
            let (i, j, l) = grid.decode(n);
            if grid.node(i, j, l) != Some(n) {
                continue;
            }
            let (r, c, h) = grid.position(n);
            if det.metric_at_least(&t, GridPoint3 { r, c, h_asl_m: h }, None, &sites, det.eta()) {
                brute.push(n);
            }
        }
        prop_assert_eq!(zones, brute);
    }
}

#[test]
fn rrt_star_is_feasible_and_improves_with_samples() {
    let t = hills(
        80,
        120,
        &[(40.0, 60.0, 250.0, 12.0), (20.0, 30.0, 150.0, 8.0)],
    );
    let l = lim();
    let start = (40.0, 2.0, t.elevation(40.0, 2.0) + 80.0);
    let goal = (40.0, 117.0, t.elevation(40.0, 117.0) + 80.0);
    let p = RrtStarParams {
        samples: 600,
        step_m: 500.0,
        rewire_radius_m: 900.0,
        goal_radius_m: 300.0,
        ..Default::default()
    };
    let a = rrt_star(&t, &l, start, goal, &p).expect("RRT* finds a path");
    let b = rrt_star(&t, &l, start, goal, &RrtStarParams { samples: 1500, ..p })
        .expect("RRT* finds a path");
    assert!(
        b.cost_m <= a.cost_m + 1e-9,
        "cost grew: {} -> {}",
        a.cost_m,
        b.cost_m
    );
    assert_eq!(
        rrt_star(&t, &l, start, goal, &p).unwrap(),
        a,
        "seeded: reproducible"
    );
    for path in [&a, &b] {
        assert_eq!(path.points[0], start);
        let last = *path.points.last().unwrap();
        assert!(
            ((last.0 - goal.0).powi(2) + (last.1 - goal.1).powi(2)).sqrt() * 30.0 <= 300.0 + 1e-6
        );
        for w in path.points.windows(2) {
            let ((r0, c0, h0), (r1, c1, h1)) = (w[0], w[1]);
            let d = ((r1 - r0).powi(2) + (c1 - c0).powi(2)).sqrt() * t.cell_size_m();
            assert!((h1 - h0).abs() <= l.vz_max_mps * d / l.speed_mps + 1e-6);
            let agl = h1 - t.elevation(r1, c1);
            assert!(agl >= l.h_min_agl_m - 1e-6 && agl <= l.h_max_agl_m + 1e-6);
        }
    }
}

/// Every edge of `g` keeps the climb limit and the AGL band along its whole length (sampled
/// at every cell), and `g` runs from `start` to within `goal_radius_m` of `goal`.
fn assert_flyable(
    t: &Terrain,
    lim: &UavLimits,
    g: &risk_guidance::planner::baselines::GeoPath,
    start: (f64, f64, f64),
    goal: (f64, f64, f64),
    goal_radius_m: f64,
) {
    assert_eq!(g.points[0], start);
    let last = *g.points.last().unwrap();
    let to_goal = ((last.0 - goal.0).powi(2) + (last.1 - goal.1).powi(2)).sqrt() * t.cell_size_m();
    assert!(
        to_goal <= goal_radius_m + 1e-6,
        "ends {to_goal} m from the goal"
    );
    for w in g.points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let d_cells = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        assert!(
            (b.2 - a.2).abs() <= lim.vz_max_mps * d_cells * t.cell_size_m() / lim.speed_mps + 1e-6
        );
        let n = d_cells.ceil() as usize;
        for k in 0..=n {
            let f = k as f64 / n.max(1) as f64;
            let agl =
                a.2 + f * (b.2 - a.2) - t.elevation(a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
            assert!(
                agl >= lim.h_min_agl_m - 1e-6 && agl <= lim.h_max_agl_m + 1e-6,
                "agl {agl}"
            );
        }
    }
}

/// RRT* (bidirectional, climb-limited, the default parameters) finds a flyable path wherever
/// the radar-free grid search of the baselines (Theta* on the same layered grid the
/// experiments give it) finds one, in at least 90 % of the cases: random start-goal pairs at
/// least half the map's smaller side apart (80 m AGL) on every DEM of `../shared/data/dem`
/// and the embedded synthetic terrain, the paper's aircraft limits.
#[test]
fn rrt_star_finds_a_path_wherever_the_grid_search_does() {
    use rand::{Rng, SeedableRng};
    let mut terrains = vec![(
        "default (synthetic)".to_string(),
        risk_guidance::sim::Scenario::embedded_default()
            .unwrap()
            .terrain,
    )];
    if let Some(dir) = common::dem_dir() {
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "tif"))
            .collect();
        files.sort();
        for f in files {
            let t = risk_guidance::terrain::read_geotiff(&f, &Default::default()).unwrap();
            terrains.push((f.file_name().unwrap().to_string_lossy().into_owned(), t));
        }
    }
    let lim = UavLimits::default();
    let grid_params = risk_guidance::planner::RiskAstarParams::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let (mut both, mut grid_only, mut rrt_only) = (0, 0, 0);
    for (name, t) in &terrains {
        let factor = grid_params.factor_for(t.cell_size_m(), &lim);
        let grid = LayeredGrid::new(t, factor, grid_params.layer_spacing_m, lim, true);
        let (rows, cols) = (t.rows() as f64 - 1.0, t.cols() as f64 - 1.0);
        let min_sep = 0.5 * rows.min(cols);
        let mut pairs = 0;
        while pairs < 6 {
            let mut pick = || {
                (
                    rows * rng.random_range(0.05..0.95),
                    cols * rng.random_range(0.05..0.95),
                )
            };
            let (a, b) = (pick(), pick());
            if ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() < min_sep {
                continue;
            }
            pairs += 1;
            let start = (a.0, a.1, t.elevation(a.0, a.1) + 80.0);
            let goal = (b.0, b.1, t.elevation(b.0, b.1) + 80.0);
            let by_grid = theta_star(
                &grid,
                start_node(&grid, t, a.0, a.1),
                grid.cell_of(b.0, b.1),
            )
            .is_some();
            let p = RrtStarParams {
                seed: pairs as u64,
                ..Default::default()
            };
            let by_rrt = rrt_star(t, &lim, start, goal, &p);
            if let Some(g) = &by_rrt {
                assert_flyable(t, &lim, g, start, goal, p.goal_radius_m);
            }
            eprintln!(
                "{name}: ({:.0}, {:.0}) -> ({:.0}, {:.0}): grid search {}, RRT* {}",
                a.0,
                a.1,
                b.0,
                b.1,
                if by_grid { "found" } else { "none" },
                by_rrt
                    .as_ref()
                    .map_or("none".to_string(), |g| format!("{:.0} m", g.cost_m))
            );
            match (by_grid, by_rrt.is_some()) {
                (true, true) => both += 1,
                (true, false) => grid_only += 1,
                (false, true) => rrt_only += 1,
                (false, false) => {}
            }
        }
    }
    eprintln!("grid search and RRT*: {both}; grid search only: {grid_only}; RRT* only: {rrt_only}");
    let grid_found = both + grid_only;
    assert!(
        grid_found >= 10,
        "too few solvable pairs to judge ({grid_found})"
    );
    assert!(
        both as f64 >= 0.9 * grid_found as f64,
        "RRT* found {both} of the {grid_found} paths the grid search found"
    );
}

/// On the default scenario and on Big Tujunga the incremental D* Lite, after the aircraft and
/// the radars moved, finds the shortest path's cost (Dijkstra on the same penalties) as a fresh
/// search from the same state does, keeps its search when nothing moved (no expansion), and a
/// D* Lite-MPC trial replans as its radars move. (Big Tujunga seed 1 at t = 60 s once ended a repair one rounding error
/// early: 27.0 km against the true 33.2 km.)
#[test]
fn dstar_lite_repairs_on_moving_radars_match_fresh_searches() {
    use risk_guidance::kinematics::UavState;
    use risk_guidance::sim::{
        DStarReplanner, Method, Scenario, baseline_grid, radar_truth, run_method_trial, tracks_at,
    };
    let mut cases = vec![(Scenario::embedded_default().unwrap(), 3)];
    if let Some(bt) = common::real_scenario("bigtujunga.yaml") {
        cases.push((bt, 1));
    }
    for (sc, seed) in &cases {
        assert!(sc.sim.dstar_threat_penalty > 0.0);
        let truth = radar_truth(sc, *seed);
        let grid = baseline_grid(sc);
        let mut inc = DStarReplanner::new(&grid, sc, sc.start);
        let (mut reference, first) = inc
            .plan(sc, &tracks_at(sc, &truth, 0.0), sc.start, 0.0)
            .unwrap();
        assert!(first.threatened_nodes > 0, "{}: no threat zone", sc.name);
        let (mut repaired, mut fresh) = (0, 0);
        for t in [60.0, 120.0, 180.0] {
            let (r, c, h) = reference.at(sc.limits.speed_mps * 60.0);
            let state = UavState {
                r,
                c,
                psi_rad: sc.start.psi_rad,
                h_asl_m: h,
            };
            let tracks = tracks_at(sc, &truth, t);
            let (next, a) = inc.plan(sc, &tracks, state, t).unwrap();
            let (_, b) = DStarReplanner::new(&grid, sc, state)
                .plan(sc, &tracks, state, t)
                .unwrap();
            let d = inc.search();
            d.check_invariants().unwrap();
            let penalty: Vec<f64> = (0..grid.node_count() as NodeId)
                .map(|n| d.penalty(n))
                .collect();
            let goal = grid.cell_of(sc.goal.0, sc.goal.1);
            let best = dijkstra(&grid, d.start(), goal, Some(d.goal()), &penalty).unwrap();
            assert!(
                a.changed_nodes > 0,
                "{} t={t}: the zones did not move",
                sc.name
            );
            for (what, cost) in [("repair", a.cost_m), ("fresh search", b.cost_m)] {
                assert!(
                    (cost - best).abs() <= 1e-9 * best,
                    "{} t={t}: {what} {cost} m, Dijkstra {best} m",
                    sc.name
                );
            }
            repaired += a.expansions;
            fresh += b.expansions;
            reference = next;
        }
        // Not a property (a large change can cost a repair more than a new search): reported.
        println!(
            "{}: repairs {repaired} expansions, fresh searches {fresh}",
            sc.name
        );
        // The search is kept: nothing moved, nothing to repair.
        let (r, c, h) = reference.at(0.0);
        let here = UavState {
            r,
            c,
            psi_rad: sc.start.psi_rad,
            h_asl_m: h,
        };
        let tracks = tracks_at(sc, &truth, 240.0);
        inc.plan(sc, &tracks, here, 240.0).unwrap();
        let (_, again) = inc.plan(sc, &tracks, here, 240.0).unwrap();
        assert_eq!(
            (again.changed_nodes, again.expansions),
            (0, 0),
            "{}",
            sc.name
        );
    }
    let sc = &cases[0].0;
    let trial = run_method_trial(sc, 3, Method::DStarLiteMpc, &|_| {}).unwrap();
    assert!(trial.replans > 0, "D* Lite-MPC never replanned");
}
