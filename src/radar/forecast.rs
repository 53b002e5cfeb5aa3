//! Radar positions over time as the planners see them.

use super::{RadarSite, RadarTrack};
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
/// `t0_s`) are known only within their uncertainty at `t0_s` grown by their growth rate over
/// `min(|t − t0|, guard_s)`: what the MPC, at `t0_s`, checks the tail of its horizon against
/// (`mpc.uncertain_tail: cover`, the cover grown with the time ahead), held beyond `guard_s`
/// (the MPC's horizon) — every later place is checked so when the aircraft is `guard_s`
/// away. The Risk-A* search and the reference's certificate see it with
/// `planner.uncertainty_guard_s` (through an [`UncertainCover`]). Exact radars stay exact.
pub struct GuardedForecast<'a> {
    inner: &'a dyn Forecast,
    t0_s: f64,
    guard_s: f64,
    /// Per radar: its uncertainty at `t0_s` [m] and growth rate [m/s]; `None`: exact.
    radius: Vec<Option<(f64, f64)>>,
}

impl<'a> GuardedForecast<'a> {
    /// The guard of `inner` from `t0_s` over `guard_s` [s].
    pub fn new(inner: &'a dyn Forecast, t0_s: f64, guard_s: f64) -> Self {
        let mut probe = Vec::new();
        inner.sites_at(t0_s, &mut probe);
        let radius = (0..probe.len())
            .map(|i| {
                let rho = inner.uncertainty_m(i, t0_s).max(0.0);
                let g = inner.uncertainty_growth_m_s(i).max(0.0);
                (rho > 0.0 || g > 0.0).then_some((rho, g))
            })
            .collect();
        GuardedForecast {
            inner,
            t0_s,
            guard_s: guard_s.max(0.0),
            radius,
        }
    }

    /// Whether any radar is guarded (else the guard is the inner forecast).
    pub fn any_guarded(&self) -> bool {
        self.radius.iter().any(Option::is_some)
    }
}

impl Forecast for GuardedForecast<'_> {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        self.inner.sites_at(t_s, out);
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        self.inner.speed_bound_m_s(index)
    }

    fn uncertainty_m(&self, index: usize, t_s: f64) -> f64 {
        match self.radius.get(index).copied().flatten() {
            Some((rho, g)) => rho + g * (t_s - self.t0_s).abs().min(self.guard_s),
            None => 0.0,
        }
    }

    fn uncertainty_growth_m_s(&self, index: usize) -> f64 {
        self.radius
            .get(index)
            .copied()
            .flatten()
            .map_or(0.0, |(_, g)| g)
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
    /// Per site here: its inner radar and ring position (0 = centre, 1..=6 the ring).
    sites: Vec<(usize, usize)>,
}

impl<'a> UncertainCover<'a> {
    /// The cover of `inner` on `terrain`; which radars are uncertain is decided at `t_s`.
    pub fn new(inner: &'a dyn Forecast, terrain: &'a Terrain, t_s: f64) -> Self {
        let mut probe = Vec::new();
        inner.sites_at(t_s, &mut probe);
        let (mut covered, mut sites) = (Vec::new(), Vec::new());
        for i in 0..probe.len() {
            let c = inner.uncertainty_m(i, t_s) > 0.0 || inner.uncertainty_growth_m_s(i) > 0.0;
            covered.push(c);
            let n = if c { COVER_SITES } else { 1 };
            sites.extend((0..n).map(|k| (i, k)));
        }
        UncertainCover {
            inner,
            terrain,
            covered,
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
            let ring = self.inner.uncertainty_m(i, t_s).max(0.0) / cell * 3f64.sqrt() / 2.0;
            for k in 0..COVER_SITES {
                let (dr, dc) = Self::ring_offset(k, ring);
                out.push(RadarSite {
                    r: s.r + dr,
                    c: s.c + dc,
                    antenna_asl_m: self.terrain.elevation(s.r + dr, s.c + dc) + agl,
                    ..*s
                });
            }
        }
    }

    fn speed_bound_m_s(&self, index: usize) -> f64 {
        let Some(&(i, k)) = self.sites.get(index) else {
            return 0.0;
        };
        let v = self.inner.speed_bound_m_s(i);
        if k == 0 || !self.covered[i] {
            v
        } else {
            // The ring point also moves outwards as the radius grows.
            (v + 3f64.sqrt() / 2.0 * self.inner.uncertainty_growth_m_s(i)) * (1.0 + 1e-9)
        }
    }

    fn uncertainty_m(&self, index: usize, t_s: f64) -> f64 {
        match self.sites.get(index) {
            Some(&(i, _)) if self.covered[i] => {
                0.5 * self.inner.uncertainty_m(i, t_s) * (1.0 + 1e-6)
            }
            Some(&(i, _)) => self.inner.uncertainty_m(i, t_s),
            None => 0.0,
        }
    }

    fn uncertainty_growth_m_s(&self, index: usize) -> f64 {
        match self.sites.get(index) {
            Some(&(i, _)) if self.covered[i] => {
                0.5 * self.inner.uncertainty_growth_m_s(i) * (1.0 + 1e-6)
            }
            Some(&(i, _)) => self.inner.uncertainty_growth_m_s(i),
            None => 0.0,
        }
    }
}
