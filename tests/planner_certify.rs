//! The planner's reference is certified between its points, repaired or rejected.
//!
//! Terrain: a plateau 800 m above two parallel corridors joined at both ends; start and goal at
//! the ends of the short (northern) one. A radar sits at the north end of a 60 m wide slot cut
//! through the plateau down to the corridor floor: through the slot it sees a 60–80 m wide
//! wedge across the northern corridor, at every altitude — the kind of window that slips
//! between checks 100 m apart. Ten slot positions. Each reference is sampled every ≤ 1 m
//! (reference LOS, `σ_max`, the planner's masking margin and threshold, ETA-interpolated time)
//! outside the start's escape radius: with the continuous check, no returned reference is
//! exposed (it is repaired — routed through the southern corridor — or rejected); without it
//! (the paper's checks at points), some references cross the wedge between checks.

use risk_guidance::certify::ContinuousCheck;
use risk_guidance::geo::Georef;
use risk_guidance::kinematics::{AltitudeModel, UavLimits, UavState};
use risk_guidance::planner::{
    PlanError, PlanRequest, ReferencePath, RiskAstarParams, plan_risk_astar,
};
use risk_guidance::radar::{DetectionModel, RadarSite, StaticForecast};
use risk_guidance::sim::Scenario;
use risk_guidance::terrain::{GridPoint3, LosMode, Terrain};

const ROWS: usize = 200;
const COLS: usize = 300;

fn terrain(slot_c: usize) -> Terrain {
    let z: Vec<f32> = (0..ROWS * COLS)
        .map(|k| {
            let (r, c) = (k / COLS, k % COLS);
            let corridor = (60..=80).contains(&r) || (140..=160).contains(&r);
            let connector = (60..=160).contains(&r) && (c <= 20 || c >= COLS - 21);
            let slot = r < 60 && (slot_c..=slot_c + 1).contains(&c);
            if corridor || connector || slot {
                100.0
            } else {
                900.0
            }
        })
        .collect();
    Terrain::new(ROWS, COLS, 30.0, z, Georef::synthetic()).unwrap()
}

/// Samples of the reference every ≤ 1 m outside `escape_m` of the start that the radar detects.
fn exposed_samples(
    t: &Terrain,
    det: &DetectionModel,
    sites: &[RadarSite],
    path: &ReferencePath,
    start: (f64, f64),
    escape_m: f64,
    hard: f64,
) -> usize {
    let oracle = t.clone().with_los_mode(LosMode::Reference);
    let s = t.cell_size_m();
    let mut n = 0;
    for w in path.points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let len = (b.r - a.r).hypot(b.c - a.c) * s;
        let k = (len.ceil() as usize).max(1);
        for q in 0..=k {
            let f = q as f64 / k as f64;
            let (r, c) = (a.r + f * (b.r - a.r), a.c + f * (b.c - a.c));
            if (r - start.0).hypot(c - start.1) * s <= escape_m {
                continue;
            }
            let p = GridPoint3 {
                r,
                c,
                h_asl_m: a.h_asl_m + f * (b.h_asl_m - a.h_asl_m),
            };
            n += (det.max_metric(&oracle, p, None, sites) >= hard) as usize;
        }
    }
    n
}

#[test]
fn references_are_certified_repaired_or_rejected() {
    let base = Scenario::embedded_default().unwrap();
    let det = base.detection;
    let lim = UavLimits::default();
    let (mut exposed_off, mut repaired, mut certified, mut rejected) = (0, 0, 0, 0);
    for k in 0..10 {
        let slot_c = 100 + 9 * k;
        let t = terrain(slot_c);
        let sites = vec![RadarSite::on_terrain(&t, 1.0, slot_c as f64 + 0.5, 15.0)];
        let fc = StaticForecast(sites.clone());
        let start = UavState {
            r: 70.0,
            c: 10.0,
            psi_rad: 0.0,
            h_asl_m: 180.0,
        };
        let req = PlanRequest {
            terrain: &t,
            detection: &det,
            limits: lim,
            start,
            start_time_s: 0.0,
            goal: (70.0, COLS as f64 - 10.0),
            goal_agl_m: 80.0,
            forecast: &fc,
            cancel: &|| false,
            altitude_model: AltitudeModel::Strict,
        };
        for check in [ContinuousCheck::Off, ContinuousCheck::On] {
            let p = RiskAstarParams {
                continuous_check: check,
                ..RiskAstarParams::default()
            };
            let pd = det.with_masking_margin(p.masking_margin_m);
            let hard = p.prune_fraction * pd.eta();
            match plan_risk_astar(&req, &p) {
                Ok(out) => {
                    let e = exposed_samples(
                        &t,
                        &pd,
                        &sites,
                        &out.path,
                        (start.r, start.c),
                        p.start_escape_m,
                        hard,
                    );
                    println!(
                        "slot {slot_c} {check:?}: {} m, {} repairs, {e} exposed samples",
                        out.path.length_m().round(),
                        out.repairs
                    );
                    if check == ContinuousCheck::On {
                        assert_eq!(e, 0, "slot {slot_c}: a certified reference is exposed");
                        certified += 1;
                        repaired += (out.repairs > 0) as usize;
                    } else {
                        exposed_off += (e > 0) as usize;
                    }
                }
                Err(e @ PlanError::Uncertified { .. }) if check == ContinuousCheck::On => {
                    println!("slot {slot_c} {check:?}: rejected: {e}");
                    rejected += 1;
                }
                Err(e) => panic!("slot {slot_c} {check:?}: {e}"),
            }
        }
    }
    println!(
        "point checks: {exposed_off}/10 exposed; continuous: {certified} certified ({repaired} after repairs), {rejected} rejected"
    );
    assert!(
        exposed_off > 0,
        "no reference slipped through the point checks: no teeth"
    );
    assert!(repaired > 0, "no reference needed a repair");
    assert!(certified > 0);
}
