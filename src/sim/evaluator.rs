//! The independent evaluator (MODEL §8): scores an executed trajectory against the radar truth.
//!
//! Deliberately separate from the planning code: it re-implements bilinear elevation, the
//! sampled LOS test, the radar equation (from the physical parameters), the RCS law and the
//! aspect angle here, and shares nothing with `terrain::Terrain::line_of_sight`,
//! `radar::DetectionModel` or `mpc`. Both implement the same definitions of MODEL §1–§4, so a
//! disagreement between them is a bug in one of them.

use serde::Serialize;

use crate::geo::MapPoint;
use crate::kinematics::UavLimits;
use crate::radar::RadarEquation;
use crate::rcs::RcsModel;

use super::Sample;

/// Per-trial metrics.
#[derive(Debug, Clone, Serialize)]
pub struct TrialMetrics {
    /// Goal reached and no sample with `M ≥ η`; under strict also no sample below `h_min`
    /// and no terrain contact, and the same for the dense pass (time above the stay-low ceiling
    /// `h_max` is reported in `above_max_time_s`, not failed).
    pub success: bool,
    /// Goal reached.
    pub reached_goal: bool,
    /// Time with `M ≥ η` [s].
    pub exposure_time_s: f64,
    /// Mission time `T` [s].
    pub total_time_s: f64,
    /// Horizontal path length `L` [m].
    pub path_length_m: f64,
    /// Time with LOS to any radar inside its range gate [s].
    pub los_visible_s: f64,
    /// Minimum `η − M` over all samples.
    pub min_margin: f64,
    /// Peak `M/η` over all samples.
    pub peak_metric_ratio: f64,
    /// Samples with AGL outside `[h_min, h_max]`.
    pub agl_violations: usize,
    /// Time with AGL outside the bounds [s].
    pub agl_violation_time_s: f64,
    /// Lowest AGL flown [m].
    pub min_agl_m: f64,
    /// Samples below `h_min`.
    pub below_min_samples: usize,
    /// Time below `h_min` [s].
    pub below_min_time_s: f64,
    /// Samples above `h_max`.
    pub above_max_samples: usize,
    /// Time above `h_max` [s].
    pub above_max_time_s: f64,
    /// Some sample was at or below the terrain (a crash under strict).
    pub terrain_contact: bool,
    /// Dense pass: the executed path between consecutive samples, interpolated (position and
    /// altitude linear, heading along the shorter way) at most [`DENSE_SPACING_M`] apart.
    /// Peak `M/η` over the dense points.
    pub dense_peak_metric_ratio: f64,
    /// Dense pass: time with `M ≥ η` [s] (each point weighs its share of the interval).
    pub dense_exposure_time_s: f64,
    /// Dense pass: lowest AGL [m].
    pub dense_min_agl_m: f64,
    /// Dense pass: points evaluated.
    pub dense_points: usize,
    /// The first sample (the start, before any command) is already detected by the true
    /// radars: no flight from there is detection-free (a property of the realization, not of
    /// the guidance; the trial still counts as detected).
    pub exposed_at_start: bool,
}

/// Largest spacing of the evaluator's dense pass along the executed path [m].
pub const DENSE_SPACING_M: f64 = 5.0;

/// Per-sample series for figures and CSV.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EvalSeries {
    /// `M/η` per sample.
    pub metric_ratio: Vec<f64>,
    /// LOS to any in-range radar per sample.
    pub los: Vec<bool>,
    /// RCS towards the radar with the largest metric (towards the nearest radar when none) [m²].
    pub sigma_m2: Vec<f64>,
}

/// The evaluator's own copy of the world.
pub struct Evaluator<'a> {
    rows: usize,
    cols: usize,
    cell_m: f64,
    z: &'a [f32],
    z_max: f64,
    radar: RadarEquation,
    rcs: RcsModel,
    clearance_m: f64,
    limits: UavLimits,
}

impl<'a> Evaluator<'a> {
    /// An evaluator on a raw grid (row-major, row 0 north).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rows: usize,
        cols: usize,
        cell_m: f64,
        z: &'a [f32],
        radar: RadarEquation,
        rcs: RcsModel,
        clearance_m: f64,
        limits: UavLimits,
    ) -> Self {
        let z_max = z.iter().fold(f64::MIN, |m, &v| m.max(v as f64));
        Evaluator {
            rows,
            cols,
            cell_m,
            z,
            z_max,
            radar,
            rcs,
            clearance_m,
            limits,
        }
    }

    fn height(&self, r: f64, c: f64) -> f64 {
        let r = r.max(0.0).min((self.rows - 1) as f64);
        let c = c.max(0.0).min((self.cols - 1) as f64);
        let mut i = r.floor() as usize;
        let mut j = c.floor() as usize;
        if i == self.rows - 1 {
            i -= 1;
        }
        if j == self.cols - 1 {
            j -= 1;
        }
        let (a, b) = (r - i as f64, c - j as f64);
        let z = |ii: usize, jj: usize| self.z[ii * self.cols + jj] as f64;
        let top = z(i, j) + b * (z(i, j + 1) - z(i, j));
        let bottom = z(i + 1, j) + b * (z(i + 1, j + 1) - z(i + 1, j));
        top + a * (bottom - top)
    }

    fn visible(&self, radar: (f64, f64, f64), target: (f64, f64, f64)) -> bool {
        let d_px = ((target.0 - radar.0).powi(2) + (target.1 - radar.1).powi(2)).sqrt();
        let n = (d_px.ceil() as usize).max(1);
        for i in 1..=n {
            let l = i as f64 / (n + 1) as f64;
            let ray = radar.2 + l * (target.2 - radar.2);
            if ray > self.z_max + self.clearance_m {
                continue;
            }
            let ground = self.height(
                radar.0 + l * (target.0 - radar.0),
                radar.1 + l * (target.1 - radar.1),
            );
            if ground + self.clearance_m >= ray {
                return false;
            }
        }
        true
    }

    fn snr(&self, range_m: f64, sigma: f64) -> f64 {
        let p = &self.radar;
        let from_db = |x: f64| 10f64.powf(x / 10.0);
        let lambda = 299_792_458.0 / p.frequency_hz;
        let four_pi_cubed = (4.0 * std::f64::consts::PI).powi(3);
        from_db(p.processing_gain_db)
            * p.n_coherent
            * p.peak_power_w
            * from_db(p.gain_tx_db)
            * from_db(p.gain_rx_db)
            * lambda
            * lambda
            * sigma
            / (four_pi_cubed
                * range_m.max(1.0).powi(4)
                * 1.380_649e-23
                * p.noise_temperature_k
                * p.bandwidth_hz
                * from_db(p.noise_figure_db)
                * from_db(p.losses_db))
    }

    /// The fused metric at `(r, c, h)` with heading `psi`: (best metric, RCS towards that radar
    /// (NaN when none), any in-range LOS, RCS towards the nearest radar).
    fn detect(
        &self,
        r: f64,
        c: f64,
        h: f64,
        psi: f64,
        radars: &[(MapPoint, f64)],
    ) -> (f64, f64, bool, f64) {
        let (mut best, mut sigma_best, mut los_any) = (0.0f64, f64::NAN, false);
        let mut nearest = (f64::INFINITY, 0.0);
        for &(pos, antenna_agl) in radars {
            let rr = (self.rows - 1) as f64 - pos.y_m / self.cell_m;
            let rc = pos.x_m / self.cell_m;
            let range = ((r - rr).powi(2) + (c - rc).powi(2)).sqrt() * self.cell_m;
            // Aspect: azimuth of the radar from the UAV minus heading, folded into [0, π].
            let mut a = (rr - r).atan2(rc - c) - psi;
            while a > std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            }
            while a < -std::f64::consts::PI {
                a += std::f64::consts::TAU;
            }
            let sigma = self.rcs.sigma_front_m2
                + (self.rcs.sigma_side_m2 - self.rcs.sigma_front_m2) * a.sin().powi(2);
            if range < nearest.0 {
                nearest = (range, sigma);
            }
            if range > self.radar.r_max_m {
                continue;
            }
            let antenna = self.height(rr, rc) + antenna_agl;
            if !self.visible((rr, rc, antenna), (r, c, h)) {
                continue;
            }
            los_any = true;
            let metric = self.snr(range, sigma);
            if metric > best {
                best = metric;
                sigma_best = sigma;
            }
        }
        (best, sigma_best, los_any, nearest.1)
    }

    /// The dense pass from sample `a` (excluded) to sample `b` (included), each point weighing
    /// `1/n` of the interval: updates the dense fields of `m`.
    fn dense_between(
        &self,
        a: &Sample,
        b: &Sample,
        radars_at: &dyn Fn(f64) -> Vec<(MapPoint, f64)>,
        eta: f64,
        m: &mut TrialMetrics,
    ) {
        let (p, q) = (&a.state, &b.state);
        let d = ((q.r - p.r).powi(2) + (q.c - p.c).powi(2)).sqrt() * self.cell_m;
        let n = (d / DENSE_SPACING_M).ceil().max(1.0) as usize;
        let mut turn = q.psi_rad - p.psi_rad;
        while turn > std::f64::consts::PI {
            turn -= std::f64::consts::TAU;
        }
        while turn < -std::f64::consts::PI {
            turn += std::f64::consts::TAU;
        }
        let dt = (b.t_s - a.t_s) / n as f64;
        for k in 1..=n {
            let f = k as f64 / n as f64;
            let (r, c, h) = (
                p.r + f * (q.r - p.r),
                p.c + f * (q.c - p.c),
                p.h_asl_m + f * (q.h_asl_m - p.h_asl_m),
            );
            let radars = radars_at(a.t_s + f * (b.t_s - a.t_s));
            let (best, _, _, _) = self.detect(r, c, h, p.psi_rad + f * turn, &radars);
            m.dense_points += 1;
            m.dense_peak_metric_ratio = m.dense_peak_metric_ratio.max(best / eta);
            if best >= eta {
                m.dense_exposure_time_s += dt;
            }
            m.dense_min_agl_m = m.dense_min_agl_m.min(h - self.height(r, c));
        }
    }

    /// Scores `samples` (uniformly spaced) with radar truth `radars_at(t) -> [(position, antenna AGL)]`.
    pub fn score(
        &self,
        samples: &[Sample],
        radars_at: &dyn Fn(f64) -> Vec<(MapPoint, f64)>,
        reached_goal: bool,
        strict: bool,
    ) -> (TrialMetrics, EvalSeries) {
        let eta = self.snr(self.radar.r_max_m, self.radar.sigma_ref_m2);
        let mut series = EvalSeries::default();
        let mut m = TrialMetrics {
            success: false,
            reached_goal,
            exposure_time_s: 0.0,
            total_time_s: samples.last().map(|s| s.t_s).unwrap_or(0.0)
                - samples.first().map(|s| s.t_s).unwrap_or(0.0),
            path_length_m: 0.0,
            los_visible_s: 0.0,
            min_margin: eta,
            peak_metric_ratio: 0.0,
            agl_violations: 0,
            agl_violation_time_s: 0.0,
            min_agl_m: f64::INFINITY,
            below_min_samples: 0,
            below_min_time_s: 0.0,
            above_max_samples: 0,
            above_max_time_s: 0.0,
            terrain_contact: false,
            dense_peak_metric_ratio: 0.0,
            dense_exposure_time_s: 0.0,
            dense_min_agl_m: f64::INFINITY,
            dense_points: 0,
            exposed_at_start: false,
        };
        for (k, s) in samples.iter().enumerate() {
            let dt = if k == 0 {
                0.0
            } else {
                s.t_s - samples[k - 1].t_s
            };
            if k > 0 {
                let p = &samples[k - 1].state;
                m.path_length_m +=
                    ((s.state.r - p.r).powi(2) + (s.state.c - p.c).powi(2)).sqrt() * self.cell_m;
                self.dense_between(&samples[k - 1], s, radars_at, eta, &mut m);
            }
            let (r, c, h) = (s.state.r, s.state.c, s.state.h_asl_m);
            let agl = h - self.height(r, c);
            m.min_agl_m = m.min_agl_m.min(agl);
            let below = agl < self.limits.h_min_agl_m - 1e-6;
            let above = agl > self.limits.h_max_agl_m + 1e-6;
            if below || above {
                m.agl_violations += 1;
                m.agl_violation_time_s += dt;
            }
            if below {
                m.below_min_samples += 1;
                m.below_min_time_s += dt;
            }
            if above {
                m.above_max_samples += 1;
                m.above_max_time_s += dt;
            }
            if agl <= 0.0 {
                m.terrain_contact = true;
            }
            let radars = radars_at(s.t_s);
            let (best, mut sigma_best, los_any, nearest) =
                self.detect(r, c, h, s.state.psi_rad, &radars);
            if sigma_best.is_nan() {
                sigma_best = nearest;
            }
            if best >= eta {
                m.exposure_time_s += dt;
            }
            if los_any {
                m.los_visible_s += dt;
            }
            m.min_margin = m.min_margin.min(eta - best);
            m.peak_metric_ratio = m.peak_metric_ratio.max(best / eta);
            if k == 0 {
                m.exposed_at_start = best >= eta;
                // The dense pass starts at the first sample (weight 0).
                m.dense_points += 1;
                m.dense_peak_metric_ratio = best / eta;
                m.dense_min_agl_m = agl;
            }
            series.metric_ratio.push(best / eta);
            series.los.push(los_any);
            series.sigma_m2.push(sigma_best);
        }
        // The dense points include every sample: the dense peak is at least the sampled one.
        let exposed = m.peak_metric_ratio >= 1.0;
        let dense_bad =
            m.dense_peak_metric_ratio >= 1.0 || m.dense_min_agl_m < self.limits.h_min_agl_m - 1e-6;
        m.success = reached_goal
            && !exposed
            && !(strict && (m.below_min_samples > 0 || m.terrain_contact || dense_bad));
        (m, series)
    }
}
