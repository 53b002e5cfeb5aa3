//! Pre-screens a scenario's radar layout against the geometry-only route the baselines fly:
//! the radar-free Theta* reference (at its planned altitudes, on its schedule at the planned
//! speed) and the straight line at 80 m AGL, scored every 50 m against each seed's radar truth
//! with the library's detection model. Per seed: LOS-visible time inside the range gate, time
//! detectable at σ_max (any aspect), time detected at the route's own heading (σ(α)), and the
//! closest range with LOS; then the share of seeds whose Theta* route is detected.
//! `cargo run --release --example screen_layout -- SCENARIO.yaml [seeds]`
//! With `candidates [step_m]` instead of seeds: ranks static radar positions on a grid by the
//! Theta* route's LOS-visible time between the σ_front detection range and the range gate
//! (LOS there can be survived by aspect), excluding positions that see the route closer.
use risk_guidance::geo::MapPoint;
use risk_guidance::radar::RadarSite;
use risk_guidance::rcs::aspect_angle;
use risk_guidance::sim::{Method, Scenario, radar_truth, reference_for};
use risk_guidance::terrain::GridPoint3;
use std::path::Path;

/// `(r, c, h_asl, heading)` every `step_m` along a polyline of `(r, c, h_asl)` points.
fn resample(sc: &Scenario, pts: &[(f64, f64, f64)], step_m: f64) -> Vec<(f64, f64, f64, f64)> {
    let s = sc.terrain.cell_size_m();
    let mut out = Vec::new();
    for w in pts.windows(2) {
        let ((r0, c0, h0), (r1, c1, h1)) = (w[0], w[1]);
        let d = (r1 - r0).hypot(c1 - c0) * s;
        let n = (d / step_m).ceil().max(1.0) as usize;
        let psi = (r1 - r0).atan2(c1 - c0);
        for k in 0..n {
            let f = k as f64 / n as f64;
            out.push((
                r0 + f * (r1 - r0),
                c0 + f * (c1 - c0),
                h0 + f * (h1 - h0),
                psi,
            ));
        }
    }
    out
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = Scenario::load(Path::new(&a[1]), None, None).expect("scenario");
    let det = &sc.detection;
    let (s, v, step) = (sc.terrain.cell_size_m(), sc.limits.speed_mps, 50.0);
    let theta = reference_for(Method::ThetaStarMpc, &sc, &[], sc.start, 0.0, 1)
        .expect("Theta*")
        .0;
    let theta_pts: Vec<_> = theta.points.iter().map(|p| (p.r, p.c, p.h_asl_m)).collect();
    let route = resample(&sc, &theta_pts, step);
    let g = sc.terrain.geometry();
    let site_at = |p: MapPoint, agl: f64| {
        let q = g.to_grid(p);
        RadarSite::on_terrain(&sc.terrain, q.r, q.c, agl)
    };
    let los = |site: &RadarSite, (r, c, h, _): (f64, f64, f64, f64)| {
        sc.terrain.line_of_sight(
            GridPoint3 {
                r: site.r,
                c: site.c,
                h_asl_m: site.antenna_asl_m,
            },
            GridPoint3 { r, c, h_asl_m: h },
            det.los_clearance_m,
        )
    };
    let metric = |site: &RadarSite, (r, c, _, psi): (f64, f64, f64, f64), sigma: Option<f64>| {
        let range = (r - site.r).hypot(c - site.c) * s;
        let (gate, k) = det.gate_and_constant(site);
        let sig = sigma.unwrap_or_else(|| det.rcs.sigma(aspect_angle(r, c, psi, site.r, site.c)));
        (range, range <= gate, k * sig / range.max(1.0).powi(4))
    };
    println!(
        "{}: Theta* route {:.1} km, {} points every {step} m",
        sc.name,
        theta.length_m() / 1e3,
        route.len()
    );
    if a.get(2).is_some_and(|x| x == "candidates") {
        let grid_step: f64 = a.get(3).and_then(|x| x.parse().ok()).unwrap_or(4000.0);
        let near_m =
            det.equation.r_max_m * (det.rcs.sigma_front_m2 / det.equation.sigma_ref_m2).powf(0.25);
        let (w, h) = g.extent_m();
        let mut found = Vec::new();
        let mut y = grid_step / 2.0;
        while y < h {
            let mut x = grid_step / 2.0;
            while x < w {
                let site = site_at(MapPoint { x_m: x, y_m: y }, 15.0);
                let (mut far, mut near) = (0usize, 0usize);
                for &p in &route {
                    let (range, in_gate, _) = metric(&site, p, None);
                    if in_gate && los(&site, p) {
                        if range < near_m { near += 1 } else { far += 1 }
                    }
                }
                if near == 0 && far > 0 {
                    found.push((far, x, y));
                }
                x += grid_step;
            }
            y += grid_step;
        }
        found.sort_by_key(|p| std::cmp::Reverse(p.0));
        println!(
            "static radar positions seeing the route only beyond {:.1} km (the sigma_front detection range):",
            near_m / 1e3
        );
        for (far, x, y) in found.iter().take(25) {
            println!(
                "  x {x:.0} m, y {y:.0} m: LOS-visible {:.1} s",
                *far as f64 * step / v
            );
        }
        return;
    }
    let seeds: u64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(10);
    let straight = {
        let (r0, c0, r1, c1) = (sc.start.r, sc.start.c, sc.goal.0, sc.goal.1);
        let n = 400;
        let pts: Vec<_> = (0..=n)
            .map(|k| {
                let f = k as f64 / n as f64;
                let (r, c) = (r0 + f * (r1 - r0), c0 + f * (c1 - c0));
                (r, c, sc.terrain.elevation(r, c) + 80.0)
            })
            .collect();
        resample(&sc, &pts, step)
    };
    let mut detected_routes = 0;
    for seed in 1..=seeds {
        let truth = radar_truth(&sc, seed);
        for (label, pts) in [("Theta*", &route), ("straight", &straight)] {
            let (mut los_s, mut max_s, mut det_s, mut closest) = (0.0, 0.0, 0.0, f64::INFINITY);
            for (k, &p) in pts.iter().enumerate() {
                let t = k as f64 * step / v;
                let (mut l, mut dm, mut da) = (false, false, false);
                for (tr, spec) in truth.iter().zip(&sc.radars) {
                    let site = site_at(tr.state_at(t).0, spec.antenna_agl_m);
                    let (range, in_gate, m_max) = metric(&site, p, Some(det.rcs.sigma_max()));
                    if !in_gate || !los(&site, p) {
                        continue;
                    }
                    l = true;
                    closest = f64::min(closest, range);
                    dm |= m_max >= det.eta();
                    da |= metric(&site, p, None).2 >= det.eta();
                }
                let dt = step / v;
                los_s += dt * l as u8 as f64;
                max_s += dt * dm as u8 as f64;
                det_s += dt * da as u8 as f64;
            }
            if label == "Theta*" && det_s > 0.0 {
                detected_routes += 1;
            }
            println!(
                "seed {seed} {label}: LOS-visible {los_s:.1} s, detectable at sigma_max {max_s:.1} s, \
                 detected at its heading {det_s:.1} s, closest LOS {:.1} km",
                closest / 1e3
            );
        }
    }
    println!(
        "{}: Theta* route detected in {detected_routes}/{seeds} seeds",
        sc.name
    );
}
