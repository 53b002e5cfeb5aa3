//! `plan`: Risk-A* alone from the scenario's start.

use std::path::Path;

use serde::Serialize;

use super::{AppError, create_dir, plan_figure, write_json_file};
use crate::kinematics::AltitudeModel;
use crate::planner::PlanOutcome;
use crate::report;
use crate::sim::{Scenario, plan_from, radar_truth, tracks_at};

/// What a plan produced.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// The planner's outcome (path, effort, legs).
    #[serde(flatten)]
    pub outcome: PlanOutcome,
    /// The altitude model it was planned for.
    pub altitude_model: AltitudeModel,
    /// Whether the reference was certified detection-free between its points.
    pub certified: bool,
}

impl PlanReport {
    /// One line: model, search, effort, path length and margin.
    pub fn line(&self, eta: f64) -> String {
        let o = &self.outcome;
        format!(
            "Risk-A* ({:?} altitude model, {} search{}{}): {} expansions, {} radar tests, {:.3} s, downsample {} | path {:.0} m, {} points, min margin {:.1} (eta {:.1})",
            self.altitude_model,
            if o.flyable { "flyable" } else { "paper's" },
            match (self.certified, o.repairs) {
                (false, _) => String::new(),
                (true, 0) => ", certified between points".to_string(),
                (true, n) => format!(", certified between points after {n} repairs"),
            },
            if o.guard_s > 0.0 {
                format!(", {:.0} s uncertainty guard", o.guard_s)
            } else {
                String::new()
            },
            o.expansions,
            o.radar_tests,
            o.planning_time_s,
            o.downsample,
            o.path.length_m(),
            o.path.points.len(),
            o.path.min_margin(),
            eta
        )
    }
}

/// Plans against the radar realization `seed` observed at t = 0 and writes `reference.json`,
/// `reference.csv` (readable by `mpc-step --reference`) and `reference.png` into `out`.
pub fn plan(sc: &Scenario, seed: u64, out: &Path) -> Result<PlanReport, AppError> {
    create_dir(out)?;
    let truth = radar_truth(sc, seed);
    let tracks = tracks_at(sc, &truth, 0.0);
    let outcome = plan_from(sc, &tracks, sc.start, 0.0)?;
    let rep = PlanReport {
        outcome,
        altitude_model: sc.sim.altitude_model,
        certified: sc.planner.continuous_check.resolve(sc.sim.altitude_model),
    };
    write_json_file(&out.join("reference.json"), &rep)?;
    report::write_csv(
        &out.join("reference.csv"),
        &report::reference_rows(sc.terrain.geometry(), &rep.outcome.path),
    )?;
    plan_figure(sc, &tracks, &rep.outcome.path, &out.join("reference.png"))?;
    Ok(rep)
}
