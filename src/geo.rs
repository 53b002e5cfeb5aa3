//! Frames and projections: grid `(r, c)` <-> ENU `map` metres <-> the DEM's own CRS.
//!
//! The `map` frame (REP-103 ENU, metres): origin at the centre of the south-west DEM cell
//! (row `rows-1`, column `0`), `x` east along columns, `y` north against rows:
//! `x = c * s`, `y = (rows - 1 - r) * s`. Its position in the DEM's CRS is [`Georef`].

use serde::Serialize;

/// Wraps an angle into `(−π, π]` [rad].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut w = a.rem_euclid(TAU);
    if w > PI {
        w -= TAU;
    }
    w
}

/// Metres per degree of latitude and of longitude at `lat_deg` (the series of the WGS84
/// ellipsoid used by `terrain::geotiff` to resample geographic DEMs and by `geodesy` to invert
/// that grid).
pub fn metres_per_degree(lat_deg: f64) -> (f64, f64) {
    let p = lat_deg.to_radians();
    let m_lat = 111_132.954 - 559.822 * (2.0 * p).cos() + 1.175 * (4.0 * p).cos();
    let m_lon = 111_412.84 * p.cos() - 93.5 * (3.0 * p).cos();
    (m_lat, m_lon)
}

/// A point in continuous grid coordinates (cell units; row southwards, column eastwards).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GridPoint {
    /// Row coordinate (cells, grows southwards).
    pub r: f64,
    /// Column coordinate (cells, grows eastwards).
    pub c: f64,
}

/// A point in the ENU `map` frame (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapPoint {
    /// East coordinate [m].
    pub x_m: f64,
    /// North coordinate [m].
    pub y_m: f64,
}

/// How the DEM's grid is tied to the Earth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum CrsKind {
    /// A projected CRS in metres (e.g. UTM); `epsg` is its code when the file gives one.
    Projected {
        /// EPSG code of the projected CRS, if known.
        epsg: Option<u32>,
    },
    /// A geographic CRS resampled to a local equirectangular metric grid centred at
    /// (`lat0_deg`, `lon0_deg`).
    LocalFromGeographic {
        /// EPSG code of the geographic CRS, if known.
        epsg: Option<u32>,
        /// Latitude of the tangent point [deg].
        lat0_deg: f64,
        /// Longitude of the tangent point [deg].
        lon0_deg: f64,
    },
    /// No georeference (synthetic terrain).
    Synthetic,
}

/// Position of the map origin in the DEM's CRS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Georef {
    /// CRS description.
    pub crs: CrsKind,
    /// CRS easting of the map origin [m] (local tangent-plane metres for geographic input).
    pub origin_easting_m: f64,
    /// CRS northing of the map origin [m].
    pub origin_northing_m: f64,
}

impl Georef {
    /// A georeference for synthetic terrain: the CRS coordinates equal map coordinates.
    pub fn synthetic() -> Self {
        Georef {
            crs: CrsKind::Synthetic,
            origin_easting_m: 0.0,
            origin_northing_m: 0.0,
        }
    }
}

/// Grid geometry: size and cell size, with the grid <-> map conversions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GridGeometry {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Cell size `s` [m/cell].
    pub cell_size_m: f64,
}

impl GridGeometry {
    /// Grid -> map.
    pub fn to_map(&self, p: GridPoint) -> MapPoint {
        MapPoint {
            x_m: p.c * self.cell_size_m,
            y_m: (self.rows as f64 - 1.0 - p.r) * self.cell_size_m,
        }
    }
    /// Map -> grid.
    pub fn to_grid(&self, p: MapPoint) -> GridPoint {
        GridPoint {
            r: self.rows as f64 - 1.0 - p.y_m / self.cell_size_m,
            c: p.x_m / self.cell_size_m,
        }
    }
    /// True when `(r, c)` lies inside the sampled area `[0, rows-1] x [0, cols-1]`.
    pub fn contains(&self, r: f64, c: f64) -> bool {
        r >= 0.0 && c >= 0.0 && r <= (self.rows - 1) as f64 && c <= (self.cols - 1) as f64
    }
    /// Map extent `(x_max_m, y_max_m)`; the minimum is `(0, 0)`.
    pub fn extent_m(&self) -> (f64, f64) {
        (
            (self.cols - 1) as f64 * self.cell_size_m,
            (self.rows - 1) as f64 * self.cell_size_m,
        )
    }
}

/// Grid heading `psi` (from +column towards +row, clockwise on a north-up map) -> ENU yaw
/// (counter-clockwise from east) [rad].
pub fn grid_heading_to_enu_yaw(psi_rad: f64) -> f64 {
    wrap_angle(-psi_rad)
}

/// ENU yaw [rad] -> grid heading `psi` [rad].
pub fn enu_yaw_to_grid_heading(yaw_rad: f64) -> f64 {
    wrap_angle(-yaw_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_map_round_trip_and_orientation() {
        let g = GridGeometry {
            rows: 11,
            cols: 21,
            cell_size_m: 30.0,
        };
        // GIVEN the south-west cell centre WHEN converted THEN it is the origin.
        let o = g.to_map(GridPoint { r: 10.0, c: 0.0 });
        assert_eq!((o.x_m, o.y_m), (0.0, 0.0));
        // Row 0 is the north edge.
        let n = g.to_map(GridPoint { r: 0.0, c: 2.0 });
        assert_eq!((n.x_m, n.y_m), (60.0, 300.0));
        let back = g.to_grid(n);
        assert!((back.r - 0.0).abs() < 1e-12 && (back.c - 2.0).abs() < 1e-12);
    }

    #[test]
    fn heading_conversion() {
        // psi = +pi/2 points along +row = south; ENU yaw of south is -pi/2.
        assert!(
            (grid_heading_to_enu_yaw(std::f64::consts::FRAC_PI_2) + std::f64::consts::FRAC_PI_2)
                .abs()
                < 1e-12
        );
        assert!((enu_yaw_to_grid_heading(0.3) + 0.3).abs() < 1e-12);
    }
}
