//! Radar positions over time as the planners see them.

use super::{RadarSite, RadarTrack, TRACK_CONFIDENCE_SIGMAS};
use crate::terrain::Terrain;

/// Where the radars are (or are predicted to be) at a time: grid sites with antenna altitude.
pub trait Forecast: Sync {
    /// Fills `out` with the radar sites at time `t_s` (cleared first).
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>);
    /// A bound of how fast site `index` moves horizontally [m/s] (its antenna stays at a
    /// constant height above the terrain); used by the continuous certification.
    fn speed_bound_m_s(&self, index: usize) -> f64;
    /// Radius [m] around site `index`'s position at `t_s` within which the radar may actually
    /// be (track age and accuracy); 0 (the default): exactly there.
    fn uncertainty_m(&self, _index: usize, _t_s: f64) -> f64 {
        0.0
    }
    /// A bound of how fast [`Forecast::uncertainty_m`] of site `index` changes [m/s]
    /// (required: [`UncertainCover`] moves its ring sites by it).
    fn uncertainty_growth_m_s(&self, index: usize) -> f64;
    /// A disc known to hold radar `index` at `t_s` that is not centred on its forecast
    /// position (see [`ReachDisc`]); `None` (the default): the disc of
    /// [`Forecast::uncertainty_m`] around the forecast position is the only one known. Either
    /// `Some` at every time or at none.
    fn reach_disc(&self, _index: usize, _t_s: f64) -> Option<ReachDisc> {
        None
    }
}

/// Where a radar of known maximum speed may be: within `radius_m` of its observed position,
/// the observation's error (`3σ`) plus the maximum speed times the track's age. It lies inside
/// the disc around the forecast position ([`RadarTrack::uncertainty_m`], which must also cover
/// how far the forecast itself moves) and has at most half its radius when the forecast moves
/// at the maximum speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachDisc {
    /// Centre, grid row [cells] (fixed in time).
    pub r: f64,
    /// Centre, grid column [cells].
    pub c: f64,
    /// Radius at the time asked [m].
    pub radius_m: f64,
    /// A bound of how fast the radius grows [m/s].
    pub growth_m_s: f64,
}

/// A forecast from tracks: each track's prediction, placed on the terrain. Predicted positions
/// outside the map are clamped to its edge (the radar is assumed to stop there).
pub struct TrackForecast<'a> {
    terrain: &'a Terrain,
    tracks: &'a [RadarTrack],
}

impl<'a> TrackForecast<'a> {
    /// A forecast of `tracks` on `terrain`.
    pub fn new(terrain: &'a Terrain, tracks: &'a [RadarTrack]) -> Self {
        TrackForecast { terrain, tracks }
    }
}

impl Forecast for TrackForecast<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        let g = self.terrain.geometry();
        for tr in self.tracks {
            let p = g.to_grid(tr.predict(t_s));
            let r = p.r.clamp(0.0, (g.rows - 1) as f64);
            let c = p.c.clamp(0.0, (g.cols - 1) as f64);
            out.push(
                RadarSite::on_terrain(self.terrain, r, c, tr.antenna_agl_m)
                    .with_overrides(tr.r_max_m, tr.sigma_ref_m2),
            );
        }
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        // Clamping to the map edge only slows a prediction down.
        self.tracks
            .get(index)
            .map_or(0.0, RadarTrack::speed_bound_m_s)
    }

    fn uncertainty_m(&self, index: usize, t_s: f64) -> f64 {
        self.tracks
            .get(index)
            .map_or(0.0, |tr| tr.uncertainty_m(t_s))
    }

    fn uncertainty_growth_m_s(&self, index: usize) -> f64 {
        self.tracks
            .get(index)
            .map_or(0.0, RadarTrack::uncertainty_growth_m_s)
    }

    fn reach_disc(&self, index: usize, t_s: f64) -> Option<ReachDisc> {
        let tr = self.tracks.get(index)?;
        let vmax = tr.uncertainty.max_speed_m_s?;
        let g = self.terrain.geometry();
        let p = g.to_grid(tr.position);
        // An observation off the map has no centre on it: the forecast's disc stands.
        let on_map = (0.0..=(g.rows - 1) as f64).contains(&p.r)
            && (0.0..=(g.cols - 1) as f64).contains(&p.c);
        (on_map && vmax.is_finite() && vmax >= 0.0).then(|| ReachDisc {
            r: p.r,
            c: p.c,
            radius_m: TRACK_CONFIDENCE_SIGMAS * tr.uncertainty.position_sigma_m
                + vmax * (t_s - tr.t_obs_s).abs(),
            growth_m_s: vmax,
        })
    }
}

/// A fixed set of sites (static radars; tests).
pub struct StaticForecast(pub Vec<RadarSite>);

impl Forecast for StaticForecast {
    fn sites_at(&self, _t_s: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        out.extend_from_slice(&self.0);
    }

    fn speed_bound_m_s(&self, _index: usize) -> f64 {
        0.0
    }

    fn uncertainty_growth_m_s(&self, _index: usize) -> f64 {
        0.0
    }
}

/// Another forecast whose uncertain radars (an uncertainty radius or growth above zero at
/// `t_s`) are known only within a constant radius: their uncertainty at `t_s` plus their
/// growth over `guard_s` seconds, at every time. What the Risk-A* search and the reference's
/// certificate see with `planner.uncertainty_guard_s` (through an [`UncertainCover`]): the
/// MPC checks the tail of its horizon against each radar's cover grown that far ahead, so a
/// reference that passes where a radar moving `guard_s` seconds could see it leaves the MPC no
/// rollout that follows it. Exact radars stay exact.
pub struct GuardedForecast<'a> {
    inner: &'a dyn Forecast,
    radius_m: Vec<f64>,
}

impl<'a> GuardedForecast<'a> {
    /// The guard of `inner`: radii decided at `t_s`, grown over `guard_s` [s].
    pub fn new(inner: &'a dyn Forecast, t_s: f64, guard_s: f64) -> Self {
        let mut probe = Vec::new();
        inner.sites_at(t_s, &mut probe);
        let radius_m = (0..probe.len())
            .map(|i| {
                let rho = inner.uncertainty_m(i, t_s).max(0.0);
                let g = inner.uncertainty_growth_m_s(i).max(0.0);
                if rho > 0.0 || g > 0.0 {
                    rho + g * guard_s.max(0.0)
                } else {
                    0.0
                }
            })
            .collect();
        GuardedForecast { inner, radius_m }
    }

    /// Whether any radar is guarded (else the guard is the inner forecast).
    pub fn any_guarded(&self) -> bool {
        self.radius_m.iter().any(|&r| r > 0.0)
    }
}

impl Forecast for GuardedForecast<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        self.inner.sites_at(t_s, out);
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        self.inner.speed_bound_m_s(index)
    }

    fn uncertainty_m(&self, index: usize, _t_s: f64) -> f64 {
        self.radius_m.get(index).copied().unwrap_or(0.0)
    }

    fn uncertainty_growth_m_s(&self, _index: usize) -> f64 {
        0.0
    }
}

/// Another forecast's radar positions taken as exact (no uncertainty radius): what the
/// continuous check certifies beyond the MPC's `uncertain_horizon_s`.
pub struct PointForecast<'a>(pub &'a dyn Forecast);

impl Forecast for PointForecast<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        self.0.sites_at(t_s, out);
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        self.0.speed_bound_m_s(index)
    }

    fn uncertainty_growth_m_s(&self, _index: usize) -> f64 {
        0.0
    }
}

/// Sites per uncertain radar in an [`UncertainCover`]: the centre and a ring of six.
pub const COVER_SITES: usize = 7;

/// Another forecast with every uncertain radar (a radius or a growth above zero when the cover
/// is made) replaced by the seven discs that cover its uncertainty disc: the centre and six at
/// `ρ(t) √3 / 2`, 60° apart, each of radius `ρ(t) / 2` (the optimal 7-disc covering of a
/// disc), antennas as high above the terrain there. At every instant the true radar lies in one
/// of them, so a path certified clear of all seven (each with its radius) is clear of the radar
/// — and the point checks, which see the seven positions, already avoid paths that only the
/// centre leaves unexposed. Exact radars pass through unchanged and in order: with none
/// uncertain the cover is the forecast itself.
pub struct UncertainCover<'a> {
    inner: &'a dyn Forecast,
    terrain: &'a Terrain,
    /// Per inner radar: whether it is covered.
    covered: Vec<bool>,
    /// Per inner radar: whether its cover is of its [`ReachDisc`] (else of the disc around
    /// its forecast position).
    reach: Vec<bool>,
    /// Per site here: its inner radar and ring position (0 = centre, 1..=6 the ring).
    sites: Vec<(usize, usize)>,
}

impl<'a> UncertainCover<'a> {
    /// The cover of `inner` on `terrain`; which radars are uncertain is decided at `t_s`.
    pub fn new(inner: &'a dyn Forecast, terrain: &'a Terrain, t_s: f64) -> Self {
        let mut probe = Vec::new();
        inner.sites_at(t_s, &mut probe);
        let (mut covered, mut reach, mut sites) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..probe.len() {
            let c = inner.uncertainty_m(i, t_s) > 0.0 || inner.uncertainty_growth_m_s(i) > 0.0;
            covered.push(c);
            reach.push(c && inner.reach_disc(i, t_s).is_some());
            let n = if c { COVER_SITES } else { 1 };
            sites.extend((0..n).map(|k| (i, k)));
        }
        UncertainCover {
            inner,
            terrain,
            covered,
            reach,
            sites,
        }
    }

    /// Whether any radar is covered (else the cover is the inner forecast).
    pub fn any_covered(&self) -> bool {
        self.covered.iter().any(|&c| c)
    }

    /// The inner radar of site `index`.
    pub fn radar_of(&self, index: usize) -> usize {
        self.sites.get(index).map_or(index, |s| s.0)
    }

    /// Inner radar `i`'s reach disc at `t_s` when its cover is of it.
    fn reach_of(&self, i: usize, t_s: f64) -> Option<ReachDisc> {
        if self.reach[i] {
            self.inner.reach_disc(i, t_s)
        } else {
            None
        }
    }

    /// Radius [m] of the disc covered for inner radar `i` at `t_s`: its reach disc's, or its
    /// uncertainty around the forecast position.
    fn radius_of(&self, i: usize, t_s: f64) -> f64 {
        match self.reach_of(i, t_s) {
            Some(d) => d.radius_m,
            None => self.inner.uncertainty_m(i, t_s),
        }
    }

    /// How fast the covered disc of inner radar `i` grows [m/s].
    fn growth_of(&self, i: usize) -> f64 {
        match self.reach_of(i, 0.0) {
            Some(d) => d.growth_m_s,
            None => self.inner.uncertainty_growth_m_s(i),
        }
    }

    /// Grid offset (rows, cols) of ring position `k` at radius `ring` [cells].
    fn ring_offset(k: usize, ring: f64) -> (f64, f64) {
        if k == 0 {
            return (0.0, 0.0);
        }
        let a = std::f64::consts::FRAC_PI_3 * k as f64;
        (ring * a.sin(), ring * a.cos())
    }
}

impl Forecast for UncertainCover<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        self.inner.sites_at(t_s, out);
        if !self.any_covered() {
            return;
        }
        let inner = std::mem::take(out);
        let cell = self.terrain.cell_size_m();
        for (i, s) in inner.iter().enumerate() {
            if !self.covered.get(i).copied().unwrap_or(false) {
                out.push(*s);
                continue;
            }
            let agl = s.antenna_asl_m - self.terrain.elevation(s.r, s.c);
            let centre = match self.reach_of(i, t_s) {
                Some(d) => (d.r, d.c),
                None => (s.r, s.c),
            };
            let ring = self.radius_of(i, t_s).max(0.0) / cell * 3f64.sqrt() / 2.0;
            for k in 0..COVER_SITES {
                let (dr, dc) = Self::ring_offset(k, ring);
                let (r, c) = (centre.0 + dr, centre.1 + dc);
                out.push(RadarSite {
                    r,
                    c,
                    antenna_asl_m: self.terrain.elevation(r, c) + agl,
                    ..*s
                });
            }
        }
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        let Some(&(i, k)) = self.sites.get(index) else {
            return 0.0;
        };
        if !self.covered[i] {
            return self.inner.speed_bound_m_s(i);
        }
        // A reach disc's centre stays at the observation.
        let v = if self.reach[i] {
            0.0
        } else {
            self.inner.speed_bound_m_s(i)
        };
        if k == 0 {
            v
        } else {
            // The ring point also moves outwards as the radius grows.
            (v + 3f64.sqrt() / 2.0 * self.growth_of(i)) * (1.0 + 1e-9)
        }
    }

    fn uncertainty_m(&self, index: usize, t_s: f64) -> f64 {
        match self.sites.get(index) {
            Some(&(i, _)) if self.covered[i] => 0.5 * self.radius_of(i, t_s) * (1.0 + 1e-6),
            Some(&(i, _)) => self.inner.uncertainty_m(i, t_s),
            None => 0.0,
        }
    }

    fn uncertainty_growth_m_s(&self, index: usize) -> f64 {
        match self.sites.get(index) {
            Some(&(i, _)) if self.covered[i] => 0.5 * self.growth_of(i) * (1.0 + 1e-6),
            Some(&(i, _)) => self.inner.uncertainty_growth_m_s(i),
            None => 0.0,
        }
    }
}
