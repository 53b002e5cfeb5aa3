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
}
