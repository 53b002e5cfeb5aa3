//! Hostile inputs found by mutating scenarios and DEMs: each is refused with a typed error that
//! names the field and the value — no panic, no unbounded allocation, no unbounded run.

mod common;

use risk_guidance::sim::{DEFAULT_SCENARIO_YAML, Scenario};
use risk_guidance::terrain::{DemError, NodataPolicy, read_geotiff};

fn scenario_error(from: &str, to: &str) -> String {
    let yaml = DEFAULT_SCENARIO_YAML.replacen(from, to, 1);
    assert_ne!(
        yaml, DEFAULT_SCENARIO_YAML,
        "replacement {from:?} did not apply"
    );
    match Scenario::from_yaml(&yaml, "mutant", None, None) {
        Ok(_) => panic!("{from:?} -> {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn appended_error(extra: &str) -> String {
    let yaml = format!("{DEFAULT_SCENARIO_YAML}\n{extra}\n");
    match Scenario::from_yaml(&yaml, "mutant", None, None) {
        Ok(_) => panic!("{extra:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(e: &str, needles: &[&str]) {
    for n in needles {
        assert!(e.contains(n), "error lacks {n:?}: {e}");
    }
}

#[test]
fn out_of_range_scenario_values_are_refused_by_name() {
    let cases: &[(&str, &str, &[&str])] = &[
        // A non-finite patrol arc length broke a binary search.
        (
            "    speed_m_s: 8.0\n",
            "    speed_m_s: 1.0e308\n",
            &["radars[0].speed_m_s", "1e308", "(0, 1000]"],
        ),
        // min > max in a clamp.
        (
            "  h_max_agl_m: 250.0",
            "  h_max_agl_m: 1.0e39",
            &["uav.h_max_agl_m", "20000"],
        ),
        (
            "    cell_size_m: 30.0",
            "    cell_size_m: 1.0e39",
            &["terrain.synthetic.cell_size_m"],
        ),
        // 1.4e16 bytes of noise lattice.
        (
            "    noise_wavelength_m: 9000.0",
            "    noise_wavelength_m: 0.001",
            &["terrain.synthetic.noise_wavelength_m", "16 x cell_size_m"],
        ),
        (
            "start: { x_m: 2000.0, y_m: 22138.0, agl_m: 80.0 }",
            "start: { x_m: 2000.0, y_m: 22138.0, agl_m: 80.0, heading_deg: .inf }",
            &["mission.start.heading_deg", "inf"],
        ),
        (
            "goal: { x_m: 46000.0, y_m: 16823.0, agl_m: 80.0 }",
            "goal: { x_m: 46000.0, y_m: 16823.0, agl_m: .nan }",
            &["mission.goal.agl_m", "NaN"],
        ),
        (
            "  - id: north-west",
            "  - id: \"\"",
            &["radars[0].id", "non-empty"],
        ),
        (
            "  - id: north-west",
            "  - id: south",
            &["radars[1].id", "duplicate"],
        ),
        (
            "    mode: ping_pong\n    route: [[6000.0",
            "    mode: ping_pong\n    start_offset_m: 1.0e300\n    route: [[6000.0",
            &["radars[0].start_offset_m"],
        ),
        (
            "  dwell_max_s: 20.0",
            "  dwell_max_s: 1.0e300",
            &["patrol_randomization.dwell_max_s"],
        ),
        (
            "  sample_hz: 10.0",
            "  sample_hz: 1.0e9",
            &["sim.sample_hz"],
        ),
        (
            "  sample_hz: 10.0",
            "  sample_hz: 10.0\n  tracks: exact",
            &["sim.tracks", "exact", "point", "aware"],
        ),
    ];
    for (from, to, needles) in cases {
        assert_names(&scenario_error(from, to), needles);
    }
}

#[test]
fn sections_that_set_run_time_or_memory_are_bounded() {
    let cases: &[(&str, &[&str])] = &[
        // Runs past any time limit.
        (
            "planner:\n  edge_radar_spacing_m: 1.0e-9",
            &["planner.edge_radar_spacing_m"],
        ),
        ("mpc:\n  dt_s: 1.0e-9", &["mpc.dt_s", "0.1"]),
        ("mpc:\n  n1: 100000", &["mpc.n1"]),
        // A pair count that wrapped past the range check.
        (
            "mpc:\n  grid: { n_omega: 4294967296, n_vz: 4294967296 }",
            &["mpc.grid.n_omega"],
        ),
        (
            "mpc:\n  stall: { window_updates: 0 }",
            &["mpc.stall.window_updates"],
        ),
        (
            "mpc:\n  stall: { min_progress_fraction: .nan }",
            &["mpc.stall.min_progress_fraction"],
        ),
        (
            "mpc:\n  terrain_follow: { min_agl_m: 200.0, max_agl_m: 60.0 }",
            &["mpc.terrain_follow.max_agl_m"],
        ),
        (
            "mpc:\n  weights: { ceiling: -1.0 }",
            &["mpc.weights.ceiling"],
        ),
        ("planner:\n  downsample: 100000", &["planner.downsample"]),
        (
            "planner:\n  climb_fraction: 2.0",
            &["planner.climb_fraction"],
        ),
    ];
    for (extra, needles) in cases {
        assert_names(&appended_error(extra), needles);
    }
}

#[test]
fn too_many_radars_are_refused_before_any_work() {
    let mut yaml = DEFAULT_SCENARIO_YAML.to_string();
    let block = "  - id: r{k}\n    route: [[6000.0, 33500.0], [16000.0, 34000.0]]\n";
    let at = yaml.find("patrol_randomization:").unwrap();
    let extra: String = (0..1000)
        .map(|k| block.replace("{k}", &k.to_string()))
        .collect();
    yaml.insert_str(at, &extra);
    let e = Scenario::from_yaml(&yaml, "mutant", None, None)
        .unwrap_err()
        .to_string();
    assert_names(&e, &["radars (count)", "1003", "256"]);
}

/// A float32 GeoTIFF (UTM 13N) of `cols` x `rows` with pixel size `(sx, sy)`.
fn write_tiff(path: &std::path::Path, z: &[f32], rows: u32, cols: u32, sx: f64, sy: f64) {
    common::write_f32_geotiff(path, z, (rows, cols), (sx, sy), None);
}

/// Rewrites the value of IFD entry `tag` (first IFD, little-endian TIFF) as the LONG `value`.
fn patch_tag(path: &std::path::Path, tag: u16, value: u32) {
    let mut b = std::fs::read(path).unwrap();
    assert_eq!(&b[..2], b"II");
    let ifd = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    let n = u16::from_le_bytes(b[ifd..ifd + 2].try_into().unwrap()) as usize;
    let entry = (0..n)
        .map(|i| ifd + 2 + 12 * i)
        .find(|&e| u16::from_le_bytes(b[e..e + 2].try_into().unwrap()) == tag)
        .expect("tag present");
    b[entry + 2..entry + 4].copy_from_slice(&4u16.to_le_bytes()); // LONG
    b[entry + 4..entry + 8].copy_from_slice(&1u32.to_le_bytes());
    b[entry + 8..entry + 12].copy_from_slice(&value.to_le_bytes());
    std::fs::write(path, b).unwrap();
}

#[test]
fn hostile_geotiffs_are_refused_with_typed_errors() {
    let d = tempfile::tempdir().unwrap();
    let read = |name: &str| read_geotiff(&d.path().join(name), &NodataPolicy::default());
    // The error of a file that must be refused (never a Terrain dump in the message).
    let refused = |name: &str| match read(name) {
        Ok(t) => panic!("{name} accepted: {} x {}", t.rows(), t.cols()),
        Err(e) => e,
    };
    // One pixel wide with non-square pixels: the resampler indexed out of bounds.
    write_tiff(&d.path().join("narrow.tif"), &[100.0; 8], 8, 1, 30.0, 10.0);
    let e = refused("narrow.tif");
    assert!(matches!(e, DemError::TooSmall { rows: 8, cols: 1 }), "{e}");
    // A declared width of 2^32 - 1 asked the decoder for ~500 GB.
    write_tiff(&d.path().join("wide.tif"), &[100.0; 16], 4, 4, 30.0, 30.0);
    patch_tag(&d.path().join("wide.tif"), 256, u32::MAX);
    let e = refused("wide.tif");
    assert!(
        matches!(
            e,
            DemError::TooLarge {
                cols: 4294967295,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("exceeds the limit"), "{e}");
    // Elevations of 2e9 m (a wrong sample format): refused, not flown over.
    write_tiff(&d.path().join("high.tif"), &[2.0e9; 16], 4, 4, 30.0, 30.0);
    let e = refused("high.tif");
    assert!(matches!(e, DemError::ImplausibleElevation { .. }), "{e}");
    assert!(e.to_string().contains("2000000000"), "{e}");
    // A pixel size of 1e300 m.
    write_tiff(
        &d.path().join("huge_px.tif"),
        &[100.0; 16],
        4,
        4,
        1e300,
        1e300,
    );
    let e = refused("huge_px.tif");
    assert!(e.to_string().contains("pixel width"), "{e}");
    // Pixels 10^7 times taller than wide: the square grid would have 1.2·10^8 cells.
    write_tiff(
        &d.path().join("tall_px.tif"),
        &[100.0; 16],
        4,
        4,
        0.01,
        100_000.0,
    );
    let e = refused("tall_px.tif");
    assert!(e.to_string().contains("after resampling"), "{e}");
    // A good file still reads.
    write_tiff(&d.path().join("ok.tif"), &[100.0; 16], 4, 4, 30.0, 30.0);
    assert_eq!(read("ok.tif").unwrap().rows(), 4);
}
