//! Differential test of the continuous certification (`certify`) against dense sampling:
//! on every real DEM, the synthetic default and white noise, seeded random path pieces (arcs
//! of 1–400 m at any heading rate and climb rate, both integrations, radars moving at up to
//! 15 m/s, with and without the heading-dependent RCS, `hard_fraction` 1 and 0.5, LOS
//! clearance 0 and the MPC's −15 m masking margin), many of them placed on the visibility
//! boundary, 40 % with track uncertainty (the radar anywhere within 0–150 m of the forecast,
//! growing at up to 10 m/s over ages of up to 25 s). Every piece is evaluated every ≤ 1 m of its path with the
//! *reference* LOS and the forecast's radar positions at that instant (with uncertainty: 25
//! positions per radar — the forecast, 16 on the uncertainty circle, 8 on the half circle —
//! with the fast LOS, itself proven equal to the reference): zero certified pieces may be
//! exposed. The test also shows it has teeth: pieces whose two ends are clear but whose
//! dense samples are exposed occur, and the certifier accepts none of them.
//!
//! CI runs 10,000 pieces per terrain; the full run is
//! `RISK_GUIDANCE_CERT_PIECES=100000 cargo test --release --test certify_differential -- --nocapture`.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use risk_guidance::certify::{Certifier, PathPiece};
use risk_guidance::kinematics::{Integration, UavState, advance_horizontal};
use risk_guidance::radar::{DetectionModel, Forecast, RadarSite, UncertainCover};
use risk_guidance::sim::Scenario;
use risk_guidance::terrain::{GridPoint3, LosMode, NodataPolicy, Terrain, read_geotiff};

fn pieces() -> usize {
    std::env::var("RISK_GUIDANCE_CERT_PIECES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000)
}

/// Radars driving at constant grid velocity, antennas a constant height above the terrain,
/// each known to within `rho0 + rho_rate · |t − t_ref|` metres (track uncertainty).
struct Linear<'a> {
    terrain: &'a Terrain,
    start: Vec<(f64, f64, f64)>,
    vel_cells_s: Vec<(f64, f64)>,
    rho0: Vec<f64>,
    rho_rate: Vec<f64>,
    t_ref: f64,
}

impl Linear<'_> {
    /// Radar `i`'s candidate true positions at `t`: the forecast position and, with uncertainty,
    /// 16 points on the circle of radius ρ and 8 on that of radius ρ/2 around it.
    fn candidates(&self, i: usize, t: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        let mut nominal = Vec::new();
        self.sites_at(t, &mut nominal);
        let s = nominal[i];
        out.push(s);
        let rho = self.uncertainty_m(i, t) / self.terrain.cell_size_m();
        if rho > 0.0 {
            let ant = self.start[i].2;
            for (n, f) in [(16, 1.0), (8, 0.5)] {
                for k in 0..n {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    out.push(RadarSite::on_terrain(
                        self.terrain,
                        s.r + f * rho * a.sin(),
                        s.c + f * rho * a.cos(),
                        ant,
                    ));
                }
            }
        }
    }
}

impl Forecast for Linear<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        let (rmax, cmax) = (
            (self.terrain.rows() - 1) as f64,
            (self.terrain.cols() - 1) as f64,
        );
        for (&(r, c, ant), &(vr, vc)) in self.start.iter().zip(&self.vel_cells_s) {
            let (r, c) = (
                (r + vr * t_s).clamp(0.0, rmax),
                (c + vc * t_s).clamp(0.0, cmax),
            );
            out.push(RadarSite::on_terrain(self.terrain, r, c, ant));
        }
    }
    fn speed_bound_m_s(&self, i: usize) -> f64 {
        let (vr, vc) = self.vel_cells_s[i];
        vr.hypot(vc) * self.terrain.cell_size_m() * (1.0 + 1e-9)
    }
    fn uncertainty_m(&self, i: usize, t_s: f64) -> f64 {
        self.rho0[i] + self.rho_rate[i] * (t_s - self.t_ref).abs()
    }
    fn uncertainty_growth_m_s(&self, i: usize) -> f64 {
        self.rho_rate[i]
    }
}

#[derive(Default, Debug, Clone, Copy)]
struct Tally {
    pieces: usize,
    certified: usize,
    exposed: usize,
    unsound: usize,
    ends_clear_but_exposed: usize,
    on_boundary: usize,
    /// Pieces with track uncertainty (their radars checked at 25 positions each).
    uncertain: usize,
    /// Of those, certified.
    uncertain_certified: usize,
    /// Of those, clear under dense sampling at every candidate position.
    uncertain_clear: usize,
    /// Clear under dense sampling but not certified (the price of a sound bound).
    clear_uncertified: usize,
    /// Uncertain pieces certified through the 7-disc cover, and of those certified.
    covered: usize,
    covered_certified: usize,
}

impl Tally {
    fn add(mut self, o: Tally) -> Tally {
        self.pieces += o.pieces;
        self.certified += o.certified;
        self.exposed += o.exposed;
        self.unsound += o.unsound;
        self.ends_clear_but_exposed += o.ends_clear_but_exposed;
        self.on_boundary += o.on_boundary;
        self.uncertain += o.uncertain;
        self.uncertain_certified += o.uncertain_certified;
        self.uncertain_clear += o.uncertain_clear;
        self.clear_uncertified += o.clear_uncertified;
        self.covered += o.covered;
        self.covered_certified += o.covered_certified;
        self
    }
}

fn one_piece(t: &Terrain, oracle: &Terrain, det0: &DetectionModel, seed: u64) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = t.cell_size_m();
    let (rows, cols) = (t.rows() as f64, t.cols() as f64);
    let speed = [600.0 / 3.6, 800.0 / 3.6][rng.random_range(0..2)];
    let omega_max = 25f64.to_radians();
    let det = if rng.random_bool(0.5) {
        *det0
    } else {
        det0.with_masking_margin(15.0)
    };
    let hard = det.eta() * [1.0, 0.5][rng.random_range(0..2)];
    let integration = [Integration::Arc, Integration::Euler][rng.random_range(0..2)];
    let heading_aware = rng.random_bool(0.7);
    // Aircraft pose and one or two radars 0.5–36 km away.
    let r0 = rng.random_range(0.0..rows - 1.0);
    let c0 = rng.random_range(0.0..cols - 1.0);
    let psi = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let n_radars = rng.random_range(1..=2);
    let mut start = Vec::new();
    let mut vel = Vec::new();
    for _ in 0..n_radars {
        let ang: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let d = rng.random_range(500.0..36_000.0) / cell;
        let rr = (r0 + d * ang.sin()).clamp(0.0, rows - 1.0);
        let rc = (c0 + d * ang.cos()).clamp(0.0, cols - 1.0);
        start.push((rr, rc, rng.random_range(5.0..30.0)));
        let (va, vs) = (
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.0..15.0),
        );
        vel.push((vs * va.sin() / cell, vs * va.cos() / cell));
    }
    let t_origin = rng.random_range(0.0..100.0);
    // Track uncertainty for 40 % of the pieces: 0–150 m, growing at up to 10 m/s.
    let uncertain = rng.random_bool(0.4);
    let (rho0, rho_rate): (Vec<f64>, Vec<f64>) = (0..n_radars)
        .map(|_| {
            if uncertain {
                (rng.random_range(0.0..150.0), rng.random_range(0.0..10.0))
            } else {
                (0.0, 0.0)
            }
        })
        .unzip();
    let forecast = Linear {
        terrain: t,
        start,
        vel_cells_s: vel,
        rho0,
        rho_rate,
        t_ref: t_origin + rng.random_range(-20.0..5.0),
    };
    let mut sites = Vec::new();
    forecast.sites_at(t_origin, &mut sites);
    // Altitude: often on the first radar's visibility boundary at the start, else random.
    let ground = t.elevation(r0, c0);
    let mut tally = Tally {
        pieces: 1,
        ..Tally::default()
    };
    let mut h0 = ground + rng.random_range(10.0..250.0);
    if rng.random_bool(0.6) {
        let s = sites[0];
        let radar = GridPoint3 {
            r: s.r,
            c: s.c,
            h_asl_m: s.antenna_asl_m,
        };
        let at = |h: f64| {
            t.line_of_sight(
                radar,
                GridPoint3 {
                    r: r0,
                    c: c0,
                    h_asl_m: h,
                },
                det.los_clearance_m,
            )
        };
        let (mut lo, mut hi) = (ground, t.max_elevation_m() + 800.0);
        if !at(lo) && at(hi) {
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if at(mid) { hi = mid } else { lo = mid }
            }
            h0 = (hi + rng.random_range(-60.0..10.0)).max(ground + 1.0);
            tally.on_boundary = 1;
        }
    }
    // Mostly the MPC's sub-step pieces (≤ 100 m), some as long as a planner edge and more.
    let len_m = if rng.random_bool(0.8) {
        rng.random_range(1.0..120.0)
    } else {
        rng.random_range(120.0..400.0)
    };
    let duration = len_m / speed;
    let tau0 = rng.random_range(0.0..2.5);
    let omega = rng.random_range(-omega_max..omega_max);
    let vz = rng.random_range(-8.0..8.0);
    let origin = UavState {
        r: r0,
        c: c0,
        psi_rad: psi,
        h_asl_m: h0,
    };
    let piece = PathPiece {
        origin,
        omega_rad_s: omega,
        tau0_s: tau0,
        tau1_s: tau0 + duration,
        h0_asl_m: h0,
        h1_asl_m: h0 + vz * duration,
        t_origin_s: t_origin,
    };
    // Half the uncertain pieces are certified through the 7-disc cover the MPC uses
    // (`UncertainCover`): its seven sites, each with half the radius, must all be clear.
    let use_cover = uncertain && rng.random_bool(0.5);
    let cover = UncertainCover::new(&forecast, t, t_origin + tau0);
    let by: &dyn Forecast = if use_cover { &cover } else { &forecast };
    let cert = Certifier {
        terrain: t,
        det: &det,
        forecast: by,
        hard,
        speed_mps: speed,
        integration,
        heading_aware,
        min_interval_s: 0.25 / speed,
    };
    let speed_px = speed / cell;
    let pose = |tau: f64| {
        let (r, c, p) = advance_horizontal(&origin, omega, speed_px, tau, integration);
        let f = (tau - tau0) / duration;
        (r, c, p, h0 + f * vz * duration)
    };
    let mut s0 = Vec::new();
    let mut s1 = Vec::new();
    by.sites_at(t_origin + tau0, &mut s0);
    by.sites_at(t_origin + tau0 + duration, &mut s1);
    let certified = cert.certify_piece(&piece, &s0, &s1).is_ok();
    tally.covered = use_cover as usize;
    tally.covered_certified = (use_cover && certified) as usize;
    // Dense: every ≤ 1 m of path (the Euler parametrisation moves faster: more samples).
    let path_bound = len_m
        * if integration == Integration::Euler {
            1.0 + omega.abs() * (tau0 + duration)
        } else {
            1.0
        };
    let n = (path_bound.ceil() as usize).max(1);
    let mut here = Vec::new();
    let mut exposed_at = Vec::new();
    for k in 0..=n {
        let tau = tau0 + duration * k as f64 / n as f64;
        let (r, c, p, h) = pose(tau);
        let mut m = 0.0f64;
        for i in 0..n_radars {
            forecast.candidates(i, t_origin + tau, &mut here);
            for site in &here {
                m = m.max(det.max_metric(
                    if uncertain { t } else { oracle },
                    GridPoint3 { r, c, h_asl_m: h },
                    heading_aware.then_some(p),
                    std::slice::from_ref(site),
                ));
            }
        }
        exposed_at.push(m >= hard);
    }
    let exposed = exposed_at.iter().any(|&e| e);
    tally.certified = certified as usize;
    tally.exposed = exposed as usize;
    tally.unsound = (certified && exposed) as usize;
    if certified && exposed {
        eprintln!(
            "UNSOUND seed {seed}: uncertain {uncertain} rho0 {:?} rate {:?} len {len_m:.1} m, heading_aware {heading_aware}, {integration:?}, exposed at {:?}",
            forecast.rho0,
            forecast.rho_rate,
            exposed_at
                .iter()
                .enumerate()
                .filter(|(_, e)| **e)
                .map(|(k, _)| k)
                .collect::<Vec<_>>()
        );
    }
    tally.clear_uncertified = (!certified && !exposed) as usize;
    tally.uncertain = uncertain as usize;
    tally.uncertain_certified = (uncertain && certified) as usize;
    tally.uncertain_clear = (uncertain && !exposed) as usize;
    tally.ends_clear_but_exposed = (exposed && !exposed_at[0] && !exposed_at[n]) as usize;
    tally
}

fn check(name: &str, t: &Terrain, seed: u64) -> Tally {
    let n = pieces();
    let det = Scenario::embedded_default().unwrap().detection;
    let oracle = t.clone().with_los_mode(LosMode::Reference);
    let tally = (0..n)
        .into_par_iter()
        .map(|k| one_piece(t, &oracle, &det, seed * 1_000_003 + k as u64))
        .reduce(Tally::default, Tally::add);
    println!("{name}: {tally:?}");
    assert_eq!(
        tally.unsound, 0,
        "{name}: certified pieces found exposed by dense sampling: {tally:?}"
    );
    // Not vacuous: both outcomes are common, many pieces start on the visibility boundary, and
    // the bound is useful: most clear pieces are certified.
    let clear = n - tally.exposed;
    assert!(clear * 5 > n, "{name}: only {clear} of {n} clear");
    assert!(
        tally.exposed * 20 > n,
        "{name}: only {} of {n} exposed",
        tally.exposed
    );
    // Exact tracks: most clear pieces are certified. Uncertain ones: some are (the bound pays
    // for every position the radar may hold).
    let (exact_clear, exact_certified) = (
        clear - tally.uncertain_clear,
        tally.certified - tally.uncertain_certified,
    );
    assert!(
        exact_certified * 10 >= exact_clear * 8,
        "{name}: only {exact_certified} of {exact_clear} clear exact-track pieces certified"
    );
    assert!(
        tally.uncertain_certified > 0,
        "{name}: only {} of {} clear uncertain-track pieces certified",
        tally.uncertain_certified,
        tally.uncertain_clear
    );
    assert!(
        tally.on_boundary * 10 > n,
        "{name}: only {} on the boundary",
        tally.on_boundary
    );
    tally
}

#[test]
fn certified_pieces_are_clear_when_sampled_every_metre() {
    let mut total = Tally::default();
    let sc = Scenario::embedded_default().unwrap();
    total = total.add(check("synthetic default", &sc.terrain, 1));
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (rows, cols) = (400, 500);
    let z: Vec<f32> = (0..rows * cols)
        .map(|_| rng.random_range(0.0..300.0))
        .collect();
    let noise = Terrain::new(rows, cols, 30.0, z, risk_guidance::geo::Georef::synthetic()).unwrap();
    total = total.add(check("white-noise terrain", &noise, 2));
    if let Some(dir) = common::dem_dir() {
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
            total = total.add(check(f, &t, 100 + k as u64));
        }
    }
    println!("all terrains: {total:?}");
    // Teeth: checking only a piece's two ends would have missed exposures the dense pass finds.
    assert!(
        total.ends_clear_but_exposed > 0,
        "no piece was exposed between clear ends: the test cannot tell a point check from a continuous one"
    );
}
