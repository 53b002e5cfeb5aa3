//! Scenario design helper: for a scenario, tries goal candidates on a grid and prints those
//! whose straight line from the start is detected while Risk-A* finds a masked route.
//! `cargo run --release --example design -- SCENARIO.yaml [step_m]`
use risk_guidance::geo::MapPoint;
use risk_guidance::sim::{Scenario, plan_from, radar_truth, straight_line_metrics, tracks_at};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let base = Scenario::load(std::path::Path::new(&a[1]), None, None).expect("scenario");
    let step: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(3000.0);
    let scan_start = a.get(3).is_some_and(|s| s == "start");
    let g = *base.terrain.geometry();
    let (w, h) = g.extent_m();
    let truth = radar_truth(&base, 1);
    let tracks = tracks_at(&base, &truth, 0.0);
    let mut y = step / 2.0;
    while y < h {
        let mut x = step / 2.0;
        while x < w {
            let mut sc = base.clone();
            let p = g.to_grid(MapPoint { x_m: x, y_m: y });
            if scan_start {
                sc.start.r = p.r;
                sc.start.c = p.c;
                sc.start.h_asl_m = sc.terrain.elevation(p.r, p.c) + 80.0;
            } else {
                sc.goal = (p.r, p.c);
            }
            let d = ((sc.goal.0 - sc.start.r).powi(2) + (sc.goal.1 - sc.start.c).powi(2)).sqrt()
                * g.cell_size_m;
            if d > 0.4 * w.max(h) {
                let m = straight_line_metrics(&sc, 1, 80.0);
                if m.exposure_time_s > 0.0 {
                    sc.planner.max_time_s = 20.0;
                    match plan_from(&sc, &tracks, sc.start, 0.0) {
                        Ok(o) => println!(
                            "point {x:.0},{y:.0}: dist {d:.0} straight exposure {:.1}s | plan {:.0} m min margin {:.0} ({:.1}s)",
                            m.exposure_time_s,
                            o.path.length_m(),
                            o.path.min_margin(),
                            o.planning_time_s
                        ),
                        Err(e) => println!("point {x:.0},{y:.0}: plan failed {e}"),
                    }
                }
            }
            x += step;
        }
        y += step;
    }
}
