//! Shared helpers for integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared DEM directory, or None (with a printed reason) when absent outside CI.
/// Under CI (`CI=true`) its absence is a failure.
pub fn dem_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    if dir.join("srtm_bigtujunga30m_utm11.tif").exists() {
        return Some(dir);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "CI=true but the DEM fixtures are missing from {}",
            dir.display()
        );
    }
    eprintln!(
        "SKIP: DEM fixtures not found in {} (set RISK_GUIDANCE_DATA_DIR)",
        dir.display()
    );
    None
}

/// Flat ground at 0 m: `rows × cols` cells of `cell_m` metres.
pub fn flat(rows: usize, cols: usize, cell_m: f64) -> risk_guidance::terrain::Terrain {
    risk_guidance::terrain::Terrain::new(
        rows,
        cols,
        cell_m,
        vec![0.0; rows * cols],
        risk_guidance::geo::Georef::synthetic(),
    )
    .unwrap()
}

/// Smooth random hills on a 30 m grid: a base of 500 m plus Gaussian bumps `(row, col, amplitude, width)`.
pub fn hills(
    rows: usize,
    cols: usize,
    bumps: &[(f64, f64, f64, f64)],
) -> risk_guidance::terrain::Terrain {
    let mut z = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let mut h = 500.0;
            for &(br, bc, amp, w) in bumps {
                h += amp * (-((r as f64 - br).powi(2) + (c as f64 - bc).powi(2)) / (w * w)).exp();
            }
            z.push(h as f32);
        }
    }
    risk_guidance::terrain::Terrain::new(
        rows,
        cols,
        30.0,
        z,
        risk_guidance::geo::Georef::synthetic(),
    )
    .unwrap()
}

/// Writes a float32 GeoTIFF (UTM 13N, tie point at 500000 E, 4000000 N) of `cols` x `rows`
/// with pixel size `(sx, sy)` [m] and an optional GDAL_NODATA text.
pub fn write_f32_geotiff(
    path: &std::path::Path,
    z: &[f32],
    (rows, cols): (u32, u32),
    (sx, sy): (f64, f64),
    nodata: Option<&str>,
) {
    use tiff::encoder::{TiffEncoder, colortype};
    use tiff::tags::Tag;
    let f = std::fs::File::create(path).unwrap();
    let mut enc = TiffEncoder::new(f).unwrap();
    let mut img = enc.new_image::<colortype::Gray32Float>(cols, rows).unwrap();
    img.encoder()
        .write_tag(Tag::ModelPixelScaleTag, &[sx, sy, 0.0][..])
        .unwrap();
    img.encoder()
        .write_tag(
            Tag::ModelTiepointTag,
            &[0.0f64, 0.0, 0.0, 500_000.0, 4_000_000.0, 0.0][..],
        )
        .unwrap();
    img.encoder()
        .write_tag(
            Tag::GeoKeyDirectoryTag,
            &[1u16, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 32613][..],
        )
        .unwrap();
    if let Some(nd) = nodata {
        img.encoder().write_tag(Tag::GdalNodata, nd).unwrap();
    }
    img.write_data(z).unwrap();
}

/// Scenario `file` of `config/scenarios/` on the shared DEMs, or None when they are absent
/// (see [`dem_dir`]).
pub fn real_scenario(file: &str) -> Option<risk_guidance::sim::Scenario> {
    let dir = dem_dir()?;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("config/scenarios")
        .join(file);
    Some(risk_guidance::sim::Scenario::load(&path, Some(&dir), None).unwrap())
}

/// The MPC's input at a recorded plant sample `s` of a trial of scenario `sc`, over `terrain`
/// (the scenario's, or a reference copy).
pub fn mpc_input<'a>(
    sc: &'a risk_guidance::sim::Scenario,
    terrain: &'a risk_guidance::terrain::Terrain,
    s: &risk_guidance::sim::Sample,
    prev_control: risk_guidance::mpc::Control,
    reference: &'a risk_guidance::planner::ReferencePath,
    forecast: &'a dyn risk_guidance::radar::Forecast,
) -> risk_guidance::mpc::MpcInput<'a> {
    risk_guidance::mpc::MpcInput {
        terrain,
        detection: &sc.detection,
        limits: sc.limits,
        altitude_model: sc.sim.altitude_model,
        state: s.state,
        time_s: s.t_s,
        prev_control,
        reference,
        forecast,
    }
}
