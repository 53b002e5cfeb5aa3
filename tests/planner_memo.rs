//! The flyable search's memo of edge terrain bounds (`RiskAstarParams::memo_max_pieces`) is a
//! pure speed-up: with it, without it (`0`, every piece recomputed: the exact reference path)
//! and with a memo too small for the search (new pieces past the cap computed into a scratch
//! buffer) Risk-A* returns the same plan — cost, searched nodes, expansions, radar tests,
//! repairs and every point of the resampled reference — on the embedded default, on every real
//! DEM scenario of `config/scenarios` (strict model) and from states along each route (later
//! starts: other radar positions, other cells expanded first).

mod common;

use risk_guidance::planner::RiskAstarParams;
use risk_guidance::sim::{Scenario, plan_from, radar_truth, tracks_at};

fn assert_same_plans(name: &str, sc: &Scenario) {
    let truth = radar_truth(sc, 3);
    let first = plan_from(sc, &tracks_at(sc, &truth, 0.0), sc.start, 0.0)
        .unwrap_or_else(|e| panic!("{name}: no plan from the start: {e}"));
    assert!(
        first.flyable,
        "{name}: the strict model plans flyable references"
    );
    // The start, and two states on the first reference (a third and two thirds along).
    let mut starts = vec![(sc.start, 0.0)];
    for frac in [0.33, 0.66] {
        let p = first.path.points[(first.path.points.len() as f64 * frac) as usize];
        let mut st = sc.start;
        (st.r, st.c, st.h_asl_m) = (p.r, p.c, p.h_asl_m);
        starts.push((st, p.eta_s));
    }
    let mut planned = 0;
    for (state, t) in starts {
        let tracks = tracks_at(sc, &truth, t);
        let with = |memo_max_pieces: usize| {
            let mut s = sc.clone();
            s.planner = RiskAstarParams {
                memo_max_pieces,
                ..sc.planner
            };
            plan_from(&s, &tracks, state, t)
        };
        let full = with(RiskAstarParams::default().memo_max_pieces);
        for cap in [0, 5_000] {
            match (&full, &with(cap)) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a.cost, b.cost, "{name} t={t}: cost (cap {cap})");
                    assert_eq!(a.nodes, b.nodes, "{name} t={t}: nodes (cap {cap})");
                    assert_eq!(a.expansions, b.expansions, "{name} t={t}: expansions");
                    assert_eq!(a.radar_tests, b.radar_tests, "{name} t={t}: radar tests");
                    assert_eq!(a.repairs, b.repairs, "{name} t={t}: repairs");
                    assert_eq!(a.path.points, b.path.points, "{name} t={t}: reference");
                }
                (Err(a), Err(b)) => assert_eq!(a, b, "{name} t={t}: errors (cap {cap})"),
                (a, b) => panic!(
                    "{name} t={t}: memo {:?} vs cap {cap} {:?}",
                    a.as_ref().map(|o| o.cost),
                    b.as_ref().map(|o| o.cost)
                ),
            }
        }
        planned += full.is_ok() as usize;
    }
    assert!(
        planned >= 2,
        "{name}: only {planned} of 3 states had a plan"
    );
}

#[test]
fn the_edge_bounds_memo_changes_no_plan_on_the_default_scenario() {
    let sc = Scenario::embedded_default().unwrap();
    assert_same_plans("default", &sc);
}

#[test]
fn the_edge_bounds_memo_changes_no_plan_on_real_terrain() {
    for file in ["bigtujunga.yaml", "baja.yaml"] {
        let Some(sc) = common::real_scenario(file) else {
            return;
        };
        assert_same_plans(file, &sc);
    }
}
