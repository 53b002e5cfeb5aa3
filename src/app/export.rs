//! `export`: the scenario's terrain as a GeoTIFF and the resolved scenario as JSON — what an
//! external checker (such as the rclpy harness) needs without this code.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{AppError, create_dir, write_json_file};
use crate::geo::{CrsKind, Georef, GridPoint, MapPoint, grid_heading_to_enu_yaw};
use crate::geodesy::{GeoConverter, projected_definition};
use crate::kinematics::AltitudeModel;
use crate::radar::{PatrolMode, RadarEquation};
use crate::rcs::RcsModel;
use crate::sim::Scenario;
use crate::terrain::{DemSampleFormat, WriteCompression, write_geotiff};

/// How the `map` frame relates to the grid (written into `scenario.json`).
pub const MAP_FRAME: &str = "map: ENU metres, origin at the centre of the south-west DEM cell; x = c * cell, y = (rows - 1 - r) * cell";

/// `scenario.json`: the resolved scenario in map metres.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioExport {
    /// Scenario name.
    pub name: String,
    /// The `map` frame's definition.
    pub frame: &'static str,
    /// The terrain GeoTIFF beside this file.
    pub terrain_file: &'static str,
    /// DEM rows.
    pub rows: usize,
    /// DEM columns.
    pub cols: usize,
    /// Cell size [m].
    pub cell_size_m: f64,
    /// Aircraft limits.
    pub uav: UavExport,
    /// Radar equation parameters.
    pub radar_equation: RadarEquation,
    /// Detection threshold η.
    pub eta: f64,
    /// RCS model.
    pub rcs: RcsModel,
    /// LOS clearance [m].
    pub los_clearance_m: f64,
    /// Altitude model.
    pub altitude_model: AltitudeModel,
    /// MPC control period Δt [s].
    pub control_period_s: f64,
    /// Start pose.
    pub start: StartExport,
    /// Goal.
    pub goal: GoalExport,
    /// Goal radius [m].
    pub goal_radius_m: f64,
    /// Radars (nominal patrols).
    pub radars: Vec<RadarExport>,
    /// Where the map frame lies on the Earth.
    pub georef: GeorefExport,
}

/// `scenario.json`'s georeference: the map frame's CRS and origin.
#[derive(Debug, Clone, Serialize)]
pub struct GeorefExport {
    /// `projected` (CRS by EPSG code), `local_from_geographic` (a geographic DEM resampled to
    /// a local grid: easting = (lon − lon0)·m_lon(lat0), northing = (lat − lat0)·m_lat(lat0),
    /// `geo::metres_per_degree`), or `none` (synthetic terrain without `terrain.georef`).
    pub kind: &'static str,
    /// EPSG code of the CRS (`terrain.tif` carries it too); for a local grid, of its source.
    pub epsg: Option<u32>,
    /// The CRS's proj string (projected CRS only).
    pub proj4: Option<&'static str>,
    /// Tangent point of a local grid `(lat0, lon0)` [deg].
    pub tangent_point_deg: Option<[f64; 2]>,
    /// CRS easting of the map origin [m].
    pub origin_easting_m: f64,
    /// CRS northing of the map origin [m].
    pub origin_northing_m: f64,
    /// WGS84 `[latitude, longitude]` of the map origin [deg] (absent without a CRS).
    pub origin_wgs84_deg: Option<[f64; 2]>,
}

impl GeorefExport {
    /// The export of a terrain's georeference.
    pub fn of(g: &Georef) -> Self {
        let (kind, epsg, tangent) = match g.crs {
            CrsKind::Projected { epsg } => ("projected", epsg, None),
            CrsKind::LocalFromGeographic {
                epsg,
                lat0_deg,
                lon0_deg,
            } => ("local_from_geographic", epsg, Some([lat0_deg, lon0_deg])),
            CrsKind::Synthetic => ("none", None, None),
        };
        let proj4 = match g.crs {
            CrsKind::Projected { epsg: Some(code) } => projected_definition(code).ok(),
            _ => None,
        };
        let origin_wgs84_deg = GeoConverter::new(g)
            .and_then(|c| c.to_wgs84(MapPoint { x_m: 0.0, y_m: 0.0 }))
            .ok()
            .map(|(lat, lon)| [lat, lon]);
        GeorefExport {
            kind,
            epsg,
            proj4,
            tangent_point_deg: tangent,
            origin_easting_m: g.origin_easting_m,
            origin_northing_m: g.origin_northing_m,
            origin_wgs84_deg,
        }
    }

    /// The EPSG code `terrain.tif` carries (projected CRS with a 16-bit code only).
    pub fn tiff_epsg(g: &Georef) -> Option<u16> {
        match g.crs {
            CrsKind::Projected { epsg: Some(code) } => u16::try_from(code).ok(),
            _ => None,
        }
    }
}

/// Aircraft limits in `scenario.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct UavExport {
    /// Ground speed [m/s].
    pub speed_mps: f64,
    /// Heading-rate limit [rad/s].
    pub omega_max_rad_s: f64,
    /// Climb-rate limit [m/s].
    pub vz_max_mps: f64,
    /// Lower AGL bound [m].
    pub h_min_agl_m: f64,
    /// Upper AGL bound [m].
    pub h_max_agl_m: f64,
}

/// Start pose in `scenario.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StartExport {
    /// Map x [m].
    pub x_m: f64,
    /// Map y [m].
    pub y_m: f64,
    /// Altitude [m ASL].
    pub h_asl_m: f64,
    /// ENU yaw [rad].
    pub yaw_rad: f64,
}

/// Goal in `scenario.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GoalExport {
    /// Map x [m].
    pub x_m: f64,
    /// Map y [m].
    pub y_m: f64,
    /// Goal height [m AGL].
    pub agl_m: f64,
}

/// One radar in `scenario.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RadarExport {
    /// Id.
    pub id: String,
    /// Antenna height [m AGL].
    pub antenna_agl_m: f64,
    /// Patrol speed [m/s].
    pub speed_m_s: f64,
    /// Patrol mode.
    pub mode: PatrolMode,
    /// Start offset along the route [m].
    pub start_offset_m: f64,
    /// Route waypoints `[x, y]` [m].
    pub route: Vec<[f64; 2]>,
}

/// What an export wrote.
#[derive(Debug, Clone)]
pub struct ExportOutcome {
    /// The GeoTIFF.
    pub terrain_tif: PathBuf,
    /// The JSON.
    pub scenario_json: PathBuf,
    /// Its content.
    pub scenario: ScenarioExport,
}

impl ScenarioExport {
    /// The export of `sc`.
    pub fn of(sc: &Scenario) -> Self {
        let g = sc.terrain.geometry();
        let to_map = |r: f64, c: f64| g.to_map(GridPoint { r, c });
        let start = to_map(sc.start.r, sc.start.c);
        let goal = to_map(sc.goal.0, sc.goal.1);
        let lim = &sc.limits;
        ScenarioExport {
            name: sc.name.clone(),
            frame: MAP_FRAME,
            terrain_file: "terrain.tif",
            rows: sc.terrain.rows(),
            cols: sc.terrain.cols(),
            cell_size_m: sc.terrain.cell_size_m(),
            uav: UavExport {
                speed_mps: lim.speed_mps,
                omega_max_rad_s: lim.omega_max_rad_s,
                vz_max_mps: lim.vz_max_mps,
                h_min_agl_m: lim.h_min_agl_m,
                h_max_agl_m: lim.h_max_agl_m,
            },
            radar_equation: sc.detection.equation,
            eta: sc.detection.eta(),
            rcs: sc.detection.rcs,
            los_clearance_m: sc.detection.los_clearance_m,
            altitude_model: sc.sim.altitude_model,
            control_period_s: sc.mpc.dt_s,
            start: StartExport {
                x_m: start.x_m,
                y_m: start.y_m,
                h_asl_m: sc.start.h_asl_m,
                yaw_rad: grid_heading_to_enu_yaw(sc.start.psi_rad),
            },
            goal: GoalExport {
                x_m: goal.x_m,
                y_m: goal.y_m,
                agl_m: sc.goal_agl_m,
            },
            goal_radius_m: sc.goal_radius_m,
            radars: sc
                .radars
                .iter()
                .map(|r| RadarExport {
                    id: r.id.clone(),
                    antenna_agl_m: r.antenna_agl_m,
                    speed_m_s: r.speed_mps,
                    mode: r.mode,
                    start_offset_m: r.start_offset_m,
                    route: r.route.iter().map(|p| [p.x_m, p.y_m]).collect(),
                })
                .collect(),
            georef: GeorefExport::of(sc.terrain.georef()),
        }
    }
}

/// Writes `terrain.tif` (float32, deflate) and `scenario.json` into `out`.
pub fn export(sc: &Scenario, out: &Path) -> Result<ExportOutcome, AppError> {
    create_dir(out)?;
    let terrain_tif = out.join("terrain.tif");
    write_geotiff(
        &terrain_tif,
        &sc.terrain,
        DemSampleFormat::F32,
        WriteCompression::Deflate,
        true,
        GeorefExport::tiff_epsg(sc.terrain.georef()),
    )?;
    let scenario = ScenarioExport::of(sc);
    let scenario_json = out.join("scenario.json");
    write_json_file(&scenario_json, &scenario)?;
    Ok(ExportOutcome {
        terrain_tif,
        scenario_json,
        scenario,
    })
}
