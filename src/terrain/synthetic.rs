//! Deterministic synthetic mountain terrain (the embedded default scenario's terrain).
//!
//! A dome-shaped belt of ridged fractal mountains runs west -> east between two low plains
//! (north and south edges). Meandering valleys are carved through the belt with a flat floor and a gentle
//! longitudinal gradient, deep enough that the surrounding ridges mask a low-flying aircraft
//! from radars on the plains. Everything is a function of the parameters and `seed`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::Terrain;
use crate::geo::Georef;

/// Parameters of the synthetic terrain generator (all lengths in metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticTerrain {
    /// Number of rows (north -> south).
    pub rows: usize,
    /// Number of columns (west -> east).
    pub cols: usize,
    /// Cell size [m].
    pub cell_size_m: f64,
    /// RNG seed.
    pub seed: u64,
    /// Elevation of the plains [m].
    pub plain_elevation_m: f64,
    /// Mountain relief above the plains at the belt centre [m].
    pub relief_m: f64,
    /// Half-width of the mountain belt, as a fraction of the map height (0..0.5).
    pub belt_half_width_frac: f64,
    /// Valley centre lines: north coordinate of each valley as a fraction of the map height.
    pub valley_y_frac: Vec<f64>,
    /// Valley floor elevation at the west and east edges [m].
    pub valley_floor_m: [f64; 2],
    /// Half-width of the flat valley floor [m].
    pub valley_floor_half_width_m: f64,
    /// Horizontal width of the valley walls [m].
    pub valley_wall_width_m: f64,
    /// Meander amplitude [m].
    pub meander_amplitude_m: f64,
    /// Meander wavelength [m].
    pub meander_wavelength_m: f64,
    /// Wavelength of the largest noise octave [m].
    pub noise_wavelength_m: f64,
}

impl Default for SyntheticTerrain {
    fn default() -> Self {
        SyntheticTerrain {
            rows: 1200,
            cols: 1600,
            cell_size_m: 30.0,
            seed: 7,
            plain_elevation_m: 300.0,
            relief_m: 1500.0,
            belt_half_width_frac: 0.45,
            valley_y_frac: vec![0.5],
            valley_floor_m: [700.0, 820.0],
            valley_floor_half_width_m: 450.0,
            valley_wall_width_m: 1800.0,
            meander_amplitude_m: 3500.0,
            meander_wavelength_m: 26000.0,
            noise_wavelength_m: 9000.0,
        }
    }
}

/// Invalid generator parameters.
#[derive(Debug, thiserror::Error)]
#[error("synthetic terrain: invalid {field} = {value}")]
pub struct SyntheticTerrainError {
    /// Parameter name.
    pub field: &'static str,
    /// Offending value.
    pub value: String,
}

/// One octave of value noise on a lattice with bilinear-quintic interpolation.
struct Lattice {
    n_r: usize,
    n_c: usize,
    v: Vec<f64>,
    spacing: f64,
}

impl Lattice {
    fn new(rng: &mut ChaCha8Rng, h: f64, w: f64, spacing: f64) -> Self {
        let n_r = (h / spacing).ceil() as usize + 2;
        let n_c = (w / spacing).ceil() as usize + 2;
        let v = (0..n_r * n_c).map(|_| rng.random::<f64>()).collect();
        Lattice {
            n_r,
            n_c,
            v,
            spacing,
        }
    }
    fn sample(&self, y: f64, x: f64) -> f64 {
        let fy = y / self.spacing;
        let fx = x / self.spacing;
        let (i, j) = (
            (fy.floor() as usize).min(self.n_r - 2),
            (fx.floor() as usize).min(self.n_c - 2),
        );
        let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
        let (a, b) = (fade(fy - i as f64), fade(fx - j as f64));
        let at = |r: usize, c: usize| self.v[r * self.n_c + c];
        (1.0 - a) * (1.0 - b) * at(i, j)
            + a * (1.0 - b) * at(i + 1, j)
            + (1.0 - a) * b * at(i, j + 1)
            + a * b * at(i + 1, j + 1)
    }
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl SyntheticTerrain {
    /// Checks the parameters, naming the first bad one.
    pub fn validate(&self) -> Result<(), SyntheticTerrainError> {
        let bad = |field: &'static str, value: String| Err(SyntheticTerrainError { field, value });
        if !(2..=20_000).contains(&self.rows) {
            return bad("rows", self.rows.to_string());
        }
        if !(2..=20_000).contains(&self.cols) {
            return bad("cols", self.cols.to_string());
        }
        if self.rows * self.cols > super::MAX_CELLS {
            return bad(
                "rows",
                format!(
                    "{} x {} cells (limit {})",
                    self.rows,
                    self.cols,
                    super::MAX_CELLS
                ),
            );
        }
        if !(self.cell_size_m.is_finite() && (0.1..=10_000.0).contains(&self.cell_size_m)) {
            return bad(
                "cell_size_m",
                format!("{} (need 0.1 to 10000 m)", self.cell_size_m),
            );
        }
        for (f, v) in [
            ("valley_wall_width_m", self.valley_wall_width_m),
            ("meander_wavelength_m", self.meander_wavelength_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, v.to_string());
            }
        }
        // The finest noise octave has a lattice spacing of noise_wavelength_m / 32: at least
        // half a cell, so the lattices stay within 4 x the grid's size.
        if !(self.noise_wavelength_m.is_finite()
            && self.noise_wavelength_m >= 16.0 * self.cell_size_m)
        {
            return bad(
                "noise_wavelength_m",
                format!(
                    "{} (need >= 16 x cell_size_m = {} m)",
                    self.noise_wavelength_m,
                    16.0 * self.cell_size_m
                ),
            );
        }
        for (f, v) in [
            ("relief_m", self.relief_m),
            ("valley_floor_half_width_m", self.valley_floor_half_width_m),
            ("meander_amplitude_m", self.meander_amplitude_m),
        ] {
            if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
                return bad(f, format!("{v} (need 0 to 1e6 m)"));
            }
        }
        let (lo, hi) = super::ELEVATION_RANGE_M;
        for (f, v) in [
            ("plain_elevation_m", self.plain_elevation_m),
            (
                "plain_elevation_m + relief_m",
                self.plain_elevation_m + self.relief_m,
            ),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(f, format!("{v} (plausible elevations: {lo} to {hi} m)"));
            }
        }
        if !self.plain_elevation_m.is_finite() {
            return bad("plain_elevation_m", self.plain_elevation_m.to_string());
        }
        if !(self.belt_half_width_frac > 0.0 && self.belt_half_width_frac <= 0.5) {
            return bad(
                "belt_half_width_frac",
                self.belt_half_width_frac.to_string(),
            );
        }
        if let Some(v) = self
            .valley_y_frac
            .iter()
            .find(|v| !(0.0..=1.0).contains(*v))
        {
            return bad("valley_y_frac", v.to_string());
        }
        if self.valley_floor_m.iter().any(|v| !(lo..=hi).contains(v)) {
            return bad("valley_floor_m", format!("{:?}", self.valley_floor_m));
        }
        Ok(())
    }

    /// North coordinate [m] of valley `k`'s centre line at east coordinate `x` [m].
    pub fn valley_center_y_m(&self, k: usize, x_m: f64) -> f64 {
        let h = (self.rows - 1) as f64 * self.cell_size_m;
        let phase = 0.9 * k as f64 + (self.seed % 97) as f64 * 0.1;
        let w = std::f64::consts::TAU / self.meander_wavelength_m;
        self.valley_y_frac[k] * h
            + self.meander_amplitude_m * (w * x_m + phase).sin()
            + 0.35 * self.meander_amplitude_m * (2.3 * w * x_m + 1.7 * phase).sin()
    }

    /// Generates the terrain.
    pub fn generate(&self) -> Result<Terrain, SyntheticTerrainError> {
        self.validate()?;
        let s = self.cell_size_m;
        let h = (self.rows - 1) as f64 * s;
        let w = (self.cols - 1) as f64 * s;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let octaves: Vec<Lattice> = (0..6)
            .map(|o| Lattice::new(&mut rng, h, w, self.noise_wavelength_m / 2f64.powi(o)))
            .collect();
        let mut z = Vec::with_capacity(self.rows * self.cols);
        for r in 0..self.rows {
            let y = (self.rows - 1 - r) as f64 * s;
            // Belt envelope: a dome, highest along the axis, falling to 0 at the plains, so
            // the crests next to the valleys are the high ground seen from the plains.
            let dy = ((y - 0.5 * h) / (self.belt_half_width_frac * h)).abs();
            let belt = 1.0 - smoothstep(dy);
            for c in 0..self.cols {
                let x = c as f64 * s;
                let (mut n, mut amp, mut norm) = (0.0, 1.0, 0.0);
                for (o, lat) in octaves.iter().enumerate() {
                    let v = lat.sample(y, x);
                    // Ridged octaves at the large scales give sharp crests.
                    let v = if o < 3 {
                        1.0 - (2.0 * v - 1.0).abs()
                    } else {
                        v
                    };
                    n += amp * v;
                    norm += amp;
                    amp *= 0.5;
                }
                let n = n / norm;
                let mut elev =
                    self.plain_elevation_m + belt * self.relief_m * (0.45 + 0.55 * n) + 40.0 * n;
                let floor = self.valley_floor_m[0]
                    + (self.valley_floor_m[1] - self.valley_floor_m[0]) * (x / w);
                for k in 0..self.valley_y_frac.len() {
                    let d = (y - self.valley_center_y_m(k, x)).abs();
                    let t =
                        smoothstep((d - self.valley_floor_half_width_m) / self.valley_wall_width_m);
                    let carved = floor + 8.0 * n + (elev - floor) * t;
                    if carved < elev {
                        elev = carved;
                    }
                }
                z.push(elev as f32);
            }
        }
        Ok(
            Terrain::new(self.rows, self.cols, s, z, Georef::synthetic())
                .expect("generator output is a valid grid"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_seed_dependent() {
        let p = SyntheticTerrain {
            rows: 60,
            cols: 80,
            ..Default::default()
        };
        let a = p.generate().unwrap();
        let b = p.generate().unwrap();
        assert_eq!(a.samples(), b.samples());
        let c = SyntheticTerrain { seed: 8, ..p }.generate().unwrap();
        assert_ne!(a.samples(), c.samples());
    }

    #[test]
    fn valley_floor_is_low_and_gentle() {
        let p = SyntheticTerrain::default();
        let t = p.generate().unwrap();
        let g = *t.geometry();
        let mut prev: Option<f64> = None;
        for i in 0..50 {
            let x = i as f64 * 900.0;
            let y = p.valley_center_y_m(0, x);
            let gp = g.to_grid(crate::geo::MapPoint { x_m: x, y_m: y });
            let z = t.elevation(gp.r, gp.c);
            assert!(z < 900.0, "valley floor at x={x} is {z}");
            if let Some(pz) = prev {
                // Gradient along the floor below 3 %.
                assert!((z - pz).abs() < 0.03 * 900.0 + 20.0);
            }
            prev = Some(z);
        }
        assert!(t.max_elevation_m() > 1500.0);
    }

    #[test]
    fn rejects_bad_parameters() {
        let e = SyntheticTerrain {
            cell_size_m: -1.0,
            ..Default::default()
        }
        .generate()
        .unwrap_err();
        assert_eq!(e.field, "cell_size_m");
    }
}
