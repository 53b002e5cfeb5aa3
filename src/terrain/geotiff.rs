//! GeoTIFF DEM reading and writing with the `tiff` crate.
//!
//! Supported: single-band int16 / uint16 / int32 / float32 / float64 (and 8-bit) samples, strips
//! or tiles, uncompressed / LZW / Deflate, with or without a predictor. Georeferencing comes from
//! ModelPixelScale + ModelTiepoint + GeoKeyDirectory (ModelTransformation alone is refused).
//!
//! CRS policy: a projected CRS in metres is used directly. A geographic CRS (EPSG:4326 and any
//! other `GTModelType = 2`) is resampled bilinearly onto a square local equirectangular grid
//! centred on the DEM (cell = the smaller of the two pixel sizes in metres; the approximation
//! error is below 0.1 % over 50 km). Non-square projected pixels are resampled the same way.
//!
//! No-data policy ([`NodataPolicy`]): samples equal to GDAL_NODATA (and NaN) are voids. A void
//! region (4-connected) of at most `max_fill_cells` cells is filled from its neighbours by
//! onion-peeling averages; a larger one is refused with its size and location.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::encoder::{Compression, DeflateLevel, Predictor, TiffEncoder, colortype};
use tiff::tags::Tag;

use super::Terrain;
use super::nodata;
use crate::geo::{CrsKind, Georef, metres_per_degree};

/// Errors from reading or validating a DEM.
#[derive(Debug, thiserror::Error)]
pub enum DemError {
    /// The file could not be opened or read.
    #[error("DEM {path}: cannot read: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not a TIFF.
    #[error("DEM {path}: not a TIFF file ({detail})")]
    NotTiff {
        /// File path.
        path: PathBuf,
        /// Decoder message.
        detail: String,
    },
    /// The TIFF is damaged or truncated.
    #[error("DEM {path}: cannot decode image data ({detail}); the file may be truncated")]
    Decode {
        /// File path.
        path: PathBuf,
        /// Decoder message.
        detail: String,
    },
    /// Sample format or layout is not supported.
    #[error("DEM {path}: unsupported sample format: {detail}")]
    UnsupportedSampleFormat {
        /// File path.
        path: PathBuf,
        /// What was found.
        detail: String,
    },
    /// A required GeoTIFF tag is missing.
    #[error("DEM {path}: missing GeoTIFF tag {tag}")]
    MissingTag {
        /// File path.
        path: PathBuf,
        /// Tag name.
        tag: &'static str,
    },
    /// A georeferencing field has an invalid value.
    #[error("DEM {path}: invalid {field} = {value}")]
    BadGeoreference {
        /// File path.
        path: PathBuf,
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: String,
    },
    /// The CRS is not usable.
    #[error("DEM {path}: unsupported CRS: {detail}")]
    UnsupportedCrs {
        /// File path.
        path: PathBuf,
        /// What was found.
        detail: String,
    },
    /// A no-data void is too large to fill.
    #[error(
        "DEM {path}: no-data void of {cells} cells around row {row}, col {col} exceeds max_fill_cells = {max}"
    )]
    VoidTooLarge {
        /// File path.
        path: PathBuf,
        /// Void size in cells.
        cells: usize,
        /// A row inside the void.
        row: usize,
        /// A column inside the void.
        col: usize,
        /// The policy limit.
        max: usize,
    },
    /// More cells than [`MAX_CELLS`] (declared, or after resampling to square cells).
    #[error("DEM {path}: {rows} x {cols} = {cells} cells exceeds the limit of {max} cells{after}")]
    TooLarge {
        /// File path.
        path: PathBuf,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// `rows · cols`.
        cells: u128,
        /// The limit.
        max: usize,
        /// Empty, or where the size comes from.
        after: &'static str,
    },
    /// Elevations outside the range any terrain on Earth has (a wrong sample format, units or
    /// an unflagged no-data value).
    #[error(
        "DEM {path}: elevations span [{min}, {max}] m, outside the plausible [{lo}, {hi}] m (wrong BitsPerSample, SampleFormat or units, or an untagged no-data value?)"
    )]
    ImplausibleElevation {
        /// File path.
        path: PathBuf,
        /// Lowest elevation [m].
        min: f64,
        /// Highest elevation [m].
        max: f64,
        /// Plausible lower bound [m].
        lo: f64,
        /// Plausible upper bound [m].
        hi: f64,
    },
    /// A side longer than 2³² − 1 samples (the bilinear lookup indexes a side in 32 bits).
    #[error("DEM too long: {rows} x {cols} (a side may have at most 4294967295 samples)")]
    SideTooLong {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// Fewer than 2x2 samples.
    #[error("DEM too small: {rows} x {cols} (need at least 2 x 2)")]
    TooSmall {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// Zero, negative or non-finite pixel size.
    #[error("DEM pixel size must be > 0 and finite, got {value}")]
    BadPixelSize {
        /// Offending value [m].
        value: f64,
    },
    /// Sample count does not match the dimensions.
    #[error("DEM sample count {got} does not match dimensions ({expected} expected)")]
    Truncated {
        /// Expected samples.
        expected: usize,
        /// Got samples.
        got: usize,
    },
    /// A sample is NaN or infinite after no-data handling.
    #[error("DEM sample at row {row}, col {col} is not finite")]
    NonFinite {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// Writing failed.
    #[error("DEM {path}: cannot write: {detail}")]
    Write {
        /// File path.
        path: PathBuf,
        /// Encoder message.
        detail: String,
    },
}

/// How a DEM is read: what to do with no-data voids, and how large it may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodataPolicy {
    /// Largest void (4-connected cells) that is filled from its neighbours; larger voids are
    /// refused. Default 256 cells (0.23 km² at 30 m).
    pub max_fill_cells: usize,
    /// Most cells the DEM may have, declared or after resampling (default and upper bound
    /// [`MAX_CELLS`]); a larger one is refused before any image data is decoded.
    pub max_cells: usize,
}

impl Default for NodataPolicy {
    fn default() -> Self {
        NodataPolicy {
            max_fill_cells: 256,
            max_cells: MAX_CELLS,
        }
    }
}

/// Sample type for [`write_geotiff`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemSampleFormat {
    /// Signed 16-bit integer metres (rounded).
    I16,
    /// Unsigned 16-bit integer metres (rounded).
    U16,
    /// Signed 32-bit integer metres (rounded).
    I32,
    /// 32-bit float metres.
    F32,
    /// 64-bit float metres.
    F64,
}

const GEOKEY_MODEL_TYPE: u16 = 1024;
const GEOKEY_RASTER_TYPE: u16 = 1025;
const GEOKEY_GEOGRAPHIC_TYPE: u16 = 2048;
const GEOKEY_PROJECTED_TYPE: u16 = 3072;
const GEOKEY_PROJ_LINEAR_UNITS: u16 = 3076;
const USER_DEFINED: u16 = 32767;

/// Most cells a DEM may have, declared or after resampling to square cells: 10⁸ (a 1° tile at
/// 1 arc-second is 1.3·10⁷). Bounds the decoder's buffers and the terrain's memory
/// (~1.2 GB at the limit).
pub const MAX_CELLS: usize = 100_000_000;

/// Plausible elevations on Earth [m]: below the Dead Sea shore (−430 m) and bathymetry-free
/// DEMs' sinks, above Everest (8849 m).
pub const ELEVATION_RANGE_M: (f64, f64) = (-1000.0, 9000.0);

/// Plausible pixel sizes [m] after converting degrees: 1 cm to 100 km.
const PIXEL_RANGE_M: (f64, f64) = (0.01, 100_000.0);

/// The decoder's limits: the largest image allowed as 64-bit samples; tag values (GeoKeys,
/// tiepoints) stay small.
fn decoder_limits(max_cells: usize) -> Limits {
    let mut l = Limits::default();
    l.decoding_buffer_size = max_cells.saturating_mul(8);
    l.ifd_value_size = 1 << 20;
    l.intermediate_buffer_size = 1 << 28;
    l
}

fn too_large(
    path: &Path,
    (rows, cols): (usize, usize),
    max: usize,
    after: &'static str,
) -> Option<DemError> {
    let cells = rows as u128 * cols as u128;
    (cells > max as u128).then(|| DemError::TooLarge {
        path: path.to_path_buf(),
        rows,
        cols,
        cells,
        max,
        after,
    })
}

/// Reads a GeoTIFF DEM into a [`Terrain`] (see the module docs for formats and policies).
pub fn read_geotiff(path: &Path, policy: &NodataPolicy) -> Result<Terrain, DemError> {
    let file = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_geotiff_from(BufReader::new(file), path, policy)
}

/// [`read_geotiff`] from any seekable reader (`path` names it in errors): the same checks,
/// limits and policies.
pub fn read_geotiff_from<R: std::io::Read + std::io::Seek>(
    reader: R,
    path: &Path,
    policy: &NodataPolicy,
) -> Result<Terrain, DemError> {
    let p = || path.to_path_buf();
    let max_cells = policy.max_cells.min(MAX_CELLS);
    let mut dec = Decoder::new(reader)
        .map_err(|e| DemError::NotTiff {
            path: p(),
            detail: e.to_string(),
        })?
        .with_limits(decoder_limits(max_cells));
    let (width, height) = dec.dimensions().map_err(|e| DemError::Decode {
        path: p(),
        detail: e.to_string(),
    })?;
    let (cols, rows) = (width as usize, height as usize);
    if rows < 2 || cols < 2 {
        return Err(DemError::TooSmall { rows, cols });
    }
    if let Some(e) = too_large(path, (rows, cols), max_cells, "") {
        return Err(e);
    }
    match dec.colortype() {
        Ok(tiff::ColorType::Gray(_)) => {}
        Ok(other) => {
            return Err(DemError::UnsupportedSampleFormat {
                path: p(),
                detail: format!("{other:?} (need one gray band)"),
            });
        }
        Err(e) => {
            return Err(DemError::UnsupportedSampleFormat {
                path: p(),
                detail: e.to_string(),
            });
        }
    }

    let scale = dec
        .find_tag(Tag::ModelPixelScaleTag)
        .ok()
        .flatten()
        .ok_or(DemError::MissingTag {
            path: p(),
            tag: "ModelPixelScale",
        })?
        .into_f64_vec()
        .map_err(|e| DemError::BadGeoreference {
            path: p(),
            field: "ModelPixelScale",
            value: e.to_string(),
        })?;
    let tie = dec
        .find_tag(Tag::ModelTiepointTag)
        .ok()
        .flatten()
        .ok_or(DemError::MissingTag {
            path: p(),
            tag: "ModelTiepoint",
        })?
        .into_f64_vec()
        .map_err(|e| DemError::BadGeoreference {
            path: p(),
            field: "ModelTiepoint",
            value: e.to_string(),
        })?;
    let keys = match dec.find_tag(Tag::GeoKeyDirectoryTag).ok().flatten() {
        Some(v) => v.into_u16_vec().map_err(|e| DemError::BadGeoreference {
            path: p(),
            field: "GeoKeyDirectory",
            value: e.to_string(),
        })?,
        None => {
            return Err(DemError::MissingTag {
                path: p(),
                tag: "GeoKeyDirectory",
            });
        }
    };
    let nodata = match dec.find_tag(Tag::GdalNodata).ok().flatten() {
        Some(v) => {
            let s = v.into_string().unwrap_or_default();
            let s = s.trim_matches(char::from(0)).trim();
            Some(s.parse::<f64>().map_err(|_| DemError::BadGeoreference {
                path: p(),
                field: "GDAL_NODATA",
                value: s.to_string(),
            })?)
        }
        None => None,
    };

    if scale.len() < 2 {
        return Err(DemError::BadGeoreference {
            path: p(),
            field: "ModelPixelScale",
            value: format!("{scale:?}"),
        });
    }
    let (sx, sy) = (scale[0], scale[1]);
    for (field, v) in [("ModelPixelScale.x", sx), ("ModelPixelScale.y", sy)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(DemError::BadGeoreference {
                path: p(),
                field,
                value: v.to_string(),
            });
        }
    }
    if tie.len() < 6 || tie.iter().any(|v| !v.is_finite()) {
        return Err(DemError::BadGeoreference {
            path: p(),
            field: "ModelTiepoint",
            value: format!("{tie:?}"),
        });
    }
    let geokeys = parse_geokeys(&keys);
    let key = |id: u16| geokeys.iter().find(|(k, _)| *k == id).map(|(_, v)| *v);
    let pixel_is_point = key(GEOKEY_RASTER_TYPE) == Some(2);
    let model = key(GEOKEY_MODEL_TYPE);
    let geographic = match model {
        Some(1) => false,
        Some(2) => true,
        Some(other) => {
            return Err(DemError::UnsupportedCrs {
                path: p(),
                detail: format!("GTModelTypeGeoKey = {other}"),
            });
        }
        None => key(GEOKEY_PROJECTED_TYPE).is_none() && key(GEOKEY_GEOGRAPHIC_TYPE).is_some(),
    };
    if let Some(units) = key(GEOKEY_PROJ_LINEAR_UNITS).filter(|&u| !geographic && u != 9001) {
        return Err(DemError::UnsupportedCrs {
            path: p(),
            detail: format!("ProjLinearUnitsGeoKey = {units} (only 9001, metre)"),
        });
    }

    let raw = dec.read_image().map_err(|e| DemError::Decode {
        path: p(),
        detail: e.to_string(),
    })?;
    let mut z: Vec<f64> = match raw {
        DecodingResult::I16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F64(v) => v,
        DecodingResult::U8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I8(v) => v.into_iter().map(f64::from).collect(),
        other => {
            let name = match other {
                DecodingResult::U32(_) => "uint32",
                DecodingResult::U64(_) => "uint64",
                DecodingResult::I64(_) => "int64",
                DecodingResult::F16(_) => "float16",
                _ => "unknown",
            };
            return Err(DemError::UnsupportedSampleFormat {
                path: p(),
                detail: name.to_string(),
            });
        }
    };
    if z.len() != rows * cols {
        return Err(DemError::Truncated {
            expected: rows * cols,
            got: z.len(),
        });
    }
    let void: Vec<bool> = z
        .iter()
        .map(|&v| !v.is_finite() || nodata.is_some_and(|nd| v == nd))
        .collect();
    if void.iter().any(|&b| b) {
        nodata::fill_voids(&mut z, &void, rows, cols, policy.max_fill_cells).map_err(|v| {
            DemError::VoidTooLarge {
                path: p(),
                cells: v.cells,
                row: v.row,
                col: v.col,
                max: policy.max_fill_cells,
            }
        })?;
    }

    // Model coordinates of the centre of pixel (0, 0).
    let half = if pixel_is_point { 0.0 } else { 0.5 };
    let x00 = tie[3] + (half - tie[0]) * sx;
    let y00 = tie[4] - (half - tie[1]) * sy;
    let (dx_m, dy_m, crs, x00_m, y00_m) = if geographic {
        let epsg = key(GEOKEY_GEOGRAPHIC_TYPE)
            .filter(|&c| c != USER_DEFINED)
            .map(u32::from);
        let lat_c = y00 - sy * (rows as f64 - 1.0) / 2.0;
        let lon_c = x00 + sx * (cols as f64 - 1.0) / 2.0;
        if !(-85.0..=85.0).contains(&lat_c) {
            return Err(DemError::UnsupportedCrs {
                path: p(),
                detail: format!("geographic DEM centred at latitude {lat_c}"),
            });
        }
        let (m_lat, m_lon) = metres_per_degree(lat_c);
        let crs = CrsKind::LocalFromGeographic {
            epsg,
            lat0_deg: lat_c,
            lon0_deg: lon_c,
        };
        (
            sx * m_lon,
            sy * m_lat,
            crs,
            (x00 - lon_c) * m_lon,
            (y00 - lat_c) * m_lat,
        )
    } else {
        let epsg = key(GEOKEY_PROJECTED_TYPE)
            .filter(|&c| c != USER_DEFINED)
            .map(u32::from);
        (sx, sy, CrsKind::Projected { epsg }, x00, y00)
    };
    for (field, v) in [("pixel width [m]", dx_m), ("pixel height [m]", dy_m)] {
        if !(v.is_finite() && (PIXEL_RANGE_M.0..=PIXEL_RANGE_M.1).contains(&v)) {
            return Err(DemError::BadGeoreference {
                path: p(),
                field,
                value: format!(
                    "{v} (plausible: {} to {} m)",
                    PIXEL_RANGE_M.0, PIXEL_RANGE_M.1
                ),
            });
        }
    }
    let (lo, hi) = z
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if lo < ELEVATION_RANGE_M.0 || hi > ELEVATION_RANGE_M.1 {
        return Err(DemError::ImplausibleElevation {
            path: p(),
            min: lo,
            max: hi,
            lo: ELEVATION_RANGE_M.0,
            hi: ELEVATION_RANGE_M.1,
        });
    }
    let (rows2, cols2) = square_dims(rows, cols, dy_m, dx_m);
    if let Some(e) = too_large(
        path,
        (rows2, cols2),
        max_cells,
        " after resampling to square cells",
    ) {
        return Err(e);
    }
    let (z, rows2, cols2, s) = resample_to_square(z, rows, cols, dy_m, dx_m);
    let georef = Georef {
        crs,
        origin_easting_m: x00_m,
        origin_northing_m: y00_m - (rows2 as f64 - 1.0) * s,
    };
    Terrain::new(
        rows2,
        cols2,
        s,
        z.into_iter().map(|v| v as f32).collect(),
        georef,
    )
}

/// Parses GeoKeyDirectory entries with inline SHORT values into `(key, value)` pairs.
fn parse_geokeys(keys: &[u16]) -> Vec<(u16, u16)> {
    if keys.len() < 4 {
        return Vec::new();
    }
    let n = keys[3] as usize;
    keys[4..]
        .chunks_exact(4)
        .take(n)
        .filter(|e| e[1] == 0)
        .map(|e| (e[0], e[3]))
        .collect()
}

/// Whether pixels of `dy` x `dx` [m] count as square (within 0.1 %).
fn is_square(dy: f64, dx: f64) -> bool {
    ((dx - dy) / dx).abs() < 1e-3
}

/// Dimensions of the square grid [`resample_to_square`] makes (rows, cols ≥ 2).
fn square_dims(rows: usize, cols: usize, dy: f64, dx: f64) -> (usize, usize) {
    if is_square(dy, dx) {
        return (rows, cols);
    }
    let s = dx.min(dy);
    let n =
        |k: usize, d: f64| ((((k - 1) as f64 * d / s).floor() as usize).saturating_add(1)).max(2);
    (n(rows, dy), n(cols, dx))
}

/// Resamples a grid (rows, cols ≥ 2) with pixel sizes `dy` x `dx` [m] onto a square grid of
/// `min(dx, dy)`. Returns the grid unchanged when the pixels are square within 0.1 %.
fn resample_to_square(
    z: Vec<f64>,
    rows: usize,
    cols: usize,
    dy: f64,
    dx: f64,
) -> (Vec<f64>, usize, usize, f64) {
    if is_square(dy, dx) {
        return (z, rows, cols, dx);
    }
    let s = dx.min(dy);
    let (rows2, cols2) = square_dims(rows, cols, dy, dx);
    let mut out = Vec::with_capacity(rows2 * cols2);
    for i in 0..rows2 {
        let r = (i as f64 * s / dy).min((rows - 1) as f64);
        for j in 0..cols2 {
            let c = (j as f64 * s / dx).min((cols - 1) as f64);
            let r0 = (r.floor() as usize).min(rows - 2);
            let c0 = (c.floor() as usize).min(cols - 2);
            let (a, b) = (r - r0 as f64, c - c0 as f64);
            let at = |rr: usize, cc: usize| z[rr * cols + cc];
            out.push(
                (1.0 - a) * (1.0 - b) * at(r0, c0)
                    + a * (1.0 - b) * at(r0 + 1, c0)
                    + (1.0 - a) * b * at(r0, c0 + 1)
                    + a * b * at(r0 + 1, c0 + 1),
            );
        }
    }
    (out, rows2, cols2, s)
}

/// Compression for [`write_geotiff`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteCompression {
    /// No compression.
    None,
    /// LZW.
    Lzw,
    /// Deflate.
    Deflate,
}

/// Writes a terrain as a single-band GeoTIFF in a projected CRS (PixelIsArea), optionally with
/// a horizontal predictor (integer formats only). `epsg = None` writes "user-defined".
pub fn write_geotiff(
    path: &Path,
    terrain: &Terrain,
    format: DemSampleFormat,
    compression: WriteCompression,
    predictor: bool,
    epsg: Option<u16>,
) -> Result<(), DemError> {
    let err = |e: tiff::TiffError| DemError::Write {
        path: path.to_path_buf(),
        detail: e.to_string(),
    };
    let file = File::create(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let comp = match compression {
        WriteCompression::None => Compression::Uncompressed,
        WriteCompression::Lzw => Compression::Lzw,
        WriteCompression::Deflate => Compression::Deflate(DeflateLevel::default()),
    };
    let int_format = !matches!(format, DemSampleFormat::F32 | DemSampleFormat::F64);
    let pred = if predictor && int_format {
        Predictor::Horizontal
    } else {
        Predictor::None
    };
    let mut enc = TiffEncoder::new(BufWriter::new(file))
        .map_err(err)?
        .with_compression(comp)
        .with_predictor(pred);
    let (w, h) = (terrain.cols() as u32, terrain.rows() as u32);
    let s = terrain.cell_size_m();
    let g = terrain.georef();
    let x_ul = g.origin_easting_m - 0.5 * s;
    let y_ul = g.origin_northing_m + (terrain.rows() as f64 - 1.0) * s + 0.5 * s;
    let scale = [s, s, 0.0];
    let tie = [0.0, 0.0, 0.0, x_ul, y_ul, 0.0];
    let keys: [u16; 16] = [
        1,
        1,
        0,
        3,
        GEOKEY_MODEL_TYPE,
        0,
        1,
        1,
        GEOKEY_RASTER_TYPE,
        0,
        1,
        1,
        GEOKEY_PROJECTED_TYPE,
        0,
        1,
        epsg.unwrap_or(USER_DEFINED),
    ];
    let zs = terrain.samples();
    macro_rules! write_as {
        ($ct:ty, $conv:expr) => {{
            let data: Vec<_> = zs.iter().map($conv).collect();
            let mut img = enc.new_image::<$ct>(w, h).map_err(err)?;
            img.encoder()
                .write_tag(Tag::ModelPixelScaleTag, &scale[..])
                .map_err(err)?;
            img.encoder()
                .write_tag(Tag::ModelTiepointTag, &tie[..])
                .map_err(err)?;
            img.encoder()
                .write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
                .map_err(err)?;
            img.write_data(&data).map_err(err)?;
        }};
    }
    match format {
        DemSampleFormat::I16 => write_as!(colortype::GrayI16, |&v: &f32| v.round() as i16),
        DemSampleFormat::U16 => write_as!(colortype::Gray16, |&v: &f32| v.round().max(0.0) as u16),
        DemSampleFormat::I32 => write_as!(colortype::GrayI32, |&v: &f32| v.round() as i32),
        DemSampleFormat::F32 => write_as!(colortype::Gray32Float, |&v: &f32| v),
        DemSampleFormat::F64 => write_as!(colortype::Gray64Float, |&v: &f32| v as f64),
    }
    Ok(())
}
