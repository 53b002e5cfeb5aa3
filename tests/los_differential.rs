//! Differential test of the fast LOS against the reference sampled LOS (MODEL §1): zero
//! disagreements over seeded random radar/target pairs on every real DEM and on the synthetic
//! default, including rays placed on the visibility boundary by bisection; and the probed LOS
//! (`Terrain::line_of_sight_probed`) with carried-over, random and neighbouring-ray probes.
//!
//! CI runs 20,000 pairs per terrain; the full run is
//! `RISK_GUIDANCE_LOS_PAIRS=1000000 cargo test --release --test los_differential -- --nocapture`.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use risk_guidance::sim::Scenario;
use risk_guidance::terrain::{GridPoint3, NodataPolicy, Terrain, read_geotiff};

fn pairs() -> usize {
    std::env::var("RISK_GUIDANCE_LOS_PAIRS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000)
}

fn check(name: &str, t: &Terrain, seed: u64) {
    let n = pairs();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (rows, cols) = (t.rows() as f64, t.cols() as f64);
    let reach = 45_000.0 / t.cell_size_m();
    let (mut visible, mut boundary, mut disagree) = (0usize, 0usize, Vec::new());
    let (mut carried, mut probed_blocked) = (0u32, 0usize);
    for k in 0..n {
        let rr = rng.random_range(0.0..rows - 1.0);
        let rc = rng.random_range(0.0..cols - 1.0);
        let radar = GridPoint3 {
            r: rr,
            c: rc,
            h_asl_m: t.elevation(rr, rc) + rng.random_range(2.0..60.0),
        };
        let ang: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let d = rng.random_range(0.0..reach);
        let tr = (rr + d * ang.sin()).clamp(0.0, rows - 1.0);
        let tc = (rc + d * ang.cos()).clamp(0.0, cols - 1.0);
        let ground = t.elevation(tr, tc);
        let clearance = [0.0, 0.0, 15.0, -15.0][k % 4];
        let mut h = ground + rng.random_range(-20.0..400.0);
        if k % 10 == 0 {
            // Bisect the target height onto the visibility boundary, then probe just around it.
            let (mut lo, mut hi) = (ground - 50.0, t.max_elevation_m() + 500.0);
            let at = |h: f64| {
                t.line_of_sight_reference(
                    radar,
                    GridPoint3 {
                        r: tr,
                        c: tc,
                        h_asl_m: h,
                    },
                    clearance,
                )
            };
            if !at(lo) && at(hi) {
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if at(mid) { hi = mid } else { lo = mid }
                }
                h = if k % 20 == 0 { lo } else { hi };
                boundary += 1;
            }
        }
        let target = GridPoint3 {
            r: tr,
            c: tc,
            h_asl_m: h,
        };
        let a = t.line_of_sight_reference(radar, target, clearance);
        let b = t.line_of_sight_fast(radar, target, clearance);
        visible += a as usize;
        if a != b {
            disagree.push((radar, target, clearance, a, b));
        }
        // The probed LOS: with the probe carried from the previous pair, with a random probe,
        // and for a neighbouring target of the same radar with this ray's probe (the
        // planner's use: nearby rays masked by the same terrain).
        let mut random = rng.random_range(0..3000u32);
        for probe in [&mut carried, &mut random] {
            let p = t.line_of_sight_probed(radar, target, clearance, probe);
            if p != a {
                disagree.push((radar, target, clearance, a, p));
            }
        }
        let near = GridPoint3 {
            r: (tr + rng.random_range(-2.0..2.0)).clamp(0.0, rows - 1.0),
            c: (tc + rng.random_range(-2.0..2.0)).clamp(0.0, cols - 1.0),
            h_asl_m: h + rng.random_range(-10.0..10.0),
        };
        let had_probe = carried != 0;
        let want = t.line_of_sight_reference(radar, near, clearance);
        let got = t.line_of_sight_probed(radar, near, clearance, &mut carried);
        probed_blocked += (had_probe && !want) as usize;
        if got != want {
            disagree.push((radar, near, clearance, want, got));
        }
    }
    println!(
        "{name}: {n} pairs, {visible} visible, {boundary} on the boundary, {probed_blocked} \
         probed neighbours blocked, {} disagreements",
        disagree.len()
    );
    assert!(
        probed_blocked > n / 20,
        "{name}: only {probed_blocked} blocked neighbours with a probe"
    );
    assert!(
        disagree.is_empty(),
        "{name}: {} disagreements, first {:?}",
        disagree.len(),
        disagree[0]
    );
    // Not vacuous: both outcomes occur often.
    assert!(
        visible > n / 20 && visible < n - n / 20,
        "{name}: {visible} of {n} visible"
    );
}

#[test]
fn fast_los_equals_reference_on_the_synthetic_default() {
    let sc = Scenario::embedded_default().unwrap();
    check("synthetic default", &sc.terrain, 1);
}

#[test]
fn fast_los_equals_reference_on_every_real_dem() {
    let Some(dir) = common::dem_dir() else { return };
    for (k, f) in [
        "srtm_bigtujunga30m_utm11.tif",
        "baja_sspm_aster30m.tif",
        "qinling_foping_aster30m.tif",
        "rmnp-dem.tif",
    ]
    .iter()
    .enumerate()
    {
        let t = read_geotiff(&dir.join(f), &NodataPolicy::default()).unwrap();
        check(f, &t, 100 + k as u64);
    }
}

#[test]
fn fast_los_equals_reference_on_rough_random_terrain() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (rows, cols) = (300, 400);
    let z: Vec<f32> = (0..rows * cols)
        .map(|_| rng.random_range(0.0..300.0))
        .collect();
    let t = Terrain::new(rows, cols, 30.0, z, risk_guidance::geo::Georef::synthetic()).unwrap();
    check("white-noise terrain", &t, 2);
}
