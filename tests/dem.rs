//! Real DEM fixtures load with the right georeference; the writer round-trips; bad files fail
//! with clear errors.

mod common;

use risk_guidance::geo::{CrsKind, Georef};
use risk_guidance::terrain::{
    DemError, DemSampleFormat, NodataPolicy, Terrain, WriteCompression, read_geotiff, write_geotiff,
};

#[test]
fn all_four_fixtures_load() {
    let Some(dir) = common::dem_dir() else { return };
    let cases = [
        (
            "srtm_bigtujunga30m_utm11.tif",
            643,
            1197,
            315.0,
            2295.0,
            Some(32611),
        ),
        (
            "baja_sspm_aster30m.tif",
            749,
            623,
            850.0,
            2802.0,
            Some(32611),
        ),
        (
            "qinling_foping_aster30m.tif",
            58,
            78,
            2014.0,
            2569.0,
            Some(32648),
        ),
    ];
    for (name, rows, cols, zmin, zmax, epsg) in cases {
        let t = read_geotiff(&dir.join(name), &NodataPolicy::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((t.rows(), t.cols()), (rows, cols), "{name}");
        assert!(
            (t.cell_size_m() - 30.0).abs() < 0.5,
            "{name}: {}",
            t.cell_size_m()
        );
        assert!(
            (t.min_elevation_m() - zmin).abs() < 2.0 && (t.max_elevation_m() - zmax).abs() < 2.0,
            "{name}: {} {}",
            t.min_elevation_m(),
            t.max_elevation_m()
        );
        assert_eq!(t.georef().crs, CrsKind::Projected { epsg }, "{name}");
        // UTM eastings are within (100 km, 900 km).
        assert!(t.georef().origin_easting_m > 1e5 && t.georef().origin_easting_m < 9e5);
    }
    // Geographic: resampled to a local metric grid of ~230 m.
    let t = read_geotiff(&dir.join("rmnp-dem.tif"), &NodataPolicy::default()).unwrap();
    assert!(matches!(
        t.georef().crs,
        CrsKind::LocalFromGeographic {
            epsg: Some(4326),
            ..
        }
    ));
    assert!(
        t.cell_size_m() > 150.0 && t.cell_size_m() < 260.0,
        "{}",
        t.cell_size_m()
    );
    let (w, h) = t.geometry().extent_m();
    assert!(
        w > 30_000.0 && w < 40_000.0 && h > 38_000.0 && h < 48_000.0,
        "{w} x {h}"
    );
    assert!(
        (t.max_elevation_m() - 4261.0).abs() < 120.0,
        "{}",
        t.max_elevation_m()
    );
}

#[test]
fn mount_lukens_reads_published_height() {
    let Some(dir) = common::dem_dir() else { return };
    let t = read_geotiff(
        &dir.join("srtm_bigtujunga30m_utm11.tif"),
        &NodataPolicy::default(),
    )
    .unwrap();
    // Mount Lukens, 34.2689 N 118.2384 W = UTM 11N E 386_470, N 3_792_450 (approx).
    let g = t.georef();
    let x = 386_470.0 - g.origin_easting_m;
    let y = 3_792_450.0 - g.origin_northing_m;
    let p = t
        .geometry()
        .to_grid(risk_guidance::geo::MapPoint { x_m: x, y_m: y });
    // Highest point within 300 m.
    let mut best = f64::MIN;
    for dr in -10..=10 {
        for dc in -10..=10 {
            best = best.max(t.elevation(p.r + dr as f64, p.c + dc as f64));
        }
    }
    assert!((best - 1547.0).abs() < 25.0, "Mount Lukens reads {best}");
}

fn sample_terrain() -> Terrain {
    let z: Vec<f32> = (0..40 * 30)
        .map(|i| (1000 + (i * 37) % 500) as f32)
        .collect();
    Terrain::new(
        40,
        30,
        30.0,
        z,
        Georef {
            crs: CrsKind::Projected { epsg: Some(32611) },
            origin_easting_m: 400_015.0,
            origin_northing_m: 3_700_015.0,
        },
    )
    .unwrap()
}

#[test]
fn writer_round_trips_every_format_and_compression() {
    let t = sample_terrain();
    let dir = tempfile::tempdir().unwrap();
    for fmt in [
        DemSampleFormat::I16,
        DemSampleFormat::U16,
        DemSampleFormat::I32,
        DemSampleFormat::F32,
        DemSampleFormat::F64,
    ] {
        for comp in [
            WriteCompression::None,
            WriteCompression::Lzw,
            WriteCompression::Deflate,
        ] {
            for pred in [false, true] {
                let path = dir.path().join(format!("{fmt:?}-{comp:?}-{pred}.tif"));
                write_geotiff(&path, &t, fmt, comp, pred, Some(32611)).unwrap();
                let back = read_geotiff(&path, &NodataPolicy::default()).unwrap();
                assert_eq!(back.samples(), t.samples(), "{fmt:?} {comp:?} {pred}");
                assert_eq!(back.georef(), t.georef());
                assert_eq!(back.cell_size_m(), 30.0);
            }
        }
    }
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Not a TIFF.
    let p = dir.path().join("not.tif");
    std::fs::write(&p, b"this is not a tiff file at all").unwrap();
    let e = read_geotiff(&p, &NodataPolicy::default()).unwrap_err();
    assert!(matches!(e, DemError::NotTiff { .. }), "{e}");
    assert!(e.to_string().contains("not a TIFF"));
    // Missing file.
    let e = read_geotiff(&dir.path().join("missing.tif"), &NodataPolicy::default()).unwrap_err();
    assert!(matches!(e, DemError::Io { .. }));
    // Truncated.
    let good = dir.path().join("good.tif");
    write_geotiff(
        &good,
        &sample_terrain(),
        DemSampleFormat::I16,
        WriteCompression::None,
        false,
        None,
    )
    .unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.tif");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_geotiff(&cut, &NodataPolicy::default()).unwrap_err();
    assert!(
        matches!(
            e,
            DemError::Decode { .. } | DemError::NotTiff { .. } | DemError::MissingTag { .. }
        ),
        "{e}"
    );
    // Zero pixel size: patch the ModelPixelScale doubles.
    let mut zero = bytes.clone();
    let needle = 30.0f64.to_le_bytes();
    let pos = zero
        .windows(8)
        .position(|w| w == needle)
        .expect("pixel scale in file");
    zero[pos..pos + 8].copy_from_slice(&0.0f64.to_le_bytes());
    let zp = dir.path().join("zero.tif");
    std::fs::write(&zp, &zero).unwrap();
    let e = read_geotiff(&zp, &NodataPolicy::default()).unwrap_err();
    assert!(e.to_string().contains("ModelPixelScale.x = 0"), "{e}");
    let mut neg = bytes;
    neg[pos..pos + 8].copy_from_slice(&(-30.0f64).to_le_bytes());
    std::fs::write(&zp, &neg).unwrap();
    let e = read_geotiff(&zp, &NodataPolicy::default()).unwrap_err();
    assert!(e.to_string().contains("ModelPixelScale.x = -30"), "{e}");
}

#[test]
fn unsupported_sample_format_is_refused() {
    // An RGB TIFF is not a DEM.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rgb.tif");
    let f = std::fs::File::create(&p).unwrap();
    let mut enc = tiff::encoder::TiffEncoder::new(f).unwrap();
    enc.write_image::<tiff::encoder::colortype::RGB8>(2, 2, &[0u8; 12])
        .unwrap();
    let e = read_geotiff(&p, &NodataPolicy::default()).unwrap_err();
    assert!(matches!(e, DemError::UnsupportedSampleFormat { .. }), "{e}");
}

fn write_with_nodata(path: &std::path::Path, z: &[f32], rows: u32, cols: u32, nodata: &str) {
    common::write_f32_geotiff(path, z, (rows, cols), (30.0, 30.0), Some(nodata));
}

#[test]
fn nodata_small_voids_filled_large_refused() {
    let dir = tempfile::tempdir().unwrap();
    // GIVEN a 20 x 20 plane z = 10 c with a 2 x 2 void WHEN read THEN the void is filled near the plane.
    let mut z: Vec<f32> = (0..400).map(|i| (10 * (i % 20)) as f32).collect();
    for (r, c) in [(5, 5), (5, 6), (6, 5), (6, 6)] {
        z[r * 20 + c] = -9999.0;
    }
    let p = dir.path().join("small.tif");
    write_with_nodata(&p, &z, 20, 20, "-9999");
    let t = read_geotiff(&p, &NodataPolicy::default()).unwrap();
    for (r, c) in [(5usize, 5usize), (6, 6)] {
        assert!(
            (t.at(r, c) - 10.0 * c as f64).abs() <= 10.0 + 1e-3,
            "filled {} at ({r},{c})",
            t.at(r, c)
        );
    }
    assert_eq!(t.georef().crs, CrsKind::Projected { epsg: Some(32613) });
    // A 10 x 10 void with a 50-cell limit is refused, naming its size.
    let mut z2 = z.clone();
    for r in 8..18 {
        for c in 8..18 {
            z2[r * 20 + c] = -9999.0;
        }
    }
    let p2 = dir.path().join("large.tif");
    write_with_nodata(&p2, &z2, 20, 20, "-9999");
    let e = read_geotiff(
        &p2,
        &NodataPolicy {
            max_fill_cells: 50,
            ..NodataPolicy::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, DemError::VoidTooLarge { cells: 100, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("100 cells"));
    // A garbled GDAL_NODATA value is refused by name.
    let p3 = dir.path().join("badnd.tif");
    write_with_nodata(&p3, &z, 20, 20, "minus-lots");
    let e = read_geotiff(&p3, &NodataPolicy::default()).unwrap_err();
    assert!(e.to_string().contains("GDAL_NODATA = minus-lots"), "{e}");
}
