//! The figures each command draws (the drawing itself is in [`crate::report`]).

use std::path::Path;

use super::{AppError, routes};
use crate::planner::ReferencePath;
use crate::radar::{Forecast, RadarSite, RadarTrack, TrackForecast};
use crate::report;
use crate::sim::experiment::{ExperimentRow, Suite};
use crate::sim::{Sample, Scenario, TrialResult, radar_truth, run_method_trial, tracks_at};

/// Radar sites of `tracks` at time `t_s`.
fn sites_at(sc: &Scenario, tracks: &[RadarTrack], t_s: f64) -> Vec<RadarSite> {
    let mut v = Vec::new();
    TrackForecast::new(&sc.terrain, tracks).sites_at(t_s, &mut v);
    v
}

/// Sites of trial `seed`'s radar truth at t = 0.
fn sites_at_start(sc: &Scenario, seed: u64) -> Vec<RadarSite> {
    let truth = radar_truth(sc, seed);
    sites_at(sc, &tracks_at(sc, &truth, 0.0), 0.0)
}

/// A trial's figures: `risk_heatmap.png` (risk at `heatmap_agl_m`, reference and executed
/// path), `terrain_3d.png`, and the time series `metric.png`, `agl.png`, `los.png`,
/// `sigma.png`.
pub fn trial_figures(sc: &Scenario, r: &TrialResult, out: &Path) -> Result<(), AppError> {
    let sites = sites_at_start(sc, r.seed);
    let agl = sc.sim.heatmap_agl_m;
    report::plot_heatmap(
        &out.join("risk_heatmap.png"),
        &format!(
            "{}: risk at {agl:.0} m AGL (t = 0, sigma_max), trial seed {}",
            sc.name, r.seed
        ),
        &sc.terrain,
        &sc.detection,
        &sites,
        &routes(sc),
        agl,
        Some(&r.reference),
        &[("executed", &r.samples)],
    )?;
    report::plot_terrain_3d(
        &out.join("terrain_3d.png"),
        &format!("{}: terrain and executed trajectory", sc.name),
        &sc.terrain,
        &r.samples,
    )?;
    let t: Vec<f64> = r.samples.iter().map(|s| s.t_s).collect();
    report::plot_series(
        &out.join("metric.png"),
        "Fused detectability M(t) / eta (detected where >= 1; log scale)",
        "M / eta [-]",
        &t,
        &[("M / eta (1e-4: unseen)", &r.series.metric_ratio)],
        Some(("threshold M = eta", 1.0)),
        report::YScale::Log10 { floor: 1e-4 },
    )?;
    let agl: Vec<f64> = r.samples.iter().map(|s| s.h_agl_m).collect();
    let floor = vec![sc.limits.h_min_agl_m; agl.len()];
    let ceiling = vec![sc.limits.h_max_agl_m; agl.len()];
    report::plot_series(
        &out.join("agl.png"),
        &format!(
            "Height above terrain ({:?} altitude model; band [h_min, h_max])",
            sc.sim.altitude_model
        ),
        "h_AGL [m]",
        &t,
        &[
            ("height above terrain", &agl),
            ("h_min", &floor),
            ("h_max", &ceiling),
        ],
        Some(("terrain (0 m AGL)", 0.0)),
        report::YScale::Linear,
    )?;
    let los: Vec<f64> = r.series.los.iter().map(|&b| b as u8 as f64).collect();
    report::plot_series(
        &out.join("los.png"),
        "Line of sight to any radar within range (1 = visible)",
        "LOS [0/1]",
        &t,
        &[("LOS to a radar", &los)],
        None,
        report::YScale::Linear,
    )?;
    report::plot_series(
        &out.join("sigma.png"),
        "RCS towards the most detecting (else nearest) radar",
        "sigma [m^2]",
        &t,
        &[("sigma(alpha)", &r.series.sigma_m2)],
        None,
        report::YScale::Linear,
    )?;
    Ok(())
}

/// The plan's figure: the reference over the risk at `heatmap_agl_m` at t = 0.
pub fn plan_figure(
    sc: &Scenario,
    tracks: &[RadarTrack],
    path: &ReferencePath,
    file: &Path,
) -> Result<(), AppError> {
    report::plot_heatmap(
        file,
        &format!(
            "{}: Risk-A* reference over risk at {:.0} m AGL (t = 0)",
            sc.name, sc.sim.heatmap_agl_m
        ),
        &sc.terrain,
        &sc.detection,
        &sites_at(sc, tracks, 0.0),
        &routes(sc),
        sc.sim.heatmap_agl_m,
        Some(path),
        &[],
    )?;
    Ok(())
}

/// An experiment's figures: [`experiment_boxplots`] and [`experiment_paths`].
pub fn experiment_figures(
    sc: &Scenario,
    suite: Suite,
    seed: u64,
    rows: &[ExperimentRow],
    out: &Path,
) -> Result<(), AppError> {
    experiment_boxplots(rows, out)?;
    experiment_paths(sc, suite, seed, out)
}

/// `box_total_time.png` and `box_los_visible.png`: T and LOS-visible time per (variant,
/// method), drawn from the rows alone (so a merge of shards draws them too).
pub fn experiment_boxplots(rows: &[ExperimentRow], out: &Path) -> Result<(), AppError> {
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in rows {
        let k = (r.variant.as_str(), r.method.as_str());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let group = |value: fn(&ExperimentRow) -> f64| -> Vec<(String, Vec<f64>)> {
        keys.iter()
            .map(|&(v, m)| {
                let label = if v == "nominal" {
                    m.to_string()
                } else {
                    format!("{m} ({v})")
                };
                let vals = rows
                    .iter()
                    .filter(|r| r.variant == v && r.method == m && r.error.is_none())
                    .map(value)
                    .collect();
                (label, vals)
            })
            .collect()
    };
    report::plot_boxplots(
        &out.join("box_total_time.png"),
        "Total time T per method",
        "T [s]",
        &group(|r| r.total_time_s),
    )?;
    report::plot_boxplots(
        &out.join("box_los_visible.png"),
        "LOS-visible duration per method",
        "LOS-visible [s]",
        &group(|r| r.los_visible_s),
    )?;
    Ok(())
}

/// `paths.png`: every method's executed path of trial 0 (seed `seed`), flown again; nothing
/// for the suites whose variants change the scenario (sensitivity, rcs, rcs-sensitivity).
pub fn experiment_paths(
    sc: &Scenario,
    suite: Suite,
    seed: u64,
    out: &Path,
) -> Result<(), AppError> {
    if matches!(
        suite,
        Suite::Sensitivity | Suite::Rcs | Suite::RcsSensitivity
    ) {
        return Ok(());
    }
    let flown: Vec<(&str, TrialResult)> = suite
        .methods()
        .into_iter()
        .filter_map(|m| {
            run_method_trial(sc, seed, m, &|_| {})
                .ok()
                .map(|r| (m.label(), r))
        })
        .collect();
    let paths: Vec<(&str, &[Sample])> = flown
        .iter()
        .map(|(l, r)| (*l, r.samples.as_slice()))
        .collect();
    report::plot_heatmap(
        &out.join("paths.png"),
        &format!(
            "{}: executed paths, trial 0 (seed {seed}), risk at {:.0} m AGL (t = 0)",
            sc.name, sc.sim.heatmap_agl_m
        ),
        &sc.terrain,
        &sc.detection,
        &sites_at_start(sc, seed),
        &routes(sc),
        sc.sim.heatmap_agl_m,
        None,
        &paths,
    )?;
    Ok(())
}
