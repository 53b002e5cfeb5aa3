//! Effective detectability: range gate, LOS gate, radar metric, max-fusion (MODEL §3).

use crate::rcs::{RcsModel, aspect_angle};
use crate::terrain::{GridPoint3, Terrain};

use super::RadarEquation;

/// A radar's instantaneous position, grid coordinates, with its antenna altitude ASL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadarSite {
    /// Row [cells].
    pub r: f64,
    /// Column [cells].
    pub c: f64,
    /// Antenna altitude above sea level `H_R = Ẑ(p_R) + h_R` [m].
    pub antenna_asl_m: f64,
    /// This radar's range gate `R_max,m` [m]; `None` = the model's `R_max`.
    pub r_max_m: Option<f64>,
    /// This radar's calibration RCS `σ_ref,m` [m²]; `None` = the model's `σ_ref`. With either
    /// override the radar keeps the common threshold `η` and is calibrated so that
    /// `Metric_m(R_max,m, σ_ref,m) = η`, i.e. its constant is `K_m = η R_max,m⁴ / σ_ref,m`.
    pub sigma_ref_m2: Option<f64>,
}

impl RadarSite {
    /// A site on the terrain at `(r, c)` with the antenna `antenna_agl_m` above ground.
    pub fn on_terrain(terrain: &Terrain, r: f64, c: f64, antenna_agl_m: f64) -> Self {
        RadarSite {
            r,
            c,
            antenna_asl_m: terrain.elevation(r, c) + antenna_agl_m,
            r_max_m: None,
            sigma_ref_m2: None,
        }
    }

    /// The same site with per-radar range gate and calibration RCS (`None` keeps the model's).
    pub fn with_overrides(self, r_max_m: Option<f64>, sigma_ref_m2: Option<f64>) -> Self {
        RadarSite {
            r_max_m,
            sigma_ref_m2,
            ..self
        }
    }
    fn point(&self) -> GridPoint3 {
        GridPoint3 {
            r: self.r,
            c: self.c,
            h_asl_m: self.antenna_asl_m,
        }
    }
}

/// What is known of the LOS from one radar site to one horizontal target position at various
/// altitudes. The sampled LOS is monotone in the target altitude (raising the target raises the
/// ray at every sample, in floating point too), so a visible altitude proves every higher one
/// visible and a blocked altitude every lower one blocked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosMemo {
    /// Lowest altitude found visible [m ASL] (+∞: none yet).
    pub visible_from: f64,
    /// Highest altitude found blocked [m ASL] (−∞: none yet).
    pub blocked_to: f64,
    /// The radar's metric without LOS (`K σ / r⁴`, −∞ outside its range gate) at the
    /// horizontal position and heading of its key: it does not depend on the altitude.
    pub metric: Option<MemoMetric>,
    /// Where the last blocked ray from this site was blocked (samples from the target; 0:
    /// none): tested first by the next ray ([`Terrain::line_of_sight_probed`]). Any value
    /// gives the same answers; it only saves work when nearby rays are masked by the same
    /// terrain. Kept by [`LosMemo::moved`].
    pub probe: u32,
}

/// A metric remembered by a [`LosMemo`], with the exact position and heading it holds for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoMetric {
    /// Bits of `r`, `c` and the heading (`u64::MAX`: none, `σ_max`).
    pub key: [u64; 3],
    /// `K σ / r⁴`, or −∞ outside the range gate.
    pub metric: f64,
}

impl Default for LosMemo {
    fn default() -> Self {
        LosMemo {
            visible_from: f64::INFINITY,
            blocked_to: f64::NEG_INFINITY,
            metric: None,
            probe: 0,
        }
    }
}

impl LosMemo {
    /// Forgets the altitudes, for calls at another horizontal position (the metric is keyed by
    /// its exact position and stays; so does the probe, which any position may use).
    #[inline]
    pub fn moved(&mut self) {
        self.visible_from = f64::INFINITY;
        self.blocked_to = f64::NEG_INFINITY;
    }

    /// The LOS answer at `uav` (its horizontal position fixed for this memo), from memory when
    /// implied, else computed and remembered.
    #[inline]
    pub fn line_of_sight(
        &mut self,
        terrain: &Terrain,
        site: &RadarSite,
        uav: GridPoint3,
        clearance_m: f64,
    ) -> bool {
        let h = uav.h_asl_m;
        if h >= self.visible_from {
            return true;
        }
        if h <= self.blocked_to {
            return false;
        }
        let v = terrain.line_of_sight_probed(site.point(), uav, clearance_m, &mut self.probe);
        if v {
            self.visible_from = h;
        } else {
            self.blocked_to = h;
        }
        v
    }
}

/// Fused detection at one UAV position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedDetection {
    /// `M = max_m M_m` (0 when no radar has range and LOS).
    pub metric: f64,
    /// Index of the radar giving `metric` (None when `metric == 0`).
    pub radar: Option<usize>,
    /// RCS used towards that radar [m²] (σ_max when no heading was given; 0 with no radar).
    pub sigma_m2: f64,
    /// True when any radar inside the range gate has LOS.
    pub los_any: bool,
}

/// The detection model: radar equation, RCS and LOS clearance, with cached constants.
#[derive(Debug, Clone, Copy)]
pub struct DetectionModel {
    /// Radar equation.
    pub equation: RadarEquation,
    /// RCS model.
    pub rcs: RcsModel,
    /// LOS clearance `ε` [m].
    pub los_clearance_m: f64,
    k: f64,
    eta: f64,
}

impl DetectionModel {
    /// Builds the model; `equation` must be valid.
    pub fn new(equation: RadarEquation, rcs: RcsModel, los_clearance_m: f64) -> Self {
        DetectionModel {
            equation,
            rcs,
            los_clearance_m,
            k: equation.constant(),
            eta: equation.eta(),
        }
    }

    /// A copy whose LOS test needs terrain at least `margin_m` above a ray to call it blocked
    /// (`ε' = ε − margin`): every ray this model's original calls visible stays visible, so
    /// planning with it is conservative with respect to the evaluated model.
    pub fn with_masking_margin(&self, margin_m: f64) -> Self {
        DetectionModel {
            los_clearance_m: self.los_clearance_m - margin_m,
            ..*self
        }
    }

    /// A copy with the RCS model `rcs` (the same radar equation, threshold and clearance).
    pub fn with_rcs(&self, rcs: RcsModel) -> Self {
        DetectionModel { rcs, ..*self }
    }

    /// The threshold `η`.
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// The fused metric `M = max_m M_m` alone: the same value as `fused(..).metric`, computed
    /// with fewer LOS tests. Each radar's metric without the LOS gate is an upper bound of its
    /// `M_m`; radars are visited in decreasing bound and the LOS test is skipped for any whose
    /// bound cannot exceed the best visible metric found so far (max-fusion is order-free).
    pub fn max_metric(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
    ) -> f64 {
        self.max_metric_memo(terrain, uav, psi_rad, sites, &mut [])
    }

    /// LOS from site `i` to `uav`: through `memo` when it has an entry per site (calls at one
    /// horizontal position share answers), else a direct ray test. Both answer the same.
    #[inline]
    fn los_via<'m>(
        &'m self,
        terrain: &'m Terrain,
        sites: &'m [RadarSite],
        uav: GridPoint3,
        memo: &'m mut [LosMemo],
    ) -> impl FnMut(usize) -> bool + 'm {
        let direct = memo.len() < sites.len();
        move |i| {
            if direct {
                terrain.line_of_sight(sites[i].point(), uav, self.los_clearance_m)
            } else {
                memo[i].line_of_sight(terrain, &sites[i], uav, self.los_clearance_m)
            }
        }
    }

    /// [`DetectionModel::max_metric`] with LOS answers shared through `memo` (one entry per
    /// site, for calls at the same horizontal position; a shorter memo is not used): the same
    /// value.
    pub fn max_metric_memo(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        memo: &mut [LosMemo],
    ) -> f64 {
        self.max_metric_from(terrain, uav, psi_rad, sites, memo, 0.0)
    }

    /// [`DetectionModel::max_metric_memo`] when only values of at least `floor` matter: the
    /// same value when it is `≥ floor`; otherwise some value below `floor` (0). Radars whose
    /// bound with `σ_max` is below `floor` are skipped before their aspect angle is computed,
    /// and those whose metric is below it before their LOS (`k σ / r⁴ ≤ k σ_max / r⁴` holds in
    /// floating point too: both products and the division are monotone).
    pub fn max_metric_from(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        memo: &mut [LosMemo],
        floor: f64,
    ) -> f64 {
        self.max_metric_of_largest(terrain, uav, psi_rad, sites, memo, floor, usize::MAX)
    }

    /// [`DetectionModel::max_metric_from`] with the LOS tested for at most the `tests` radars
    /// of largest metric (at least `floor`): their largest visible metric, else 0. A value of
    /// at least `floor` is the metric of a radar that sees `uav`, so the fused metric is at
    /// least it (the same value when `tests` covers every radar at or above `floor`).
    #[allow(clippy::too_many_arguments)]
    pub fn max_metric_of_largest(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        memo: &mut [LosMemo],
        floor: f64,
        tests: usize,
    ) -> f64 {
        let s = terrain.cell_size_m();
        let sigma_max = self.rcs.sigma_max();
        // Bounds on the stack for up to 64 sites (no allocation per check), else on the heap.
        let mut stack: [(f64, usize); 64] = [(0.0, 0); 64];
        let mut heap = Vec::new();
        let cand: &mut [(f64, usize)] = if sites.len() <= stack.len() {
            &mut stack[..]
        } else {
            heap.resize(sites.len(), (0.0, 0));
            &mut heap[..]
        };
        // Metrics without LOS depend on the horizontal position and heading only: rollouts of
        // one horizontal track share them through the memo (checked against the exact key).
        let key = [
            uav.r.to_bits(),
            uav.c.to_bits(),
            psi_rad.map_or(u64::MAX, f64::to_bits),
        ];
        let use_memo = memo.len() >= sites.len();
        let mut n = 0;
        for (i, site) in sites.iter().enumerate() {
            let cached = if use_memo {
                memo[i].metric.filter(|c| c.key == key).map(|c| c.metric)
            } else {
                None
            };
            let m = match cached {
                Some(m) => m,
                None => {
                    let (dr, dc) = (uav.r - site.r, uav.c - site.c);
                    let range = (dr * dr + dc * dc).sqrt() * s;
                    let (gate, k) = self.gate_and_constant(site);
                    let m = if range > gate {
                        f64::NEG_INFINITY
                    } else {
                        let r4 = range.max(1.0).powi(4);
                        if k * sigma_max / r4 < floor {
                            // Below the floor with any aspect: not worth the angle.
                            continue;
                        }
                        k * self.sigma_towards(uav, psi_rad, site) / r4
                    };
                    if use_memo {
                        memo[i].metric = Some(MemoMetric { key, metric: m });
                    }
                    m
                }
            };
            if m == f64::NEG_INFINITY || m < floor {
                continue;
            }
            cand[n] = (m, i);
            n += 1;
        }
        let mut los = self.los_via(terrain, sites, uav, memo);
        // The largest metric that is visible is the max: take them from the largest down (ties:
        // lowest index first), by selection — usually the first one or two are the answer.
        let mut live = n;
        let stop = n.saturating_sub(tests);
        while live > stop {
            let mut b = 0;
            for j in 1..live {
                if cand[j].0 > cand[b].0 || (cand[j].0 == cand[b].0 && cand[j].1 < cand[b].1) {
                    b = j;
                }
            }
            let (m, i) = cand[b];
            if los(i) {
                return m;
            }
            live -= 1;
            cand.swap(b, live);
        }
        0.0
    }

    /// [`DetectionModel::exceeds`] with LOS answers shared through `memo` (as in
    /// [`DetectionModel::max_metric_memo`]): the same answer.
    pub fn exceeds_memo(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        memo: &mut [LosMemo],
    ) -> bool {
        self.reaches_memo(terrain, uav, psi_rad, sites, memo, self.eta)
    }

    /// Whether the fused metric reaches `threshold` (`max_metric(..) >= threshold`), with LOS
    /// answers shared through `memo` (as in [`DetectionModel::max_metric_memo`]) and no LOS
    /// test for a radar whose metric is below it.
    pub fn reaches_memo(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        memo: &mut [LosMemo],
        threshold: f64,
    ) -> bool {
        let mut los = self.los_via(terrain, sites, uav, memo);
        let s2 = terrain.cell_size_m() * terrain.cell_size_m();
        sites.iter().enumerate().any(|(i, site)| {
            let (dr, dc) = (uav.r - site.r, uav.c - site.c);
            let range2 = (dr * dr + dc * dc) * s2;
            let (gate, k) = self.gate_and_constant(site);
            if range2 > gate * gate {
                return false;
            }
            let sigma = self.sigma_towards(uav, psi_rad, site);
            // Metric ≥ threshold  <=>  r⁴ ≤ K σ / threshold.
            if range2.max(1.0) * range2.max(1.0) > k * sigma / threshold {
                return false;
            }
            los(i)
        })
    }

    /// Whether the fused metric reaches `threshold` (`max_metric(..) >= threshold`), with an
    /// exit at the first radar that does and no LOS test for radars whose bound is below it.
    pub fn metric_at_least(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
        threshold: f64,
    ) -> bool {
        let s = terrain.cell_size_m();
        sites.iter().any(|site| {
            let (dr, dc) = (uav.r - site.r, uav.c - site.c);
            let range = (dr * dr + dc * dc).sqrt() * s;
            let (gate, k) = self.gate_and_constant(site);
            if range > gate {
                return false;
            }
            let sigma = self.sigma_towards(uav, psi_rad, site);
            k * sigma / range.max(1.0).powi(4) >= threshold
                && terrain.line_of_sight(site.point(), uav, self.los_clearance_m)
        })
    }

    /// The range gate [m] and radar constant `K` of `site` (its overrides, else the model's).
    #[inline]
    pub fn gate_and_constant(&self, site: &RadarSite) -> (f64, f64) {
        if site.r_max_m.is_none() && site.sigma_ref_m2.is_none() {
            return (self.equation.r_max_m, self.k);
        }
        let gate = site.r_max_m.unwrap_or(self.equation.r_max_m);
        let sref = site.sigma_ref_m2.unwrap_or(self.equation.sigma_ref_m2);
        (gate, self.eta * gate.powi(4) / sref)
    }

    /// Horizontal range [m] between a UAV grid position and a radar.
    #[inline]
    fn range_m(&self, terrain: &Terrain, r: f64, c: f64, site: &RadarSite) -> f64 {
        let (dr, dc) = (r - site.r, c - site.c);
        (dr * dr + dc * dc).sqrt() * terrain.cell_size_m()
    }

    /// `M_m` for one radar with RCS `sigma_m2`: `1[r ≤ R_max] · 1[LOS] · Metric(r, σ)`;
    /// also returns whether the radar has LOS inside the gate.
    #[inline]
    pub fn radar_metric(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        site: &RadarSite,
        sigma_m2: f64,
    ) -> (f64, bool) {
        let range = self.range_m(terrain, uav.r, uav.c, site);
        let (gate, k) = self.gate_and_constant(site);
        if range > gate {
            return (0.0, false);
        }
        if !terrain.line_of_sight(site.point(), uav, self.los_clearance_m) {
            return (0.0, false);
        }
        let range = range.max(1.0);
        (k * sigma_m2 / range.powi(4), true)
    }

    /// RCS towards `site` for a UAV heading `psi_rad` (None: the global layer's `σ_max`).
    #[inline]
    pub fn sigma_towards(&self, uav: GridPoint3, psi_rad: Option<f64>, site: &RadarSite) -> f64 {
        match psi_rad {
            Some(psi) => self
                .rcs
                .sigma(aspect_angle(uav.r, uav.c, psi, site.r, site.c)),
            None => self.rcs.sigma_max(),
        }
    }

    /// Fused detectability `M = max_m M_m` at `uav` with heading `psi_rad` (None: `σ_max`).
    pub fn fused(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
    ) -> FusedDetection {
        let mut out = FusedDetection {
            metric: 0.0,
            radar: None,
            sigma_m2: 0.0,
            los_any: false,
        };
        for (i, site) in sites.iter().enumerate() {
            let sigma = self.sigma_towards(uav, psi_rad, site);
            let (m, los) = self.radar_metric(terrain, uav, site, sigma);
            out.los_any |= los;
            if m > out.metric {
                out = FusedDetection {
                    metric: m,
                    radar: Some(i),
                    sigma_m2: sigma,
                    los_any: out.los_any,
                };
            }
        }
        out
    }

    /// Fast hard check: true when some radar has `M_m ≥ η`. LOS is only tested for radars whose
    /// range is inside the detection range for the current RCS, so this is cheaper than
    /// [`DetectionModel::fused`] and gives the same answer as `fused(..).metric >= eta`.
    #[inline]
    pub fn exceeds(
        &self,
        terrain: &Terrain,
        uav: GridPoint3,
        psi_rad: Option<f64>,
        sites: &[RadarSite],
    ) -> bool {
        self.exceeds_memo(terrain, uav, psi_rad, sites, &mut [])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;

    fn flat() -> Terrain {
        Terrain::new(2000, 3, 30.0, vec![0.0; 6000], Georef::synthetic()).unwrap()
    }

    #[test]
    fn gates_and_fusion() {
        let t = flat();
        let dm = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
        let near = RadarSite::on_terrain(&t, 0.0, 1.0, 15.0);
        // UAV 30 km south of the radar (1000 cells) heading east (psi = 0): the radar is
        // broadside (α = π/2, σ = 1, σ_ref = 2): Metric/η = ½ (40/30)^4 ≈ 1.58 -> detected.
        let uav = GridPoint3 {
            r: 1000.0,
            c: 1.0,
            h_asl_m: 100.0,
        };
        let f = dm.fused(&t, uav, Some(0.0), &[near]);
        assert!((f.metric / dm.eta() - 0.5 * (40.0f64 / 30.0).powi(4)).abs() < 1e-9);
        assert!(dm.exceeds(&t, uav, Some(0.0), &[near]));
        // Heading at the radar (α = 0, σ = 0.1): Metric/η = 0.158 -> not detected, but LOS.
        let f = dm.fused(&t, uav, Some(-std::f64::consts::FRAC_PI_2), &[near]);
        assert!((f.metric / dm.eta() - 0.05 * (40.0f64 / 30.0).powi(4)).abs() < 1e-9 && f.los_any);
        assert!(!dm.exceeds(&t, uav, Some(-std::f64::consts::FRAC_PI_2), &[near]));
        // Beyond R_max (45 km): gated out.
        let far = GridPoint3 {
            r: 1500.0,
            c: 1.0,
            h_asl_m: 100.0,
        };
        let f = dm.fused(&t, far, None, &[near]);
        assert_eq!(f.metric, 0.0);
        assert!(!f.los_any);
        // Max fusion picks the strongest radar.
        let other = RadarSite::on_terrain(&t, 1999.0, 1.0, 15.0);
        let f = dm.fused(&t, uav, None, &[near, other]);
        assert_eq!(f.radar, Some(1));
    }

    #[test]
    fn per_radar_overrides_keep_eta_at_their_own_gate() {
        let t = flat();
        let dm = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
        // A 20 km radar: exactly η at 20 km for σ_ref (2 m²), gated out beyond.
        let site = RadarSite::on_terrain(&t, 0.0, 1.0, 15.0).with_overrides(Some(20_000.0), None);
        let at = |r: f64| GridPoint3 {
            r,
            c: 1.0,
            h_asl_m: 100.0,
        };
        let (m, los) = dm.radar_metric(&t, at(20_000.0 / 30.0), &site, 2.0);
        assert!(
            los && (m / dm.eta() - 1.0).abs() < 1e-9,
            "M/eta = {}",
            m / dm.eta()
        );
        let (m, _) = dm.radar_metric(&t, at(25_000.0 / 30.0), &site, 1.0);
        assert_eq!(m, 0.0);
        assert!(!dm.exceeds(&t, at(700.0), Some(0.0), &[site]));
        // Broadside (σ = 1 m²) it detects from 20 km · (1/2)^¼ = 16.8 km.
        assert!(!dm.exceeds(&t, at(580.0), Some(0.0), &[site]));
        assert!(dm.exceeds(&t, at(550.0), Some(0.0), &[site]));
        // A calibration RCS of 0.5 m² (against the default 2 m²) quadruples the metric of a
        // 1 m² target.
        let s2 = RadarSite::on_terrain(&t, 0.0, 1.0, 15.0).with_overrides(None, Some(0.5));
        let (m2, _) = dm.radar_metric(&t, at(1000.0), &s2, 1.0);
        let (m1, _) = dm.radar_metric(
            &t,
            at(1000.0),
            &RadarSite::on_terrain(&t, 0.0, 1.0, 15.0),
            1.0,
        );
        assert!((m2 / m1 - 4.0).abs() < 1e-9);
    }

    #[test]
    fn los_memo_answers_like_the_terrain_at_every_altitude() {
        // A ridge between radar and target: the target is masked below some altitude only.
        let mut z = vec![0.0f32; 60 * 60];
        for r in 0..60 {
            z[r * 60 + 30] = 120.0;
        }
        let t = Terrain::new(60, 60, 30.0, z, Georef::synthetic()).unwrap();
        let site = RadarSite::on_terrain(&t, 30.0, 5.0, 15.0);
        let mut memo = LosMemo::default();
        let mut seen = (false, false);
        // Altitudes in a scrambled order, so that answers come from memory as well.
        for k in 0..400 {
            let h = ((k * 7919) % 400) as f64;
            let uav = GridPoint3 {
                r: 30.0,
                c: 55.0,
                h_asl_m: h,
            };
            let direct = t.line_of_sight(site.point(), uav, 0.0);
            assert_eq!(memo.line_of_sight(&t, &site, uav, 0.0), direct, "h = {h}");
            seen = (seen.0 | direct, seen.1 | !direct);
        }
        assert!(seen.0 && seen.1, "both outcomes occur");
        assert!(memo.blocked_to < memo.visible_from);
    }

    #[test]
    fn max_metric_and_exceeds_agree_with_fused_for_any_number_of_sites() {
        use rand::{Rng, SeedableRng};
        // Rolling hills (masking somewhere, visibility elsewhere), 6 x 6 km.
        let (rows, cols) = (200, 200);
        let z: Vec<f32> = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f32, (i % cols) as f32);
                150.0 * ((r / 17.0).sin() * (c / 23.0).cos()) + 150.0
            })
            .collect();
        let t = Terrain::new(rows, cols, 30.0, z, Georef::synthetic()).unwrap();
        let dm = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0)
            .with_masking_margin(15.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut visible, mut masked) = (0, 0);
        for n_sites in [1usize, 3, 17, 70] {
            let sites: Vec<RadarSite> = (0..n_sites)
                .map(|_| {
                    RadarSite::on_terrain(
                        &t,
                        rng.random_range(0.0..199.0),
                        rng.random_range(0.0..199.0),
                        15.0,
                    )
                })
                .collect();
            for _ in 0..300 {
                let (r, c) = (rng.random_range(0.0..199.0), rng.random_range(0.0..199.0));
                let psi = rng.random_range(-3.1..3.1);
                let mut memo = vec![LosMemo::default(); n_sites];
                // Several altitudes at one position, highest first, sharing the memo.
                for k in (0..4).rev() {
                    let uav = GridPoint3 {
                        r,
                        c,
                        h_asl_m: t.elevation(r, c) + 35.0 + 70.0 * k as f64,
                    };
                    let fused = dm.fused(&t, uav, Some(psi), &sites).metric;
                    assert_eq!(dm.max_metric(&t, uav, Some(psi), &sites), fused);
                    assert_eq!(
                        dm.max_metric_memo(&t, uav, Some(psi), &sites, &mut memo),
                        fused
                    );
                    assert_eq!(dm.exceeds(&t, uav, Some(psi), &sites), fused >= dm.eta());
                    if fused > 0.0 {
                        visible += 1;
                    } else {
                        masked += 1;
                    }
                }
            }
        }
        assert!(
            visible > 100 && masked > 100,
            "{visible} visible, {masked} masked"
        );
    }
}
