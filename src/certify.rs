//! Continuous certification: a path piece is detection-free at **every** instant, not only at
//! the checks that bound it.
//!
//! # The guarantee
//!
//! A [`PathPiece`] is the aircraft's continuous motion between two checks: an arc from a pose at
//! constant heading rate and ground speed (the kinematics' [`Integration`]; the altitude linear
//! in time between the two checks), while every radar moves as the [`Forecast`] says, no faster
//! than its [`Forecast::speed_bound_m_s`], its antenna a constant height above the terrain.
//! [`Certifier::certify_piece`] returns `Ok` only if at every instant of the piece, for every
//! radar, `1[r ≤ R_max] · 1[LOS] · K σ(α) / r⁴ < hard` under the model (MODEL §1, §3, §4: the
//! sampled LOS with `N = ⌈d_px⌉`, bilinear terrain, the detection model given — with its
//! masking margin, if any). It is sound, not exact: `Err` means "not proven", and the caller
//! treats it as a violation.
//!
//! # How
//!
//! Per radar over an interval of length `t` with end distances `r₀, r₁` and a bound `V` on how
//! fast the aircraft–radar distance changes, the distance stays above
//! `r_lb = (r₀ + r₁ − V t) / 2`. The interval is clear when `r_lb` is beyond the range gate, or
//! when the metric with `r_lb` and the largest RCS over the aspect interval the interval can
//! reach (bearing rate ≤ `V / r_lb`, heading rate `ω`) is below `hard`. Otherwise the LOS must
//! be blocked throughout: for each sample count `N` the distance allows, each end's
//! [`Terrain::blocked_time`] says how long (forwards from the start, backwards from the end) some
//! sample keeps blocking — its margin over the Lipschitz bound of how fast that margin can
//! change — and the two must cover `t`. Whatever fails is bisected (the forecast gives the
//! radars at the midpoint) down to `min_interval_s`.

use crate::geo::wrap_angle;
use crate::kinematics::{AltitudeModel, Integration, UavState, advance_horizontal};
use crate::radar::{DetectionModel, Forecast, RadarSite};
use crate::terrain::{GridPoint3, RayMotion, Terrain};

/// Whether a path is certified between its checks ([`Certifier`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContinuousCheck {
    /// `off` under the clip altitude model (the paper: checks at samples), `on` under strict.
    Auto,
    /// Only paths certified detection-free between their checks are accepted.
    On,
    /// Checks at the sampled points only (the paper).
    Off,
}

impl ContinuousCheck {
    /// Whether the check runs under `model`.
    pub fn resolve(self, model: AltitudeModel) -> bool {
        match self {
            ContinuousCheck::Auto => model == AltitudeModel::Strict,
            ContinuousCheck::On => true,
            ContinuousCheck::Off => false,
        }
    }
}

/// The widest span of LOS sample counts `N` one interval is certified over, beyond the span
/// the radar's position uncertainty alone makes (`2ρ` cells, which bisection cannot shrink);
/// wider spans are bisected first.
const MAX_N_SPAN: usize = 6;
/// Relative pad on metric bounds (the point checks' rounding).
const METRIC_PAD: f64 = 1e-9;

/// The aircraft's continuous motion between two checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPiece {
    /// The pose the arc is parametrised from (`τ = 0`), e.g. the control step's start.
    pub origin: UavState,
    /// Heading rate [rad/s] (constant over the arc).
    pub omega_rad_s: f64,
    /// The piece is `τ ∈ [tau0_s, tau1_s]` [s].
    pub tau0_s: f64,
    /// End of the piece [s].
    pub tau1_s: f64,
    /// Altitude at `tau0_s` [m ASL].
    pub h0_asl_m: f64,
    /// Altitude at `tau1_s` [m ASL] (linear in between).
    pub h1_asl_m: f64,
    /// Absolute time of `τ = 0` [s] (where the forecast is asked for the radars).
    pub t_origin_s: f64,
}

/// A piece that could not be certified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertified {
    /// Index of the radar (in the forecast's order).
    pub radar: usize,
    /// Start of the smallest interval that failed [s, piece parameter `τ`].
    pub tau_s: f64,
    /// Its length [s].
    pub interval_s: f64,
}

/// Certifies path pieces against one detection model, forecast and threshold.
#[derive(Clone, Copy)]
pub struct Certifier<'a> {
    /// Terrain.
    pub terrain: &'a Terrain,
    /// Detection model (including any masking margin of the constraint being certified).
    pub det: &'a DetectionModel,
    /// Radar positions over time.
    pub forecast: &'a dyn Forecast,
    /// Detection threshold of the constraint (`hard_fraction · η`).
    pub hard: f64,
    /// Ground speed [m/s].
    pub speed_mps: f64,
    /// Kinematics of the arc.
    pub integration: Integration,
    /// RCS from the heading (`true`, the MPC) or `σ_max` (`false`, the global layer).
    pub heading_aware: bool,
    /// Bisection stops at intervals this short [s] (the piece is then not certified).
    pub min_interval_s: f64,
}

/// A pose on the piece: grid position, heading, altitude.
#[derive(Debug, Clone, Copy)]
struct Pose {
    r: f64,
    c: f64,
    psi: f64,
    h: f64,
}

impl Certifier<'_> {
    fn pose(&self, p: &PathPiece, tau: f64) -> Pose {
        let speed_px = self.speed_mps / self.terrain.cell_size_m();
        let (r, c, psi) =
            advance_horizontal(&p.origin, p.omega_rad_s, speed_px, tau, self.integration);
        let span = p.tau1_s - p.tau0_s;
        let f = if span > 0.0 {
            (tau - p.tau0_s) / span
        } else {
            0.0
        };
        Pose {
            r,
            c,
            psi,
            h: p.h0_asl_m + f * (p.h1_asl_m - p.h0_asl_m),
        }
    }

    /// Bound of the aircraft's horizontal speed along the parametrised arc [m/s]: the ground
    /// speed for exact arcs; the Euler parametrisation moves faster (`v √(1 + (ω τ)²)`).
    fn aircraft_speed_bound(&self, p: &PathPiece) -> f64 {
        match self.integration {
            Integration::Arc => self.speed_mps,
            Integration::Euler => {
                let wt = p.omega_rad_s.abs() * p.tau0_s.abs().max(p.tau1_s.abs());
                self.speed_mps * (1.0 + wt * wt).sqrt() * (1.0 + METRIC_PAD)
            }
        }
    }

    /// `Ok` when the piece is detection-free at every instant (module docs); `sites0` and
    /// `sites1` are the forecast's radar sites at the piece's two ends.
    pub fn certify_piece(
        &self,
        piece: &PathPiece,
        sites0: &[RadarSite],
        sites1: &[RadarSite],
    ) -> Result<(), Uncertified> {
        let n = sites0.len().min(sites1.len());
        let all: Vec<usize> = (0..n).collect();
        let a = self.pose(piece, piece.tau0_s);
        let b = self.pose(piece, piece.tau1_s);
        self.interval(
            piece,
            (piece.tau0_s, a, sites0),
            (piece.tau1_s, b, sites1),
            &all,
        )
    }

    fn interval(
        &self,
        piece: &PathPiece,
        (ta, pa, sa): (f64, Pose, &[RadarSite]),
        (tb, pb, sb): (f64, Pose, &[RadarSite]),
        radars: &[usize],
    ) -> Result<(), Uncertified> {
        let failing: Vec<usize> = radars
            .iter()
            .copied()
            .filter(|&i| !self.radar_clear(piece, (ta, &pa, &sa[i]), (tb, &pb, &sb[i]), i))
            .collect();
        let Some(&first) = failing.first() else {
            return Ok(());
        };
        if tb - ta <= self.min_interval_s {
            return Err(Uncertified {
                radar: first,
                tau_s: ta,
                interval_s: tb - ta,
            });
        }
        let tm = 0.5 * (ta + tb);
        let pm = self.pose(piece, tm);
        let mut sm = Vec::new();
        self.forecast.sites_at(piece.t_origin_s + tm, &mut sm);
        self.interval(piece, (ta, pa, sa), (tm, pm, &sm), &failing)?;
        self.interval(piece, (tm, pm, &sm), (tb, pb, sb), &failing)
    }

    /// Whether radar `i` provably cannot detect the aircraft during `[ta, tb]`.
    fn radar_clear(
        &self,
        piece: &PathPiece,
        (ta, pa, ra): (f64, &Pose, &RadarSite),
        (tb, pb, rb): (f64, &Pose, &RadarSite),
        i: usize,
    ) -> bool {
        let t = tb - ta;
        let cell = self.terrain.cell_size_m();
        let v_uav = self.aircraft_speed_bound(piece) / cell;
        let v_radar = self.forecast.speed_bound_m_s(i) / cell;
        let v = v_uav + v_radar;
        let d0 = (pa.r - ra.r).hypot(pa.c - ra.c);
        let d1 = (pb.r - rb.r).hypot(pb.c - rb.c);
        // Track uncertainty: the radar anywhere within `rho` of the forecast at every instant
        // (the radius is V-shaped in time: its largest value on the interval is at an end).
        let rho_m = self
            .forecast
            .uncertainty_m(i, piece.t_origin_s + ta)
            .max(self.forecast.uncertainty_m(i, piece.t_origin_s + tb))
            .max(0.0);
        let rho = rho_m / cell;
        // Distance to the forecast position, then to the radar wherever it is.
        let d_nom = (0.5 * (d0 + d1 - v * t)).max(0.0);
        let d_lb = (d_nom - rho).max(0.0);
        let d_ub = 0.5 * (d0 + d1 + v * t) + rho;
        let (gate, k) = self.det.gate_and_constant(ra);
        let r_lb_m = d_lb * cell;
        if r_lb_m > gate {
            return true;
        }
        let sigma = if self.heading_aware && d_nom > rho {
            let beta = (ra.r - pa.r).atan2(ra.c - pa.c);
            let theta = wrap_angle(beta - pa.psi);
            // Bearing drift to the forecast position, and its offset towards the radar.
            let w = (v / d_nom + piece.omega_rad_s.abs()) * t + (rho / d_nom).min(1.0).asin();
            let (s2_lo, s2_hi) = sin2_range(theta, w);
            let rcs = &self.det.rcs;
            let sig = |s2: f64| rcs.sigma_front_m2 + (rcs.sigma_side_m2 - rcs.sigma_front_m2) * s2;
            // σ is monotone in sin²: its largest value is at one end of the range.
            sig(s2_lo).max(sig(s2_hi))
        } else {
            self.det.rcs.sigma_max()
        };
        let m_ub = k * sigma / r_lb_m.max(1.0).powi(4);
        if m_ub * (1.0 + METRIC_PAD) < self.hard {
            return true;
        }
        // The LOS must stay blocked for every sample count the distance allows.
        let n_of = |d: f64| (d.max(0.0).ceil() as usize).max(1);
        let (n_lo, n_hi) = (n_of(d_lb - 1e-9), n_of(d_ub + 1e-9));
        if n_hi - n_lo > MAX_N_SPAN + (2.0 * rho).ceil() as usize {
            return false;
        }
        let ant = |s: &RadarSite| s.antenna_asl_m - self.terrain.elevation(s.r, s.c);
        let radar_slope = self.terrain.slope_bound_near(ra.r, ra.c, v_radar * t + rho);
        let motion = RayMotion {
            target_speed_cells_s: v_uav,
            radar_speed_cells_s: v_radar,
            target_climb_m_s: if t > 0.0 {
                (pb.h - pa.h).abs() / t
            } else {
                0.0
            },
            radar_climb_m_s: radar_slope * v_radar
                + if t > 0.0 {
                    (ant(rb) - ant(ra)).abs() / t
                } else {
                    0.0
                },
            duration_s: t,
            radar_offset_cells: rho,
            radar_offset_slope: radar_slope,
        };
        let eps = self.det.los_clearance_m;
        let point = |p: &Pose| GridPoint3 {
            r: p.r,
            c: p.c,
            h_asl_m: p.h,
        };
        let site = |s: &RadarSite| GridPoint3 {
            r: s.r,
            c: s.c,
            h_asl_m: s.antenna_asl_m,
        };
        (n_lo..=n_hi).all(|n| {
            let from_a = self
                .terrain
                .blocked_time(site(ra), point(pa), n, eps, &motion, t);
            if from_a >= t {
                return true;
            }
            if from_a < 0.0 {
                return false;
            }
            let from_b =
                self.terrain
                    .blocked_time(site(rb), point(pb), n, eps, &motion, t - from_a);
            from_a + from_b >= t
        })
    }
}

/// The range of `sin²θ'` over `θ' ∈ [θ − w, θ + w]`.
fn sin2_range(theta: f64, w: f64) -> (f64, f64) {
    use std::f64::consts::{FRAC_PI_2, PI};
    if w >= FRAC_PI_2 {
        return (0.0, 1.0);
    }
    let (a, b) = (theta - w, theta + w);
    let ends = [a.sin().powi(2), b.sin().powi(2)];
    let mut lo = ends[0].min(ends[1]);
    let mut hi = ends[0].max(ends[1]);
    // Extremes inside: sin² = 1 at π/2 + kπ, 0 at kπ.
    let contains = |x0: f64| {
        let k = ((a - x0) / PI).ceil();
        x0 + k * PI <= b
    };
    if contains(FRAC_PI_2) {
        hi = 1.0;
    }
    if contains(0.0) {
        lo = 0.0;
    }
    (lo.max(0.0), hi.min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin2_range_brackets_dense_samples() {
        for k in 0..2000 {
            let theta = -4.0 + 8.0 * (k as f64 / 2000.0);
            for &w in &[0.0, 0.01, 0.3, 1.0, 1.6] {
                let (lo, hi) = sin2_range(theta, w);
                for j in 0..=100 {
                    let x = theta - w + 2.0 * w * j as f64 / 100.0;
                    let s = x.sin().powi(2);
                    assert!(
                        s >= lo - 1e-12 && s <= hi + 1e-12,
                        "θ {theta} w {w} x {x}: {s} not in [{lo}, {hi}]"
                    );
                }
            }
        }
    }
}
