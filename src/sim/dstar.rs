//! D* Lite-MPC's reference generator (MODEL §8): D* Lite over the baseline layered grid whose
//! obstacles are the radars' threat zones where the radars are *now* (no prediction in
//! time). On an intelligence update the zones move: the nodes that left a zone are freed, the
//! nodes that entered one are penalised, the start moves to the aircraft, and D* Lite repairs
//! its previous search instead of starting over — the paper's "geometry-oriented replanning
//! method under moving radar configurations".

use super::Scenario;
use super::methods::{ReferenceError, grid_node_at, to_reference, wrap_polyline};
use crate::geo::MapPoint;
use crate::kinematics::UavState;
use crate::planner::baselines::{DStarLite, threatened_nodes};
use crate::planner::{LayeredGrid, NodeId, ReferencePath};
use crate::radar::{Forecast, RadarTrack, TrackForecast};

/// The Theta*/D* Lite grid of a scenario: the Risk-A* down-sampling, layers, climb and terrain
/// rules, no radar.
pub fn baseline_grid(sc: &Scenario) -> LayeredGrid<'_> {
    let p = &sc.planner;
    LayeredGrid::new(
        &sc.terrain,
        p.factor_for(sc.terrain.cell_size_m(), &sc.limits),
        p.layer_spacing_m,
        sc.limits,
        p.check_edges,
    )
}

/// One trial's incremental D* Lite (it keeps its search between replans).
pub struct DStarReplanner<'g, 'a> {
    dstar: DStarLite<'g, 'a>,
    grid: &'g LayeredGrid<'a>,
    /// The penalised nodes (sorted).
    threatened: Vec<NodeId>,
    /// Where each radar was when the zones were computed (empty before the first plan).
    zones_at: Vec<MapPoint>,
}

/// What one D* Lite plan did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DStarPlanStats {
    /// Vertex expansions of this plan (the repair only, after the first).
    pub expansions: usize,
    /// Nodes whose penalty changed.
    pub changed_nodes: usize,
    /// Threatened nodes now.
    pub threatened_nodes: usize,
    /// Time spent computing the zones [s].
    pub zones_s: f64,
    /// Time spent in the D* Lite search (repair or first search) [s].
    pub search_s: f64,
    /// Cost of the grid path (penalised length) [m].
    pub cost_m: f64,
}

impl<'g, 'a> DStarReplanner<'g, 'a> {
    /// A replanner on `grid` from the aircraft at `state` to the scenario's goal (the goal
    /// cell's layer nearest the goal altitude).
    pub fn new(grid: &'g LayeredGrid<'a>, sc: &Scenario, state: UavState) -> Self {
        let goal_h = sc.terrain.elevation(sc.goal.0, sc.goal.1) + sc.goal_agl_m;
        let start = grid_node_at(grid, state.r, state.c, state.h_asl_m);
        let goal = grid_node_at(grid, sc.goal.0, sc.goal.1, goal_h);
        DStarReplanner {
            dstar: DStarLite::new(grid, start, goal),
            grid,
            threatened: Vec::new(),
            zones_at: Vec::new(),
        }
    }

    /// The D* Lite search (its penalties, start and costs).
    pub fn search(&self) -> &DStarLite<'g, 'a> {
        &self.dstar
    }

    /// The largest distance [m] between where a radar was when the zones were computed and
    /// where `tracks` put it at `t_s` (infinite before the first plan or when the radar count
    /// changed).
    pub fn deviation_m(&self, tracks: &[RadarTrack], t_s: f64) -> f64 {
        if self.zones_at.len() != tracks.len() {
            return f64::INFINITY;
        }
        self.zones_at
            .iter()
            .zip(tracks)
            .map(|(a, tr)| {
                let b = tr.predict(t_s);
                (a.x_m - b.x_m).hypot(a.y_m - b.y_m)
            })
            .fold(0.0, f64::max)
    }

    /// Plans from `state` at `t_s` with the radars where `tracks` put them now: moves the
    /// zones (penalty `sc.sim.dstar_threat_penalty`; 0 = no zones), moves the start, repairs.
    pub fn plan(
        &mut self,
        sc: &Scenario,
        tracks: &[RadarTrack],
        state: UavState,
        t_s: f64,
    ) -> Result<(ReferencePath, DStarPlanStats), ReferenceError> {
        let before = self.dstar.expansions;
        let penalty = sc.sim.dstar_threat_penalty;
        let t_zones = std::time::Instant::now();
        let now = if penalty > 0.0 {
            let mut sites = Vec::new();
            TrackForecast::new(&sc.terrain, tracks).sites_at(t_s, &mut sites);
            threatened_nodes(self.grid, &sc.terrain, &sc.detection, &sites)
        } else {
            Vec::new()
        };
        let zones_s = t_zones.elapsed().as_secs_f64();
        let changes = sorted_difference(&self.threatened, &now, penalty);
        let t_search = std::time::Instant::now();
        self.zones_at = tracks.iter().map(|tr| tr.predict(t_s)).collect();
        self.dstar
            .move_start(grid_node_at(self.grid, state.r, state.c, state.h_asl_m));
        // `set_penalties` resumes the search (also with no change, for the moved start).
        self.dstar.set_penalties(&changes);
        let stats = DStarPlanStats {
            expansions: self.dstar.expansions - before,
            changed_nodes: changes.len(),
            threatened_nodes: now.len(),
            zones_s,
            search_s: t_search.elapsed().as_secs_f64(),
            cost_m: self.dstar.cost(),
        };
        self.threatened = now;
        let g = self.dstar.path().ok_or(ReferenceError::NoPath("D* Lite"))?;
        let poly = wrap_polyline(sc, state, g.points);
        Ok((to_reference(sc, tracks, poly, t_s), stats))
    }
}

/// Penalty changes from the sorted node set `old` to the sorted set `new`: nodes only in `old`
/// go back to 0, nodes only in `new` get `penalty`.
fn sorted_difference(old: &[NodeId], new: &[NodeId], penalty: f64) -> Vec<(NodeId, f64)> {
    let (mut a, mut b) = (0, 0);
    let mut out = Vec::new();
    while a < old.len() || b < new.len() {
        match (old.get(a), new.get(b)) {
            (Some(&x), Some(&y)) if x == y => (a, b) = (a + 1, b + 1),
            (Some(&x), Some(&y)) if x < y => {
                out.push((x, 0.0));
                a += 1;
            }
            (Some(_), Some(&y)) => {
                out.push((y, penalty));
                b += 1;
            }
            (Some(&x), None) => {
                out.push((x, 0.0));
                a += 1;
            }
            (None, Some(&y)) => {
                out.push((y, penalty));
                b += 1;
            }
            (None, None) => unreachable!(),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::sorted_difference;

    #[test]
    fn difference_frees_the_old_and_penalises_the_new() {
        let d = sorted_difference(&[1, 3, 5, 9], &[2, 3, 9, 10], 4.0);
        assert_eq!(d, vec![(1, 0.0), (2, 4.0), (5, 0.0), (10, 4.0)]);
        assert!(sorted_difference(&[1, 2], &[1, 2], 4.0).is_empty());
        assert_eq!(sorted_difference(&[], &[7], 2.0), vec![(7, 2.0)]);
    }
}
