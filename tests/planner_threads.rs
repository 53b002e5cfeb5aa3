//! Risk-A* with many radars plans the same reference at any thread count.
//!
//! With at least 8 radar sites each point's radar tests are split over two rayon tasks
//! (`src/planner/split.rs`; the split's values are checked against the whole test there). Here
//! the embedded default scenario (clip, the paper's search) with its 3 radars and 12 static
//! radars along the north and south edges is planned in a pool of one thread and in pools of two
//! and four: the references, expansion counts and radar-test counts must be identical.

use risk_guidance::geo::MapPoint;
use risk_guidance::kinematics::AltitudeModel;
use risk_guidance::radar::RadarTrack;
use risk_guidance::sim::{Scenario, lattice_tracks, plan_from, radar_truth, tracks_at};

fn belts(sc: &Scenario, extra: usize) -> Vec<RadarTrack> {
    let mut tracks = tracks_at(sc, &radar_truth(sc, 1), 0.0);
    let (xm, ym) = sc.terrain.geometry().extent_m();
    let template = lattice_tracks(sc, 1, 0.0).remove(0);
    let per_side = extra.div_ceil(2);
    for k in 0..extra {
        tracks.push(RadarTrack {
            position: MapPoint {
                x_m: xm * (0.03 + 0.94 * ((k / 2) as f64 + 0.5) / per_side as f64),
                y_m: if k % 2 == 0 { 0.03 * ym } else { 0.97 * ym },
            },
            ..template.clone()
        });
    }
    tracks
}

#[test]
fn many_radar_plans_are_identical_at_one_two_and_four_threads() {
    let mut sc = Scenario::embedded_default().unwrap();
    sc.sim.altitude_model = AltitudeModel::Clip;
    let tracks = belts(&sc, 12);
    assert_eq!(tracks.len(), 15);
    let plan_in = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool
            .install(|| plan_from(&sc, &tracks, sc.start, 0.0))
            .expect("a plan around the belts");
        (format!("{:?}", o.path.points), o.expansions, o.radar_tests)
    };
    let one = plan_in(1);
    assert!(one.1 > 1000, "a real search: {} expansions", one.1);
    for threads in [2, 4] {
        let other = plan_in(threads);
        assert_eq!(other.1, one.1, "expansions with {threads} threads");
        assert_eq!(other.2, one.2, "radar tests with {threads} threads");
        assert!(
            other.0 == one.0,
            "the reference differs with {threads} threads"
        );
    }
}
