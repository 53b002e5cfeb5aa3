//! Where the map frame lies on the Earth: `terrain.georef` for synthetic terrain, the EPSG code
//! and origin kept through `export`, and the refusals that name the field.

use risk_guidance::app::{ScenarioExport, export};
use risk_guidance::geo::{CrsKind, MapPoint};
use risk_guidance::geodesy::GeoConverter;
use risk_guidance::sim::{DEFAULT_SCENARIO_YAML, Scenario};
use risk_guidance::terrain::{NodataPolicy, read_geotiff};

fn with_georef(georef: &str) -> String {
    let marker = "  georef:\n    epsg: 32613\n    origin_easting_m: 396000.0\n    origin_northing_m: 4318000.0\n";
    assert!(
        DEFAULT_SCENARIO_YAML.contains(marker),
        "the default scenario's georef block moved"
    );
    DEFAULT_SCENARIO_YAML.replace(marker, georef)
}

#[test]
fn export_keeps_the_epsg_code_and_the_origin() {
    let sc = Scenario::embedded_default().unwrap();
    assert_eq!(
        sc.terrain.georef().crs,
        CrsKind::Projected { epsg: Some(32613) }
    );
    let dir = tempfile::tempdir().unwrap();
    let out = export(&sc, dir.path()).unwrap();
    // GIVEN the exported GeoTIFF WHEN read back THEN the same CRS, origin and grid.
    let t = read_geotiff(&out.terrain_tif, &NodataPolicy::default()).unwrap();
    assert_eq!(t.georef(), sc.terrain.georef());
    assert_eq!((t.rows(), t.cols()), (sc.terrain.rows(), sc.terrain.cols()));
    // scenario.json says where map is, in CRS metres and in WGS84.
    let g = &ScenarioExport::of(&sc).georef;
    assert_eq!((g.kind, g.epsg), ("projected", Some(32613)));
    assert_eq!(
        g.proj4,
        Some("+proj=utm +zone=13 +datum=WGS84 +units=m +no_defs")
    );
    let conv = GeoConverter::new(sc.terrain.georef()).unwrap();
    let (lat, lon) = conv.to_wgs84(MapPoint { x_m: 0.0, y_m: 0.0 }).unwrap();
    assert_eq!(g.origin_wgs84_deg, Some([lat, lon]));
    // UTM 13N easting 396 km, northing 4318 km: about 39.0 N, 106.2 W.
    assert!(
        (lat - 39.0).abs() < 0.05 && (lon + 106.2).abs() < 0.05,
        "{lat} {lon}"
    );
}

#[test]
fn a_georef_is_refused_by_name_when_it_cannot_place_the_map() {
    let cases = [
        (
            "  georef:\n    epsg: 4326\n    origin_easting_m: 0.0\n    origin_northing_m: 0.0\n",
            "terrain.georef.epsg",
            "not a projected CRS",
        ),
        (
            "  georef:\n    epsg: 1\n    origin_easting_m: 0.0\n    origin_northing_m: 0.0\n",
            "terrain.georef.epsg",
            "not in the EPSG definitions",
        ),
        (
            "  georef:\n    epsg: 32613\n    origin_easting_m: .nan\n    origin_northing_m: 0.0\n",
            "terrain.georef.origin_easting_m",
            "",
        ),
        (
            "  georef:\n    epsg: 32613\n    origin_easting_m: 1.0\n",
            "origin_northing_m",
            "",
        ),
    ];
    for (block, field, why) in cases {
        let e = Scenario::from_yaml(&with_georef(block), "t", None, None)
            .err()
            .unwrap_or_else(|| panic!("{block} accepted"))
            .to_string();
        assert!(e.contains(field) && e.contains(why), "{block}: {e}");
    }
}

#[test]
fn synthetic_terrain_without_a_georef_has_none() {
    let sc = Scenario::from_yaml(&with_georef(""), "t", None, None).unwrap();
    assert_eq!(sc.terrain.georef().crs, CrsKind::Synthetic);
    let g = ScenarioExport::of(&sc).georef;
    assert_eq!((g.kind, g.epsg, g.origin_wgs84_deg), ("none", None, None));
}
