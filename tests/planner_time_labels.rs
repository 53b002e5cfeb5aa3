//! Time labels: a route that is open only later than the earliest arrival.
//!
//! Terrain: a plateau 800 m above a 3.3 km basin (the start) and a corridor 600 m wide that
//! leaves its south-east corner eastwards (the goal, 3 km along it). A radar at the corridor's far end looks down
//! its whole length until `LEAVE_S`, then drives south into a side canyon at 40 m/s, where the
//! canyon walls mask the corridor. The basin is hidden from it everywhere but in the corridor's
//! line. Flown directly, the aircraft enters the corridor after ~16 s, long before the radar
//! has left: the only detection-free routes hold in the basin first. A search that keeps the
//! first arrival at each state (the paper's A*) cannot arrive later; the fallback search with
//! time labels must, and its reference must be detection-free at every metre at its ETAs.

use risk_guidance::geo::Georef;
use risk_guidance::kinematics::{AltitudeModel, UavLimits, UavState};
use risk_guidance::planner::{PlanError, PlanRequest, RiskAstarParams, plan_risk_astar};
use risk_guidance::radar::{Forecast, RadarSite};
use risk_guidance::sim::Scenario;
use risk_guidance::terrain::{GridPoint3, LosMode, Terrain};

const ROWS: usize = 300;
const COLS: usize = 400;
/// When the radar starts to leave [s].
const LEAVE_S: f64 = 40.0;
/// Its speed [m/s].
const RADAR_SPEED: f64 = 40.0;
/// Its start (r, c) [cells].
const RADAR_RC: (f64, f64) = (120.0, 330.0);

fn terrain() -> Terrain {
    let z: Vec<f32> = (0..ROWS * COLS)
        .map(|k| {
            let (r, c) = (k / COLS, k % COLS);
            let basin = (20..=130).contains(&r) && (20..=130).contains(&c);
            let corridor = (110..=130).contains(&r) && (130..=335).contains(&c);
            let canyon = (110..=290).contains(&r) && (325..=335).contains(&c);
            if basin || corridor || canyon {
                100.0
            } else {
                900.0
            }
        })
        .collect();
    Terrain::new(ROWS, COLS, 30.0, z, Georef::synthetic()).unwrap()
}

/// The radar: at the corridor's end until `LEAVE_S`, then south down the canyon.
struct Leaving {
    terrain: Terrain,
}

impl Forecast for Leaving {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        let moved_cells = (t_s - LEAVE_S).max(0.0) * RADAR_SPEED / self.terrain.cell_size_m();
        let r = (RADAR_RC.0 + moved_cells).min(285.0);
        out.push(RadarSite::on_terrain(&self.terrain, r, RADAR_RC.1, 15.0));
    }

    fn speed_bound_m_s(&self, _index: usize) -> f64 {
        RADAR_SPEED
    }

    fn uncertainty_growth_m_s(&self, _index: usize) -> f64 {
        0.0
    }
}

#[test]
fn a_route_open_only_later_is_found_with_time_labels_and_is_detection_free() {
    let det = Scenario::embedded_default().unwrap().detection;
    let t = terrain();
    let fc = Leaving { terrain: t.clone() };
    let start = UavState {
        r: 40.0,
        c: 50.0,
        psi_rad: 0.0,
        h_asl_m: 180.0,
    };
    let req = PlanRequest {
        terrain: &t,
        detection: &det,
        limits: UavLimits::default(),
        start,
        start_time_s: 0.0,
        goal: (120.0, 230.0),
        goal_agl_m: 80.0,
        forecast: &fc,
        cancel: &|| false,
        altitude_model: AltitudeModel::Strict,
    };
    let single = RiskAstarParams {
        fallback_time_labels: 1,
        ..RiskAstarParams::default()
    };
    match plan_risk_astar(&req, &single) {
        Err(e @ PlanError::NoValidPath { .. }) => println!("first arrival only: {e}"),
        other => panic!("the first-arrival search should find no path: {other:?}"),
    }
    let p = RiskAstarParams::default();
    assert!(p.fallback_time_labels > 1);
    let out = plan_risk_astar(&req, &p).expect("the time-labelled search finds the late route");
    // Every metre of the reference at its ETA, with the reference LOS, σ_max and the model's
    // threshold (the planner's own margin 0 certificate), outside the start's escape radius.
    let oracle = t.clone().with_los_mode(LosMode::Reference);
    let s = t.cell_size_m();
    let mut sites = Vec::new();
    let (mut exposed, mut samples) = (0, 0);
    let mut corridor_entry_s = f64::INFINITY;
    for w in out.path.points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let len = (b.r - a.r).hypot(b.c - a.c) * s;
        let k = (len.ceil() as usize).max(1);
        for q in 0..=k {
            let f = q as f64 / k as f64;
            let (r, c) = (a.r + f * (b.r - a.r), a.c + f * (b.c - a.c));
            let eta = a.eta_s + f * (b.eta_s - a.eta_s);
            if c > 131.0 {
                corridor_entry_s = corridor_entry_s.min(eta);
            }
            if (r - start.r).hypot(c - start.c) * s <= p.start_escape_m {
                continue;
            }
            fc.sites_at(eta, &mut sites);
            let pt = GridPoint3 {
                r,
                c,
                h_asl_m: a.h_asl_m + f * (b.h_asl_m - a.h_asl_m),
            };
            samples += 1;
            exposed += (det.max_metric(&oracle, pt, None, &sites) >= det.eta()) as usize;
        }
    }
    println!(
        "time-labelled reference: {:.0} m, {} expansions, corridor entered at ETA {corridor_entry_s:.1} s, {exposed} of {samples} samples exposed",
        out.path.length_m(),
        out.expansions
    );
    assert_eq!(exposed, 0, "the reference is exposed");
    assert!(
        corridor_entry_s > LEAVE_S,
        "entered the corridor at {corridor_entry_s:.1} s, before the radar left"
    );
}
