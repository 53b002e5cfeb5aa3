//! Scenario files (YAML): raw structs with unknown keys rejected, then validation into a
//! [`Scenario`] whose errors name the field and the value.
//!
//! Positions are ENU `map` metres (origin: the centre of the DEM's south-west cell); headings
//! are ENU yaw in degrees (counter-clockwise from east, REP-103).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::intel::{IntelConstraint, IntelDelivery};
use crate::config::{
    ConfigError, count_in_range, finite, in_range, non_negative, positive, positive_at_most,
};
use crate::geo::MapPoint;
use crate::kinematics::{AltitudeModel, UavLimits, UavState};
use crate::mpc::{Control, MpcInput, MpcParams};
use crate::planner::{PlanRequest, ReferencePath, RiskAstarParams};
use crate::radar::{
    DetectionModel, Forecast, PatrolMode, PatrolPath, PatrolRandomization, RadarEquation,
};
use crate::rcs::RcsModel;
use crate::terrain::{LosMode, NodataPolicy, SyntheticTerrain, Terrain, read_geotiff};

/// The embedded default scenario (synthetic terrain).
pub const DEFAULT_SCENARIO_YAML: &str = include_str!("../../config/scenarios/default.yaml");

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    terrain: RawTerrain,
    #[serde(default)]
    uav: RawUav,
    mission: RawMission,
    #[serde(default)]
    radar: RadarEquation,
    #[serde(default)]
    rcs: RcsModel,
    #[serde(default)]
    los_clearance_m: f64,
    radars: Vec<RawRadar>,
    #[serde(default)]
    patrol_randomization: PatrolRandomization,
    #[serde(default)]
    planner: RiskAstarParams,
    #[serde(default)]
    mpc: MpcParams,
    #[serde(default)]
    sim: SimParams,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerrain {
    #[serde(default)]
    synthetic: Option<SyntheticTerrain>,
    #[serde(default)]
    dem: Option<PathBuf>,
    #[serde(default = "default_fill")]
    nodata_max_fill_cells: usize,
    /// LOS implementation: `fast` (default) or `reference` (the sampled oracle; same answers).
    #[serde(default)]
    los: LosMode,
    /// Where synthetic terrain lies on the Earth (a DEM carries its own georeference).
    #[serde(default)]
    georef: Option<RawGeoref>,
}

/// `terrain.georef`: a projected CRS by EPSG code and the CRS coordinates of the map origin
/// (the centre of the south-west cell).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGeoref {
    epsg: u32,
    origin_easting_m: f64,
    origin_northing_m: f64,
}

impl RawGeoref {
    fn resolve(&self) -> Result<crate::geo::Georef, ConfigError> {
        crate::geodesy::projected_definition(self.epsg)
            .map_err(|e| ConfigError::invalid("terrain.georef.epsg", self.epsg, e.to_string()))?;
        let origin_e = in_range(
            "terrain.georef.origin_easting_m",
            self.origin_easting_m,
            -1e7,
            1e7,
        )?;
        let origin_n = in_range(
            "terrain.georef.origin_northing_m",
            self.origin_northing_m,
            -1e7,
            2e7,
        )?;
        let georef = crate::geo::Georef {
            crs: crate::geo::CrsKind::Projected {
                epsg: Some(self.epsg),
            },
            origin_easting_m: origin_e,
            origin_northing_m: origin_n,
        };
        let conv = crate::geodesy::GeoConverter::new(&georef)
            .map_err(|e| ConfigError::invalid("terrain.georef.epsg", self.epsg, e.to_string()))?;
        conv.to_wgs84(crate::geo::MapPoint { x_m: 0.0, y_m: 0.0 })
            .map_err(|e| {
                ConfigError::invalid(
                    "terrain.georef",
                    format!("({origin_e}, {origin_n})"),
                    format!("the origin has no WGS84 position: {e}"),
                )
            })?;
        Ok(georef)
    }
}

fn default_fill() -> usize {
    NodataPolicy::default().max_fill_cells
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawUav {
    speed_kmh: f64,
    omega_max_deg_s: f64,
    vz_max_m_s: f64,
    h_min_agl_m: f64,
    h_max_agl_m: f64,
}

impl Default for RawUav {
    fn default() -> Self {
        RawUav {
            speed_kmh: 600.0,
            omega_max_deg_s: 25.0,
            vz_max_m_s: 8.0,
            h_min_agl_m: 35.0,
            h_max_agl_m: 250.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPose {
    x_m: f64,
    y_m: f64,
    #[serde(default = "default_agl")]
    agl_m: f64,
    #[serde(default)]
    heading_deg: Option<f64>,
}

fn default_agl() -> f64 {
    80.0
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    start: RawPose,
    goal: RawPose,
    #[serde(default = "default_goal_radius")]
    goal_radius_m: f64,
}

fn default_goal_radius() -> f64 {
    500.0
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadar {
    id: String,
    #[serde(default = "default_antenna")]
    antenna_agl_m: f64,
    #[serde(default = "default_radar_speed")]
    speed_m_s: f64,
    #[serde(default = "default_mode")]
    mode: PatrolMode,
    #[serde(default)]
    start_offset_m: f64,
    route: Vec<[f64; 2]>,
}

fn default_antenna() -> f64 {
    15.0
}
fn default_radar_speed() -> f64 {
    8.0
}
fn default_mode() -> PatrolMode {
    PatrolMode::PingPong
}

/// What the simulator does when the MPC finds no feasible rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnInfeasible {
    /// Apply the flagged least-detectable rollout and continue (exposure is then scored).
    Fallback,
    /// Stop the trial (the paper).
    Stop,
}

/// Closed-loop simulation parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Altitude model for the plant, the MPC and the evaluator.
    pub altitude_model: AltitudeModel,
    /// Plant sample rate [Hz] (at least 10).
    pub sample_hz: f64,
    /// Mission time limit [s]; 0 = 3 × straight-line time + 300 s.
    pub max_time_s: f64,
    /// Behaviour when no rollout is feasible.
    pub on_infeasible: OnInfeasible,
    /// Replan the reference when a radar is this far from its plan-time prediction [m]; 0 = never.
    pub replan_deviation_m: f64,
    /// Replan from the current state when the aircraft is this far behind the reference's
    /// schedule (time now minus the planned ETA of its closest reference point) [s]; the
    /// reference's certificate holds at its ETAs, and an MPC that waits (holding hidden while a
    /// radar covers the way ahead) flies on a schedule the plan never checked. At most one such
    /// replan per this many seconds; 0 = never.
    pub replan_lag_s: f64,
    /// Replan from the current state when the MPC finds no feasible rollout (fallback): the
    /// reference leads where a radar will see the aircraft, and the planner, searching the
    /// radars' predicted motion from here, may find a way the MPC's horizon cannot. The update
    /// is then solved again on the new reference. At most one such replan per this many
    /// seconds; 0 = never (the default since session 19: on Big Tujunga's 50 trials the
    /// references changing at every infeasible update led the aircraft into view more often
    /// than they led it out, 47/50 against 49/50; `docs/RESULTS.md`).
    pub replan_on_fallback_s: f64,
    /// Replan from the current state when an MPC update could certify no rollout for every
    /// position the uncertain radars may reach and flew one certified only for their
    /// predicted positions (`MpcStatus::uncertainty_uncovered`, not a fallback): the reference
    /// has stopped being robust to where the radars may go, which is how the closed-loop
    /// detections with aware tracks began (a funnel of feasible rollouts narrowing for tens of
    /// seconds before none was left), while the aircraft still has a way out. The update is
    /// then solved again on the new reference. A fallback does not trigger it (the
    /// references changing at every fallback update led into view: Big Tujunga seed 38,
    /// session 23; that is `replan_on_fallback_s`). At most one such replan per this many
    /// seconds; 0 = never. Point tracks never trigger it.
    pub replan_on_uncovered_s: f64,
    /// A replan from the current state (a radar's deviation, a schedule lag, a lost cover; not
    /// `replan_on_fallback_s`) is adopted when it is at most this many times as long as what
    /// is left of the current reference, or when the update solved again on it restores a
    /// cover the current one had lost; otherwise the current reference and the first solve's
    /// command stay ([`crate::mpc::adopt_replan`]). ≥ 1; 1e6 = adopt every replan (session 23).
    pub replan_max_detour: f64,
    /// D* Lite-MPC's threat-zone penalty: an edge into or out of a node some radar would
    /// detect from where it is now (σ_max, MODEL §8) costs `1 + p/2` (both ends: `1 + p`) times
    /// its length; D* Lite repairs its search when the zones move. 0 = the radar-free D* Lite
    /// of earlier sessions (plans once, never replans).
    pub dstar_threat_penalty: f64,
    /// Altitude AGL of the risk heat map figure [m].
    pub heatmap_agl_m: f64,
    /// Radar reports every few seconds, late and noisy ([`IntelDelivery`]); absent: every radar
    /// observed exactly at every control update (the paper).
    pub intel: Option<IntelDelivery>,
    /// Without `intel`: what the exact tracks tell the hard constraint. `aware` (default): each
    /// track carries its radar's maximum speed (the nominal patrol speed, which the truth never
    /// exceeds), so under `strict` the MPC covers every position the radar may reach from its
    /// observation ([`crate::radar::UncertainCover`]) instead of trusting the route forecast
    /// through jittered turns and dwells; `point`: the track is an exact point and its forecast
    /// is believed (the paper, and every table before session 22). No effect under `clip`
    /// (the cover runs with the continuous check only).
    pub tracks: IntelConstraint,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            altitude_model: AltitudeModel::Strict,
            sample_hz: 10.0,
            max_time_s: 0.0,
            on_infeasible: OnInfeasible::Fallback,
            replan_deviation_m: 1000.0,
            replan_lag_s: 30.0,
            replan_on_fallback_s: 0.0,
            replan_on_uncovered_s: 6.0,
            replan_max_detour: 2.0,
            dstar_threat_penalty: 10.0,
            heatmap_agl_m: 80.0,
            intel: None,
            tracks: IntelConstraint::Aware,
        }
    }
}

/// A radar of the scenario (nominal patrol).
#[derive(Debug, Clone)]
pub struct RadarSpec {
    /// Identifier.
    pub id: String,
    /// Antenna height above ground `h_R` [m].
    pub antenna_agl_m: f64,
    /// Patrol speed [m/s].
    pub speed_mps: f64,
    /// Traversal mode.
    pub mode: PatrolMode,
    /// Nominal start offset along the route [m].
    pub start_offset_m: f64,
    /// Nominal waypoints [m].
    pub route: Vec<MapPoint>,
    /// The nominal traversal loop.
    pub path: PatrolPath,
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Terrain.
    pub terrain: Terrain,
    /// Where the terrain came from.
    pub terrain_source: String,
    /// UAV limits.
    pub limits: UavLimits,
    /// Detection model.
    pub detection: DetectionModel,
    /// Start state (grid).
    pub start: UavState,
    /// Goal `(r, c)`.
    pub goal: (f64, f64),
    /// Goal AGL [m].
    pub goal_agl_m: f64,
    /// Goal acceptance radius [m].
    pub goal_radius_m: f64,
    /// Radars.
    pub radars: Vec<RadarSpec>,
    /// Per-trial patrol randomization.
    pub randomization: PatrolRandomization,
    /// Risk-A* parameters.
    pub planner: RiskAstarParams,
    /// MPC parameters.
    pub mpc: MpcParams,
    /// Simulation parameters.
    pub sim: SimParams,
}

/// Resolves a DEM path: absolute as is; relative against `data_dir`, else
/// `$RISK_GUIDANCE_DATA_DIR`, else `../shared/data/dem` (from the working directory).
pub fn resolve_data_file(file: &Path, data_dir: Option<&Path>) -> Result<PathBuf, ConfigError> {
    if file.is_absolute() {
        return Ok(file.to_path_buf());
    }
    let dir = match data_dir {
        Some(d) => d.to_path_buf(),
        None => match std::env::var_os("RISK_GUIDANCE_DATA_DIR") {
            Some(d) => PathBuf::from(d),
            None => PathBuf::from("../shared/data/dem"),
        },
    };
    let p = dir.join(file);
    if p.exists() {
        Ok(p)
    } else {
        Err(ConfigError::File {
            field: "terrain.dem".into(),
            message: format!(
                "{} not found (looked in {}; set --data-dir or RISK_GUIDANCE_DATA_DIR)",
                file.display(),
                dir.display()
            ),
        })
    }
}

/// Most radars a scenario may have (each adds LOS tests to every MPC check).
pub const MAX_RADARS: usize = 256;

impl Scenario {
    /// A Risk-A* request on this scenario's terrain, detection model, limits and altitude
    /// model, from `start` at `start_time_s` [s] to `goal` `(r, c)` at `goal_agl_m` [m AGL].
    /// The simulator, `mpc-step` and the planner node all plan through it.
    pub fn plan_request<'a>(
        &'a self,
        start: UavState,
        start_time_s: f64,
        (goal, goal_agl_m): ((f64, f64), f64),
        forecast: &'a dyn Forecast,
        cancel: &'a (dyn Fn() -> bool + Sync),
    ) -> PlanRequest<'a> {
        PlanRequest {
            terrain: &self.terrain,
            detection: &self.detection,
            limits: self.limits,
            start,
            start_time_s,
            goal,
            goal_agl_m,
            forecast,
            cancel,
            altitude_model: self.sim.altitude_model,
        }
    }

    /// An MPC update's input on this scenario's terrain, detection model, limits and altitude
    /// model. The simulator, `mpc-step` and the MPC node all run the MPC through it.
    pub fn mpc_input<'a>(
        &'a self,
        state: UavState,
        time_s: f64,
        prev_control: Control,
        reference: &'a ReferencePath,
        forecast: &'a dyn Forecast,
    ) -> MpcInput<'a> {
        MpcInput {
            terrain: &self.terrain,
            detection: &self.detection,
            limits: self.limits,
            altitude_model: self.sim.altitude_model,
            state,
            time_s,
            prev_control,
            reference,
            forecast,
        }
    }
}

impl Scenario {
    /// A fingerprint of everything that decides a trial: the terrain samples, grid and LOS mode,
    /// and every other field at full precision (not where the DEM file was found: the same
    /// samples read from another directory give the same fingerprint). Two shards of one campaign must agree on it.
    /// It is stable for one build of this crate (std's SipHash with fixed keys), not across
    /// compiler releases: merge shards produced by the same binary.
    pub fn fingerprint(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        let t = &self.terrain;
        (t.rows(), t.cols(), t.cell_size_m().to_bits()).hash(&mut h);
        format!("{:?}", t.los_mode()).hash(&mut h);
        for z in t.samples() {
            z.to_bits().hash(&mut h);
        }
        format!(
            "{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}",
            self.name,
            self.limits,
            self.detection,
            self.start,
            self.goal,
            self.goal_agl_m,
            self.goal_radius_m,
            self.radars,
            self.randomization,
            self.planner,
            self.mpc,
            self.sim,
        )
        .hash(&mut h);
        h.finish()
    }

    /// The embedded default scenario.
    pub fn embedded_default() -> Result<Scenario, ConfigError> {
        Self::from_yaml(DEFAULT_SCENARIO_YAML, "<embedded default>", None, None)
    }

    /// Loads a scenario file. `dem_override` replaces the terrain.
    pub fn load(
        path: &Path,
        data_dir: Option<&Path>,
        dem_override: Option<&Path>,
    ) -> Result<Scenario, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            field: "--scenario".into(),
            message: format!("{}: {e}", path.display()),
        })?;
        Self::from_yaml(&text, &path.display().to_string(), data_dir, dem_override)
    }

    /// The top-level `sections` (e.g. `uav`, `mpc`) of a scenario text with every default
    /// filled in: what the nodes declare as parameters.
    pub fn effective_model_sections(
        text: &str,
        source_name: &str,
        sections: &[&str],
    ) -> Result<serde_norway::Value, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            source_name: source_name.to_string(),
            message,
        };
        let raw: RawScenario = serde_norway::from_str(text).map_err(|e| parse(e.to_string()))?;
        let full = serde_norway::to_value(&raw).map_err(|e| parse(e.to_string()))?;
        let mut out = serde_norway::Mapping::new();
        if let serde_norway::Value::Mapping(m) = full {
            for (k, v) in m {
                if k.as_str().is_some_and(|k| sections.contains(&k)) {
                    out.insert(k, v);
                }
            }
        }
        Ok(serde_norway::Value::Mapping(out))
    }

    /// Parses and validates YAML text.
    pub fn from_yaml(
        text: &str,
        source_name: &str,
        data_dir: Option<&Path>,
        dem_override: Option<&Path>,
    ) -> Result<Scenario, ConfigError> {
        let raw: RawScenario = serde_norway::from_str(text).map_err(|e| ConfigError::Parse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        Self::validate(raw, data_dir, dem_override)
    }

    fn validate(
        raw: RawScenario,
        data_dir: Option<&Path>,
        dem_override: Option<&Path>,
    ) -> Result<Scenario, ConfigError> {
        let policy = NodataPolicy {
            max_fill_cells: raw.terrain.nodata_max_fill_cells,
            ..NodataPolicy::default()
        };
        let load_dem = |f: &Path| -> Result<(Terrain, String), ConfigError> {
            let p = resolve_data_file(f, data_dir)?;
            let t = read_geotiff(&p, &policy).map_err(|e| ConfigError::File {
                field: "terrain.dem".into(),
                message: e.to_string(),
            })?;
            Ok((t, p.display().to_string()))
        };
        // A DEM override replaces the whole terrain section, its georef included.
        if raw.terrain.georef.is_some() && dem_override.is_none() && raw.terrain.dem.is_some() {
            return Err(ConfigError::invalid(
                "terrain.georef",
                "given with a DEM",
                "a DEM carries its own georeference; terrain.georef places synthetic terrain only",
            ));
        }
        let (terrain, terrain_source) =
            match (dem_override, &raw.terrain.dem, &raw.terrain.synthetic) {
                (Some(f), _, _) => load_dem(f)?,
                (None, Some(f), None) => load_dem(f)?,
                (None, None, Some(s)) => {
                    let t = s.generate().map_err(|e| {
                        ConfigError::invalid(
                            format!("terrain.synthetic.{}", e.field),
                            e.value,
                            "invalid synthetic terrain parameter",
                        )
                    })?;
                    let t = match &raw.terrain.georef {
                        Some(g) => t.with_georef(g.resolve()?),
                        None => t,
                    };
                    (t, format!("synthetic(seed={})", s.seed))
                }
                (None, Some(_), Some(_)) => {
                    return Err(ConfigError::invalid(
                        "terrain",
                        "dem and synthetic",
                        "give exactly one of terrain.dem or terrain.synthetic",
                    ));
                }
                (None, None, None) => {
                    return Err(ConfigError::invalid(
                        "terrain",
                        "{}",
                        "give terrain.dem or terrain.synthetic",
                    ));
                }
            };
        let terrain = terrain.with_los_mode(raw.terrain.los);
        let u = &raw.uav;
        let limits = UavLimits {
            speed_mps: positive_at_most("uav.speed_kmh", u.speed_kmh, 3000.0)? / 3.6,
            omega_max_rad_s: positive_at_most("uav.omega_max_deg_s", u.omega_max_deg_s, 180.0)?
                .to_radians(),
            vz_max_mps: positive_at_most("uav.vz_max_m_s", u.vz_max_m_s, 200.0)?,
            h_min_agl_m: in_range("uav.h_min_agl_m", u.h_min_agl_m, 0.0, 10_000.0)?,
            h_max_agl_m: positive_at_most("uav.h_max_agl_m", u.h_max_agl_m, 20_000.0)?,
        };
        if limits.h_max_agl_m <= limits.h_min_agl_m {
            return Err(ConfigError::invalid(
                "uav.h_max_agl_m",
                u.h_max_agl_m,
                "must exceed uav.h_min_agl_m",
            ));
        }
        raw.radar.validate().map_err(|e| {
            ConfigError::invalid(
                format!("radar.{}", e.field),
                e.value,
                "must be finite (and > 0 where physical)",
            )
        })?;
        positive("rcs.sigma_front_m2", raw.rcs.sigma_front_m2)?;
        positive("rcs.sigma_side_m2", raw.rcs.sigma_side_m2)?;
        non_negative("los_clearance_m", raw.los_clearance_m)?;
        let detection = DetectionModel::new(raw.radar, raw.rcs, raw.los_clearance_m);

        let g = *terrain.geometry();
        let (xmax, ymax) = g.extent_m();
        let in_map = |field: &str, x: f64, y: f64| -> Result<(f64, f64), ConfigError> {
            finite(&format!("{field}.x_m"), x)?;
            finite(&format!("{field}.y_m"), y)?;
            if !(0.0..=xmax).contains(&x) || !(0.0..=ymax).contains(&y) {
                return Err(ConfigError::invalid(
                    field,
                    format!("({x}, {y})"),
                    format!("outside the map [0, {xmax:.0}] x [0, {ymax:.0}] m"),
                ));
            }
            let p = g.to_grid(MapPoint { x_m: x, y_m: y });
            Ok((p.r, p.c))
        };
        let m = &raw.mission;
        let (sr, sc) = in_map("mission.start", m.start.x_m, m.start.y_m)?;
        let (gr, gc) = in_map("mission.goal", m.goal.x_m, m.goal.y_m)?;
        // Start and goal heights: finite and inside the AGL band.
        let in_band = |field: &str, v: f64, what: &str| {
            finite(field, v)?;
            if v < limits.h_min_agl_m || v > limits.h_max_agl_m {
                return Err(ConfigError::invalid(
                    field,
                    v,
                    format!(
                        "{what}need [{}, {}] m AGL",
                        limits.h_min_agl_m, limits.h_max_agl_m
                    ),
                ));
            }
            Ok(())
        };
        in_band(
            "mission.start.agl_m",
            m.start.agl_m,
            "start is in terrain or above the band: ",
        )?;
        in_band("mission.goal.agl_m", m.goal.agl_m, "")?;
        positive_at_most("mission.goal_radius_m", m.goal_radius_m, 1e6)?;
        let yaw = match m.start.heading_deg {
            Some(h) => finite("mission.start.heading_deg", h)?.to_radians(),
            None => (m.goal.y_m - m.start.y_m).atan2(m.goal.x_m - m.start.x_m),
        };
        let start = UavState {
            r: sr,
            c: sc,
            psi_rad: crate::geo::enu_yaw_to_grid_heading(yaw),
            h_asl_m: terrain.elevation(sr, sc) + m.start.agl_m,
        };

        count_in_range("radars (count)", raw.radars.len(), 1, MAX_RADARS)?;
        let mut seen = std::collections::BTreeSet::new();
        for (i, r) in raw.radars.iter().enumerate() {
            let id = r.id.trim();
            if id.is_empty() || id == "~" || id.eq_ignore_ascii_case("null") {
                return Err(ConfigError::invalid(
                    format!("radars[{i}].id"),
                    format!("{:?}", r.id),
                    "a radar needs a non-empty id",
                ));
            }
            if !seen.insert(id.to_string()) {
                return Err(ConfigError::invalid(
                    format!("radars[{i}].id"),
                    format!("{:?}", r.id),
                    "duplicate radar id",
                ));
            }
        }
        let mut radars = Vec::with_capacity(raw.radars.len());
        for (i, r) in raw.radars.iter().enumerate() {
            let f = |k: &str| format!("radars[{i}].{k}");
            in_range(&f("antenna_agl_m"), r.antenna_agl_m, 0.0, 1000.0)?;
            positive_at_most(&f("speed_m_s"), r.speed_m_s, 1000.0)?;
            in_range(&f("start_offset_m"), r.start_offset_m, -1e7, 1e7)?;
            count_in_range(&f("route (waypoints)"), r.route.len(), 2, 10_000)?;
            let mut route = Vec::new();
            for (k, w) in r.route.iter().enumerate() {
                in_map(&f(&format!("route[{k}]")), w[0], w[1])?;
                route.push(MapPoint {
                    x_m: w[0],
                    y_m: w[1],
                });
            }
            let path = PatrolPath::new(&route, r.mode);
            if path.length_m() <= 0.0 {
                return Err(ConfigError::invalid(
                    f("route"),
                    "all waypoints equal",
                    "route must have length > 0",
                ));
            }
            radars.push(RadarSpec {
                id: r.id.clone(),
                antenna_agl_m: r.antenna_agl_m,
                speed_mps: r.speed_m_s,
                mode: r.mode,
                start_offset_m: r.start_offset_m,
                route,
                path,
            });
        }
        let pr = &raw.patrol_randomization;
        in_range(
            "patrol_randomization.waypoint_jitter_m",
            pr.waypoint_jitter_m,
            0.0,
            100_000.0,
        )?;
        in_range(
            "patrol_randomization.dwell_max_s",
            pr.dwell_max_s,
            0.0,
            86_400.0,
        )?;
        in_range(
            "patrol_randomization.start_phase_max_m",
            pr.start_phase_max_m,
            0.0,
            1e7,
        )?;
        validate_planner(&raw.planner)?;
        validate_mpc(&raw.mpc)?;
        let s = &raw.sim;
        in_range("sim.sample_hz", s.sample_hz, 10.0, 1000.0)?;
        in_range("sim.max_time_s", s.max_time_s, 0.0, 1e6)?;
        in_range("sim.replan_deviation_m", s.replan_deviation_m, 0.0, 1e7)?;
        in_range("sim.replan_lag_s", s.replan_lag_s, 0.0, 1e6)?;
        in_range("sim.replan_on_fallback_s", s.replan_on_fallback_s, 0.0, 1e6)?;
        in_range(
            "sim.replan_on_uncovered_s",
            s.replan_on_uncovered_s,
            0.0,
            1e6,
        )?;
        in_range("sim.replan_max_detour", s.replan_max_detour, 1.0, 1e6)?;
        in_range("sim.dstar_threat_penalty", s.dstar_threat_penalty, 0.0, 1e6)?;
        in_range("sim.heatmap_agl_m", s.heatmap_agl_m, 0.0, 20_000.0)?;
        if let Some(i) = &s.intel {
            validate_intel(i)?;
        }
        Ok(Scenario {
            name: raw.name,
            terrain,
            terrain_source,
            limits,
            detection,
            start,
            goal: (gr, gc),
            goal_agl_m: m.goal.agl_m,
            goal_radius_m: m.goal_radius_m,
            radars,
            randomization: raw.patrol_randomization,
            planner: raw.planner,
            mpc: raw.mpc,
            sim: raw.sim,
        })
    }

    /// Mission time limit [s].
    pub fn max_time_s(&self) -> f64 {
        if self.sim.max_time_s > 0.0 {
            return self.sim.max_time_s;
        }
        let d = ((self.goal.0 - self.start.r).powi(2) + (self.goal.1 - self.start.c).powi(2))
            .sqrt()
            * self.terrain.cell_size_m();
        3.0 * d / self.limits.speed_mps + 300.0
    }
}

fn validate_planner(p: &RiskAstarParams) -> Result<(), ConfigError> {
    in_range("planner.layer_spacing_m", p.layer_spacing_m, 0.5, 1000.0)?;
    count_in_range("planner.downsample", p.downsample, 0, 256)?;
    count_in_range("planner.max_repairs", p.max_repairs, 0, 100)?;
    count_in_range("planner.time_labels", p.time_labels, 1, 16)?;
    count_in_range(
        "planner.fallback_time_labels",
        p.fallback_time_labels,
        0,
        16,
    )?;
    in_range("planner.time_label_s", p.time_label_s, 0.1, 3600.0)?;
    in_range(
        "planner.uncertain_horizon_s",
        p.uncertain_horizon_s,
        0.0,
        86_400.0,
    )?;
    in_range(
        "planner.uncertainty_guard_s",
        p.uncertainty_guard_s,
        0.0,
        86_400.0,
    )?;
    in_range("planner.distance_weight", p.distance_weight, 0.0, 1e6)?;
    in_range("planner.risk_weight", p.risk_weight, 0.0, 1e12)?;
    positive_at_most("planner.kappa_fraction", p.kappa_fraction, 100.0)?;
    positive_at_most("planner.prune_fraction", p.prune_fraction, 1.0)?;
    positive_at_most("planner.max_time_s", p.max_time_s, 86_400.0)?;
    in_range("planner.resample_step_m", p.resample_step_m, 1.0, 10_000.0)?;
    in_range("planner.forecast_step_s", p.forecast_step_s, 0.01, 600.0)?;
    // 0 = nodes only (the paper); otherwise at least 1 m between checks.
    if p.edge_radar_spacing_m != 0.0 {
        in_range(
            "planner.edge_radar_spacing_m",
            p.edge_radar_spacing_m,
            1.0,
            100_000.0,
        )?;
    }
    in_range("planner.masking_margin_m", p.masking_margin_m, 0.0, 1000.0)?;
    in_range("planner.start_escape_m", p.start_escape_m, 0.0, 1e6)?;
    count_in_range("planner.max_expansions", p.max_expansions, 1, 2_000_000_000)?;
    count_in_range(
        "planner.max_radar_tests",
        usize::try_from(p.max_radar_tests).unwrap_or(usize::MAX),
        1,
        1_000_000_000_000,
    )?;
    positive_at_most("planner.climb_fraction", p.climb_fraction, 1.0)?;
    positive_at_most("planner.turn_rate_fraction", p.turn_rate_fraction, 1.0)?;
    Ok(())
}

/// Checks the `mpc` section (every field in range, naming the field); a node re-checks a
/// run-time change of its weights with it.
pub fn validate_mpc(p: &MpcParams) -> Result<(), ConfigError> {
    in_range("mpc.dt_s", p.dt_s, 0.1, 60.0)?;
    count_in_range("mpc.n1", p.n1, 1, 100)?;
    count_in_range("mpc.n2", p.n2, 1, 100)?;
    for (name, g) in [("mpc.grid", p.grid), ("mpc.stall_grid", p.stall_grid)] {
        // Each count bounded first: the pair count must not wrap.
        count_in_range(&format!("{name}.n_omega"), g.n_omega, 1, 400)?;
        count_in_range(&format!("{name}.n_vz"), g.n_vz, 1, 400)?;
        if g.pairs() > 400 {
            return Err(ConfigError::invalid(
                name,
                format!("{} x {}", g.n_omega, g.n_vz),
                "need 1..=400 pairs per segment",
            ));
        }
    }
    in_range(
        "mpc.max_check_spacing_m",
        p.max_check_spacing_m,
        1.0,
        100_000.0,
    )?;
    in_range("mpc.h_ref_agl_m", p.h_ref_agl_m, 0.0, 20_000.0)?;
    positive_at_most("mpc.kappa_fraction", p.kappa_fraction, 100.0)?;
    positive_at_most("mpc.hard_fraction", p.hard_fraction, 1.0)?;
    in_range("mpc.masking_margin_m", p.masking_margin_m, 0.0, 1000.0)?;
    in_range(
        "mpc.uncertain_horizon_s",
        p.uncertain_horizon_s,
        0.0,
        3600.0,
    )?;
    in_range("mpc.agl_margin_m", p.agl_margin_m, 0.0, 1000.0)?;
    in_range("mpc.lookahead_m", p.lookahead_m, 0.0, 1e6)?;
    in_range("mpc.stall_radius_m", p.stall_radius_m, 0.0, 1e6)?;
    count_in_range("mpc.stall.window_updates", p.stall.window_updates, 1, 1000)?;
    in_range(
        "mpc.stall.min_progress_fraction",
        p.stall.min_progress_fraction,
        0.0,
        1.0,
    )?;
    let tf = &p.terrain_follow;
    in_range("mpc.terrain_follow.min_agl_m", tf.min_agl_m, 0.0, 20_000.0)?;
    in_range(
        "mpc.terrain_follow.max_agl_m",
        tf.max_agl_m,
        tf.min_agl_m,
        20_000.0,
    )?;
    in_range("mpc.terrain_follow.lookahead_s", tf.lookahead_s, 0.0, 600.0)?;
    positive_at_most("mpc.pursuit_distance_m", p.pursuit_distance_m, 1e6)?;
    in_range("mpc.band_check_hz", p.band_check_hz, 0.1, 1000.0)?;
    let w = &p.weights;
    for (k, v) in [
        ("tracking", w.tracking),
        ("altitude", w.altitude),
        ("omega", w.omega),
        ("climb", w.climb),
        ("delta_omega", w.delta_omega),
        ("delta_climb", w.delta_climb),
        ("risk", w.risk),
        ("terminal", w.terminal),
        ("stall", w.stall),
        ("ceiling", w.ceiling),
    ] {
        in_range(&format!("mpc.weights.{k}"), v, 0.0, 1e12)?;
    }
    Ok(())
}

/// Checks `sim.intel` (every field finite and in range, naming the field).
pub fn validate_intel(i: &IntelDelivery) -> Result<(), ConfigError> {
    in_range("sim.intel.interval_s", i.interval_s, 0.1, 86_400.0)?;
    in_range("sim.intel.delay_max_s", i.delay_max_s, 0.0, 86_400.0)?;
    in_range(
        "sim.intel.position_noise_m",
        i.position_noise_m,
        0.0,
        100_000.0,
    )?;
    in_range(
        "sim.intel.velocity_noise_m_s",
        i.velocity_noise_m_s,
        0.0,
        1_000.0,
    )?;
    Ok(())
}
