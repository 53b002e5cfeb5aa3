//! The global planner node's logic without transport: when to (re)plan and what to plan from.
//!
//! A plan is requested as soon as a UAV state and a goal are known, and again when the radar
//! intelligence changes (a track id appears or disappears, or a track's observed position is
//! more than `replan_deviation_m` from where the current plan predicted it) or a new goal
//! arrives. Requests are coalesced: the newest supersedes a pending or running one, and no two
//! start closer than `replan_min_interval_s` (node clock) apart, so id churn cannot starve it.

use crate::kinematics::{AltitudeModel, Integration, UavState, step};
use crate::planner::{PlanError, PlanOutcome, ReferencePath, plan_risk_astar};
use crate::radar::{RadarTrack, TrackForecast};
use crate::sim::Scenario;

use super::Time;
use super::convert::{IdTrack, TrackGateParams};
use super::node_params::{ParamTable, ParamValue, reread};
use super::params::{CommonParams, ParamError, ParamSet, read_node_and_model};

/// Parameters of `global_planner_node`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerNodeParams {
    /// Common parameters.
    pub common: CommonParams,
    /// Replan when a track is this far from its plan-time prediction [m]; 0 = never.
    pub replan_deviation_m: f64,
    /// Minimum node-clock time between two plan starts [s].
    pub replan_min_interval_s: f64,
    /// Replan when the aircraft is this far behind the current reference's schedule (state
    /// stamp minus the planned ETA of its closest reference point) [s], at most once per this
    /// interval; 0 = never.
    pub replan_lag_s: f64,
    /// Replan when the MPC reports an update without a feasible rollout (`MpcStatus.mode`
    /// `MODE_FALLBACK`): the reference leads where a radar will see the aircraft. At most once
    /// per this interval [s]; 0 = never (the default, as `sim.replan_on_fallback_s`).
    pub replan_on_fallback_s: f64,
    /// Replan when the MPC reports that no rollout was certified for every position the
    /// uncertain radars may reach (`MpcStatus.uncertainty_uncovered`) and it flew one certified
    /// for their predicted positions only (not `MODE_FALLBACK`): the reference is no longer
    /// robust to where the radars may go, while the aircraft still has a way. At most once per this interval [s]; 0 = never (default 6 s, as
    /// `sim.replan_on_uncovered_s`).
    pub replan_on_uncovered_s: f64,
    /// Goal height above ground [m] (the goal pose's z is ignored).
    pub goal_agl_m: f64,
    /// A UAV state older than this is not planned from [s].
    pub state_timeout_s: f64,
    /// After (re)start, wait up to this long (wall time) for radar tracks before planning [s].
    pub startup_wait_s: f64,
    /// Track-stream policy (empty arrays, id churn).
    pub tracks: TrackGateParams,
    /// `goal_pose` is read transient-local (a latched goal survives a restart; volatile
    /// publishers are then incompatible) instead of volatile.
    pub goal_transient_local: bool,
}

impl PlannerNodeParams {
    /// Reads the node's keys and the model (consumes the set; unknown keys are errors).
    pub fn read(p: ParamSet) -> Result<(PlannerNodeParams, Scenario), ParamError> {
        Self::read_declared(p).map(|(a, b, _)| (a, b))
    }

    /// As [`PlannerNodeParams::read`], also returning the node's parameter table (every
    /// parameter declared, [`PLANNER_DYNAMIC`] settable at run time).
    pub fn read_declared(
        p: ParamSet,
    ) -> Result<(PlannerNodeParams, Scenario, ParamTable), ParamError> {
        let (out, model, table) =
            read_node_and_model(p, Self::read_node, |o| &o.common, PLANNER_DYNAMIC)?;
        let lim = model.limits;
        if out.goal_agl_m < lim.h_min_agl_m || out.goal_agl_m > lim.h_max_agl_m {
            return Err(ParamError::Value {
                key: "goal_agl_m".into(),
                value: out.goal_agl_m.to_string(),
                message: format!("must lie in [{}, {}] m", lim.h_min_agl_m, lim.h_max_agl_m),
            });
        }
        Ok((out, model, table))
    }

    /// These parameters with the run-time `changes` (of [`PLANNER_DYNAMIC`] keys, already
    /// checked by `table`) re-validated by the start-up rules.
    pub fn with_changes(
        &self,
        table: &ParamTable,
        changes: &[(String, ParamValue)],
    ) -> Result<PlannerNodeParams, String> {
        let n = reread(table, changes, Self::read_node)?;
        Ok(PlannerNodeParams {
            replan_deviation_m: n.replan_deviation_m,
            replan_min_interval_s: n.replan_min_interval_s,
            replan_lag_s: n.replan_lag_s,
            replan_on_fallback_s: n.replan_on_fallback_s,
            replan_on_uncovered_s: n.replan_on_uncovered_s,
            state_timeout_s: n.state_timeout_s,
            tracks: dynamic_gate(self.tracks, n.tracks),
            ..self.clone()
        })
    }

    /// The node-level keys (no model).
    fn read_node(p: &mut ParamSet) -> Result<PlannerNodeParams, ParamError> {
        let common = CommonParams::read(p)?;
        Ok(PlannerNodeParams {
            replan_deviation_m: p.in_range("replan_deviation_m", 1000.0, 0.0, 1e6)?,
            replan_min_interval_s: p.in_range("replan_min_interval_s", 1.0, 0.0, 3600.0)?,
            replan_lag_s: p.in_range("replan_lag_s", 30.0, 0.0, 1e6)?,
            replan_on_fallback_s: p.in_range("replan_on_fallback_s", 0.0, 0.0, 1e6)?,
            replan_on_uncovered_s: p.in_range("replan_on_uncovered_s", 6.0, 0.0, 1e6)?,
            goal_agl_m: p.positive_at_most("goal_agl_m", 80.0, 10_000.0)?,
            state_timeout_s: p.positive_at_most("state_timeout_s", 5.0, 3600.0)?,
            tracks: read_gate(p)?,
            startup_wait_s: p.in_range("startup_wait_s", 5.0, 0.0, 600.0)?,
            goal_transient_local: match p.string("goal_durability", "volatile")?.as_str() {
                "volatile" => false,
                "transient_local" => true,
                other => {
                    return Err(ParamError::Value {
                        key: "goal_durability".into(),
                        value: other.into(),
                        message: "must be volatile or transient_local".into(),
                    });
                }
            },
            common,
        })
    }
}

/// Whether two goals `(r, c)` are the same (closer than 1 m): a repeated goal message is not
/// a new goal.
pub fn same_goal(a: (f64, f64), b: (f64, f64), cell_size_m: f64) -> bool {
    (a.0 - b.0).hypot(a.1 - b.1) * cell_size_m < 1.0
}

/// The planner's parameters settable at run time (replan thresholds and timeouts).
pub const PLANNER_DYNAMIC: &[&str] = &[
    "replan_deviation_m",
    "replan_min_interval_s",
    "replan_lag_s",
    "replan_on_fallback_s",
    "replan_on_uncovered_s",
    "state_timeout_s",
    "id_churn_dwell_s",
    "track_future_tolerance_s",
    "track_drop_s",
];

/// The track-gate fields settable at run time (the timeouts) taken from `new`.
pub fn dynamic_gate(old: TrackGateParams, new: TrackGateParams) -> TrackGateParams {
    TrackGateParams {
        id_churn_dwell_s: new.id_churn_dwell_s,
        future_tolerance_s: new.future_tolerance_s,
        track_drop_s: new.track_drop_s,
        ..old
    }
}

/// Reads `accept_empty_track_array`, `id_churn_dwell_s`, `track_future_tolerance_s`,
/// `radar_max_speed_m_s` and `track_drop_s`.
pub fn read_gate(p: &mut ParamSet) -> Result<TrackGateParams, ParamError> {
    let d = TrackGateParams::default();
    Ok(TrackGateParams {
        accept_empty: p.bool("accept_empty_track_array", d.accept_empty)?,
        id_churn_dwell_s: p.in_range("id_churn_dwell_s", d.id_churn_dwell_s, 0.0, 86_400.0)?,
        future_tolerance_s: p.in_range(
            "track_future_tolerance_s",
            d.future_tolerance_s,
            0.0,
            86_400.0,
        )?,
        radar_max_speed_m_s: p.in_range(
            "radar_max_speed_m_s",
            d.radar_max_speed_m_s,
            0.0,
            150.0,
        )?,
        track_drop_s: p.in_range("track_drop_s", d.track_drop_s, 0.0, 86_400.0)?,
    })
}

/// Why a plan is requested.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplanReason {
    /// First plan (state and goal now known).
    Initial,
    /// A new goal.
    NewGoal,
    /// The set of radar ids changed.
    TracksChanged {
        /// Ids that appeared.
        appeared: Vec<String>,
        /// Ids that disappeared.
        disappeared: Vec<String>,
    },
    /// A track left its predicted position.
    TrackDeviated {
        /// Radar id.
        id: String,
        /// Distance from the prediction [m].
        deviation_m: f64,
    },
    /// The aircraft fell behind the reference's schedule (the reference was checked against
    /// the radars at its ETAs, not at the times it is now flown).
    BehindSchedule {
        /// State stamp minus the planned ETA of the closest reference point [s].
        lag_s: f64,
    },
    /// The MPC found no feasible rollout on the reference in force.
    MpcInfeasible,
    /// The MPC certified no rollout for every position the uncertain radars may reach.
    MpcUncovered,
}

impl std::fmt::Display for ReplanReason {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            ReplanReason::Initial => write!(f, "initial plan"),
            ReplanReason::NewGoal => write!(f, "new goal"),
            ReplanReason::TracksChanged {
                appeared,
                disappeared,
            } => {
                write!(f, "radar set changed (+{appeared:?} -{disappeared:?})")
            }
            ReplanReason::TrackDeviated { id, deviation_m } => {
                write!(f, "radar {id} is {deviation_m:.0} m from its prediction")
            }
            ReplanReason::BehindSchedule { lag_s } => {
                write!(f, "{lag_s:.0} s behind the reference's schedule")
            }
            ReplanReason::MpcInfeasible => write!(f, "the MPC found no feasible rollout"),
            ReplanReason::MpcUncovered => write!(
                f,
                "the MPC certified no rollout for every position the radars may reach"
            ),
        }
    }
}

/// Everything one planning run needs (owned: it runs on a worker thread).
#[derive(Debug, Clone)]
pub struct PlanJob {
    /// Sequence number (later jobs supersede earlier ones).
    pub seq: u64,
    /// Start state (the latest state propagated to `start_time_s`).
    pub start: UavState,
    /// Node-clock start time [s].
    pub start_time_s: f64,
    /// Goal `(r, c)`.
    pub goal: (f64, f64),
    /// Goal AGL [m].
    pub goal_agl_m: f64,
    /// Radar knowledge.
    pub tracks: Vec<IdTrack>,
    /// Why.
    pub reason: ReplanReason,
}

impl PlanJob {
    /// Runs Risk-A* for this job on `model`; `cancel` is polled during the search.
    pub fn run(
        &self,
        model: &Scenario,
        cancel: &(dyn Fn() -> bool + Sync),
    ) -> Result<PlanOutcome, PlanError> {
        let tracks: Vec<RadarTrack> = self.tracks.iter().map(|t| t.track.clone()).collect();
        let fc = TrackForecast::new(&model.terrain, &tracks);
        let req = model.plan_request(
            self.start,
            self.start_time_s,
            (self.goal, self.goal_agl_m),
            &fc,
            cancel,
        );
        plan_risk_astar(&req, &model.planner)
    }
}

/// The planner's state machine.
#[derive(Debug, Clone)]
pub struct PlannerCore {
    params: PlannerNodeParams,
    state: Option<(UavState, f64)>,
    goal: Option<(f64, f64)>,
    tracks: Vec<IdTrack>,
    planned_with: Option<Vec<IdTrack>>,
    pending: Option<ReplanReason>,
    last_start_s: Option<f64>,
    seq: u64,
    tracks_known: bool,
    blind_ok: bool,
    /// The reference in force (its ETAs are the schedule) and when the last lag replan was asked.
    /// It is the one the MPC node says it flies ([`PlannerCore::on_flown_reference`]) when that
    /// is one of `published`, else the latest published.
    schedule: Option<std::sync::Arc<ReferencePath>>,
    /// The references published, oldest first, with their header stamps (at most
    /// [`PUBLISHED_KEPT`]): the MPC node may keep flying an earlier one (a replan it did not
    /// adopt).
    published: std::collections::VecDeque<(Time, std::sync::Arc<ReferencePath>)>,
    last_lag_s: Option<f64>,
    /// The latest job whose outcome is known ([`PlannerCore::on_plan`]): no lag replan while a
    /// later one runs (its reference will replace the schedule).
    done_seq: u64,
    /// Node time of the last replan requested for an MPC fallback [s].
    last_fallback_s: Option<f64>,
    last_uncovered_s: Option<f64>,
}

/// Published references remembered for [`PlannerCore::on_flown_reference`].
pub const PUBLISHED_KEPT: usize = 8;

impl PlannerCore {
    /// A planner with no knowledge yet.
    pub fn new(params: PlannerNodeParams) -> Self {
        PlannerCore {
            params,
            state: None,
            goal: None,
            tracks: Vec::new(),
            planned_with: None,
            pending: None,
            last_start_s: None,
            seq: 0,
            tracks_known: false,
            blind_ok: false,
            schedule: None,
            published: std::collections::VecDeque::new(),
            last_lag_s: None,
            last_fallback_s: None,
            last_uncovered_s: None,
            done_seq: 0,
        }
    }

    /// Replaces the parameters (a validated run-time change, [`PlannerNodeParams::with_changes`]).
    pub fn set_params(&mut self, p: PlannerNodeParams) {
        self.params = p;
    }

    /// The radar tracks in force.
    pub fn tracks(&self) -> &[IdTrack] {
        &self.tracks
    }

    /// Parameters.
    pub fn params(&self) -> &PlannerNodeParams {
        &self.params
    }

    /// A new UAV state with its stamp [s]. The first state with a goal requests the first plan.
    /// Behind the reference's schedule by more than `replan_lag_s`, a replan is requested (at
    /// most once per `replan_lag_s`).
    pub fn on_state(&mut self, s: UavState, stamp_s: f64) {
        if self.state.is_none() && self.goal.is_some() && self.pending.is_none() {
            self.pending = Some(ReplanReason::Initial);
        }
        self.state = Some((s, stamp_s));
        let lag_limit = self.params.replan_lag_s;
        if let (true, None, Some(path)) = (lag_limit > 0.0, &self.pending, &self.schedule)
            && self.done_seq == self.seq
            && self
                .last_lag_s
                .is_none_or(|t| stamp_s - t >= lag_limit || stamp_s < t)
        {
            let lag_s = path.schedule_lag_s(s.r, s.c, stamp_s);
            if lag_s > lag_limit {
                self.last_lag_s = Some(stamp_s);
                self.pending = Some(ReplanReason::BehindSchedule { lag_s });
            }
        }
    }

    /// An MPC update's mode (`MpcStatus.mode`) and `uncertainty_uncovered` flag at its stamp
    /// [s]: an update without a feasible rollout (`MODE_FALLBACK`) requests a replan from the
    /// latest state at most once per `replan_on_fallback_s`; an update that certified no
    /// rollout for every position the uncertain radars may reach but flew one certified for
    /// their predicted positions (not a fallback: the warning while there are still options), at
    /// most once per `replan_on_uncovered_s`. Neither while a plan is pending or running (its
    /// reference may be the way out).
    pub fn on_mpc_status(&mut self, mode: u8, uncovered: bool, stamp_s: f64) {
        if self.pending.is_some() || self.schedule.is_none() || self.done_seq != self.seq {
            return;
        }
        let due = |last: Option<f64>, limit: f64| {
            limit > 0.0 && last.is_none_or(|t| stamp_s - t >= limit || stamp_s < t)
        };
        let p = &self.params;
        if mode == crate::ros::GuidanceCommand::MODE_FALLBACK
            && due(self.last_fallback_s, p.replan_on_fallback_s)
        {
            self.last_fallback_s = Some(stamp_s);
            self.pending = Some(ReplanReason::MpcInfeasible);
        } else if uncovered
            && mode != crate::ros::GuidanceCommand::MODE_FALLBACK
            && due(self.last_uncovered_s, p.replan_on_uncovered_s)
        {
            self.last_uncovered_s = Some(stamp_s);
            self.pending = Some(ReplanReason::MpcUncovered);
        }
    }

    /// The outcome of job `seq`: `Some((path, stamp))` = its reference was published with
    /// header stamp `stamp` and is now in force (its ETAs are the schedule the lag is read
    /// against, until the MPC node says it flies another), `None` = it failed or was superseded
    /// (the schedule stays). Lag replans wait until the latest job's outcome is known.
    pub fn on_plan(&mut self, seq: u64, path: Option<(std::sync::Arc<ReferencePath>, Time)>) {
        if let Some((p, stamp)) = path {
            self.schedule = Some(p.clone());
            self.published.retain(|(t, _)| *t != stamp);
            self.published.push_back((stamp, p));
            while self.published.len() > PUBLISHED_KEPT {
                self.published.pop_front();
            }
        }
        if seq <= self.seq {
            self.done_seq = self.done_seq.max(seq);
        }
    }

    /// The header stamp of the reference the MPC node flies (`MpcStatus.reference_stamp`): when
    /// it names a reference this node published (one of the last [`PUBLISHED_KEPT`]), that one
    /// becomes the schedule the lag is read against — the MPC node does not adopt every replan
    /// (`sim.replan_max_detour`), and the lag against a reference nobody flies means nothing.
    /// A zero or unknown stamp changes nothing. Returns whether the schedule changed.
    pub fn on_flown_reference(&mut self, stamp: Time) -> bool {
        if stamp == Time::default() {
            return false;
        }
        let Some((_, p)) = self.published.iter().find(|(t, _)| *t == stamp) else {
            return false;
        };
        if self
            .schedule
            .as_ref()
            .is_some_and(|s| std::sync::Arc::ptr_eq(s, p))
        {
            return false;
        }
        self.schedule = Some(p.clone());
        true
    }

    /// A new goal `(r, c)`.
    pub fn on_goal(&mut self, goal: (f64, f64)) {
        self.pending = Some(if self.goal.is_none() {
            ReplanReason::Initial
        } else {
            ReplanReason::NewGoal
        });
        self.goal = Some(goal);
    }

    /// Puts back a goal without asking for a plan (a cancelled action: the previous goal and
    /// its reference stay in force).
    pub fn restore_goal(&mut self, goal: Option<(f64, f64)>) {
        self.goal = goal;
        self.pending = None;
    }

    /// A plan job from an explicit `start` at `now_s` to `goal` with the current tracks,
    /// outside the replan logic (an action with `use_start`: returned, not published). Its
    /// sequence number is `seq` (callers keep it apart from [`PlannerCore::latest_seq`]).
    pub fn job_from(&self, seq: u64, start: UavState, now_s: f64, goal: (f64, f64)) -> PlanJob {
        PlanJob {
            seq,
            start,
            start_time_s: now_s,
            goal,
            goal_agl_m: self.params.goal_agl_m,
            tracks: self.tracks.clone(),
            reason: ReplanReason::NewGoal,
        }
    }

    /// Allows planning before any radar track has arrived (the node calls this once its
    /// start-up wait has passed: a plan without radar knowledge is flagged in the log).
    pub fn allow_without_tracks(&mut self) {
        self.blind_ok = true;
    }

    /// A new (validated) track array: replaces the radar knowledge.
    pub fn on_tracks(&mut self, tracks: Vec<IdTrack>) {
        self.tracks_known = true;
        if let Some(planned) = &self.planned_with {
            let appeared: Vec<String> = tracks
                .iter()
                .filter(|t| !planned.iter().any(|p| p.id == t.id))
                .map(|t| t.id.clone())
                .collect();
            let disappeared: Vec<String> = planned
                .iter()
                .filter(|p| !tracks.iter().any(|t| t.id == p.id))
                .map(|p| p.id.clone())
                .collect();
            if !appeared.is_empty() || !disappeared.is_empty() {
                self.pending = Some(ReplanReason::TracksChanged {
                    appeared,
                    disappeared,
                });
            } else if self.params.replan_deviation_m > 0.0 && self.pending.is_none() {
                for t in &tracks {
                    let p = planned.iter().find(|p| p.id == t.id).unwrap();
                    let pred = p.track.predict(t.track.t_obs_s);
                    let dev =
                        (pred.x_m - t.track.position.x_m).hypot(pred.y_m - t.track.position.y_m);
                    if dev > self.params.replan_deviation_m {
                        self.pending = Some(ReplanReason::TrackDeviated {
                            id: t.id.clone(),
                            deviation_m: dev,
                        });
                        break;
                    }
                }
            }
        }
        self.tracks = tracks;
    }

    /// Why a plan cannot start now (for the status), if there is a pending request.
    pub fn blocked(&self, now_s: f64) -> Option<String> {
        self.pending.as_ref()?;
        if !self.tracks_known && !self.blind_ok {
            return Some("no radar tracks yet (waiting up to startup_wait_s)".into());
        }
        match self.state {
            None => Some("no UAV state yet".into()),
            Some((_, t)) if now_s - t > self.params.state_timeout_s => Some(format!(
                "UAV state is {:.1} s old (state_timeout_s = {})",
                now_s - t,
                self.params.state_timeout_s
            )),
            _ => None,
        }
    }

    /// The job to start now, if one is pending and allowed (state fresh, goal known, minimum
    /// interval since the last start elapsed). Marks it started.
    pub fn poll(&mut self, now_s: f64, model: &Scenario) -> Option<PlanJob> {
        self.pending.as_ref()?;
        if !self.tracks_known && !self.blind_ok {
            return None;
        }
        let goal = self.goal?;
        let (s, t) = self.state?;
        if now_s - t > self.params.state_timeout_s {
            return None;
        }
        // The minimum interval rate-limits replans on radar intelligence; a new goal is an
        // operator's command and is planned at once (with a held simulation clock the interval
        // would otherwise never pass).
        let goal_driven = matches!(
            self.pending,
            Some(ReplanReason::Initial | ReplanReason::NewGoal)
        );
        if let Some(last) = self.last_start_s
            && now_s - last < self.params.replan_min_interval_s
            && now_s >= last
            && !goal_driven
        {
            return None;
        }
        // Where the aircraft is now: its last state flown straight on for the state's age.
        let age = (now_s - t).max(0.0);
        let start = if age > 1e-3 {
            step(
                &s,
                0.0,
                0.0,
                age,
                &model.terrain,
                &model.limits,
                AltitudeModel::Clip,
                Integration::Arc,
            )
            .0
        } else {
            s
        };
        let reason = self.pending.take().unwrap();
        self.seq += 1;
        self.last_start_s = Some(now_s);
        self.planned_with = Some(self.tracks.clone());
        Some(PlanJob {
            seq: self.seq,
            start,
            start_time_s: now_s,
            goal,
            goal_agl_m: self.params.goal_agl_m,
            tracks: self.tracks.clone(),
            reason,
        })
    }

    /// The latest sequence number handed out.
    pub fn latest_seq(&self) -> u64 {
        self.seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::MapPoint;

    #[test]
    fn a_new_goal_is_planned_at_once_even_within_the_replan_interval() {
        let (mut c, model) = core();
        c.on_state(model.start, 0.0);
        c.on_tracks(Vec::new());
        c.on_goal((model.goal.0, model.goal.1 - 10.0));
        assert!(c.poll(0.0, &model).is_some());
        // A second goal at the same (held) clock: planned at once, not after the interval.
        c.on_goal(model.goal);
        let job = c.poll(0.0, &model).expect("the new goal is planned");
        assert_eq!(job.goal, model.goal);
    }

    #[test]
    fn replans_once_per_interval_when_behind_the_schedule() {
        let (mut c, m) = core();
        c.on_tracks(Vec::new());
        c.on_goal(m.goal);
        c.on_state(m.start, 0.0);
        assert!(c.poll(0.0, &m).is_some());
        // A straight reference east from the start, flown at the UAV's speed from t = 0.
        let s = m.terrain.cell_size_m();
        let v = m.limits.speed_mps;
        let (r0, c0, h0) = (m.start.r, m.start.c, m.start.h_asl_m);
        let pts = [(r0, c0, h0), (r0, c0 + 100.0, h0)];
        let path = ReferencePath::from_polyline(&pts, s, 100.0, 0.0, v, |_, _, _, _| 0.0);
        c.on_plan(1, Some((std::sync::Arc::new(path), Time::default())));
        let at = |d_m: f64| UavState {
            c: c0 + d_m / s,
            ..m.start
        };
        // 1000 m along at 10 s: 4 s behind (1000 m / v = 6 s): no replan.
        c.on_state(at(1000.0), 10.0);
        assert!(c.poll(10.0, &m).is_none());
        // Still at 1000 m at 40 s: 34 s behind.
        c.on_state(at(1000.0), 40.0);
        let j = c.poll(40.0, &m).expect("a replan behind the schedule");
        match j.reason {
            ReplanReason::BehindSchedule { lag_s } => {
                assert!((lag_s - (40.0 - 1000.0 / v)).abs() < 0.5, "{lag_s}")
            }
            other => panic!("{other:?}"),
        }
        c.on_plan(j.seq, None);
        // Not again within replan_lag_s (30 s) of that request, then again.
        c.on_state(at(1000.0), 60.0);
        assert!(c.poll(60.0, &m).is_none());
        c.on_state(at(1000.0), 70.5);
        let j = c.poll(70.5, &m).expect("again after the interval");
        // While that job runs, no further lag request; after its outcome, again.
        c.on_state(at(1000.0), 101.0);
        assert!(c.poll(101.0, &m).is_none());
        c.on_plan(j.seq, None);
        c.on_state(at(1000.0), 102.0);
        assert!(c.poll(102.0, &m).is_some());
    }

    #[test]
    fn the_lag_is_read_against_the_reference_the_mpc_flies() {
        use crate::ros::convert::to_time;
        let (mut c, m) = core();
        c.on_tracks(Vec::new());
        c.on_goal(m.goal);
        c.on_state(m.start, 0.0);
        let j = c.poll(0.0, &m).expect("the first plan");
        let s = m.terrain.cell_size_m();
        let v = m.limits.speed_mps;
        let (r0, c0, h0) = (m.start.r, m.start.c, m.start.h_asl_m);
        let east = |t0: f64| {
            let pts = [(r0, c0, h0), (r0, c0 + 200.0, h0)];
            std::sync::Arc::new(ReferencePath::from_polyline(
                &pts,
                s,
                100.0,
                t0,
                v,
                |_, _, _, _| 0.0,
            ))
        };
        // Reference A from t = 0 (stamp 1 s); B, a replan, leaves the start at t = -60 s: on B
        // the aircraft is a minute behind, on A on time.
        c.on_plan(j.seq, Some((east(0.0), to_time(1.0))));
        let at = |d_m: f64| UavState {
            c: c0 + d_m / s,
            ..m.start
        };
        c.on_state(at(0.0), 2.0);
        c.on_mpc_status(crate::ros::GuidanceCommand::MODE_NORMAL, true, 2.0);
        let j = c.poll(2.0, &m).expect("a replan (uncovered)");
        c.on_plan(j.seq, Some((east(-60.0), to_time(2.0))));
        // The MPC node kept A: the lag is read on A (on time), no replan.
        assert!(c.on_flown_reference(to_time(1.0)));
        assert!(!c.on_flown_reference(to_time(1.0)), "already the schedule");
        assert!(
            !c.on_flown_reference(to_time(7.0)),
            "an unknown stamp changes nothing"
        );
        assert!(!c.on_flown_reference(Time::default()));
        let d = 10.0 * v;
        c.on_state(at(d), 10.0);
        assert!(c.poll(10.0, &m).is_none(), "on time on the reference flown");
        // It adopts B: 60 s behind on B, a replan.
        assert!(c.on_flown_reference(to_time(2.0)));
        c.on_state(at(d), 10.5);
        match c.poll(10.5, &m).map(|j| j.reason) {
            Some(ReplanReason::BehindSchedule { lag_s }) => {
                assert!((lag_s - 60.5).abs() < 1.0, "{lag_s}")
            }
            other => panic!("{other:?}"),
        }
        // Only the last PUBLISHED_KEPT references are remembered.
        for k in 0..PUBLISHED_KEPT {
            c.on_plan(c.latest_seq(), Some((east(0.0), to_time(100.0 + k as f64))));
        }
        assert!(!c.on_flown_reference(to_time(1.0)), "A was forgotten");
        assert!(c.on_flown_reference(to_time(100.0)));
    }

    #[test]
    fn replans_once_per_interval_when_the_mpc_finds_no_feasible_rollout() {
        use crate::ros::GuidanceCommand as G;
        let (mut c, m) = core();
        assert_eq!(c.params().replan_on_fallback_s, 0.0, "off by default");
        c.params.replan_on_fallback_s = 3.0;
        c.on_tracks(Vec::new());
        c.on_goal(m.goal);
        c.on_state(m.start, 0.0);
        // Before any reference is in force, a fallback asks for nothing more.
        let j = c.poll(0.0, &m).expect("the first plan");
        c.on_mpc_status(G::MODE_FALLBACK, false, 0.5);
        assert!(c.poll(1.0, &m).is_none(), "the first plan is still running");
        let pts = put_reference(&mut c, &m, j.seq);
        // Normal updates: nothing; a fallback: a replan from the latest state.
        c.on_state(m.start, 3.0);
        c.on_mpc_status(G::MODE_NORMAL, false, 3.0);
        c.on_mpc_status(G::MODE_STALL, false, 3.0);
        assert!(c.poll(3.0, &m).is_none());
        c.on_mpc_status(G::MODE_FALLBACK, false, 6.0);
        c.on_state(m.start, 6.0);
        let j = c.poll(6.0, &m).expect("a replan on the fallback");
        assert_eq!(j.reason, ReplanReason::MpcInfeasible);
        assert!(j.reason.to_string().contains("no feasible rollout"));
        // While it runs, and within 3 s of the request, no other; then again.
        c.on_mpc_status(G::MODE_FALLBACK, false, 7.0);
        assert!(c.poll(7.5, &m).is_none());
        c.on_plan(j.seq, None);
        c.on_mpc_status(G::MODE_FALLBACK, false, 8.0);
        assert!(c.poll(8.5, &m).is_none(), "within replan_on_fallback_s");
        c.on_mpc_status(G::MODE_FALLBACK, false, 9.0);
        c.on_state(m.start, 9.0);
        assert!(c.poll(9.0, &m).is_some());
        // 0 = never.
        let (mut c, m) = core();
        c.params.replan_on_fallback_s = 0.0;
        c.on_tracks(Vec::new());
        c.on_goal(m.goal);
        c.on_state(m.start, 0.0);
        let j = c.poll(0.0, &m).unwrap();
        c.on_plan(
            j.seq,
            Some((
                std::sync::Arc::new(ReferencePath::from_polyline(
                    &pts,
                    30.0,
                    100.0,
                    0.0,
                    25.0,
                    |_, _, _, _| 0.0,
                )),
                Time::default(),
            )),
        );
        c.on_mpc_status(G::MODE_FALLBACK, false, 6.0);
        c.on_state(m.start, 6.0);
        assert!(c.poll(6.0, &m).is_none());
    }

    #[test]
    fn replans_once_per_interval_when_the_mpc_covers_no_radar_position() {
        use crate::ros::GuidanceCommand as G;
        let (mut c, m) = core();
        assert_eq!(c.params().replan_on_uncovered_s, 6.0, "on by default");
        c.on_tracks(Vec::new());
        c.on_goal(m.goal);
        c.on_state(m.start, 0.0);
        let j = c.poll(0.0, &m).expect("the first plan");
        // While the first plan runs, an uncovered update asks for nothing.
        c.on_mpc_status(G::MODE_NORMAL, true, 0.5);
        assert!(c.poll(1.0, &m).is_none());
        put_reference(&mut c, &m, j.seq);
        // Covered updates: nothing, whatever their mode.
        c.on_state(m.start, 3.0);
        c.on_mpc_status(G::MODE_NORMAL, false, 3.0);
        assert!(c.poll(3.0, &m).is_none());
        // Uncovered (a normal command on the predicted positions): a replan.
        c.on_mpc_status(G::MODE_NORMAL, true, 4.0);
        c.on_state(m.start, 4.0);
        let j = c.poll(4.0, &m).expect("a replan on the uncovered update");
        assert_eq!(j.reason, ReplanReason::MpcUncovered);
        assert!(j.reason.to_string().contains("every position"));
        c.on_plan(j.seq, None);
        // Within 6 s of it no uncovered update asks again; after, one does. A fallback (always
        // uncovered) does not: the fallback replan is off by default.
        c.on_mpc_status(G::MODE_STALL, true, 9.5);
        assert!(c.poll(9.5, &m).is_none(), "within replan_on_uncovered_s");
        c.on_mpc_status(G::MODE_FALLBACK, true, 10.0);
        c.on_state(m.start, 10.0);
        assert!(
            c.poll(10.0, &m).is_none(),
            "a fallback is not the uncovered warning"
        );
        c.on_mpc_status(G::MODE_STALL, true, 10.5);
        c.on_state(m.start, 10.5);
        let j = c.poll(10.5, &m).expect("again after the interval");
        assert_eq!(j.reason, ReplanReason::MpcUncovered);
        c.on_plan(j.seq, None);
        // With both intervals set, a fallback is named as such; 0 turns the uncovered one off.
        c.params.replan_on_fallback_s = 3.0;
        c.on_mpc_status(G::MODE_FALLBACK, true, 12.0);
        c.on_state(m.start, 12.0);
        let j = c.poll(12.0, &m).expect("a fallback replan");
        assert_eq!(j.reason, ReplanReason::MpcInfeasible);
        c.on_plan(j.seq, None);
        c.params.replan_on_uncovered_s = 0.0;
        c.on_mpc_status(G::MODE_NORMAL, true, 30.0);
        c.on_state(m.start, 30.0);
        assert!(c.poll(30.0, &m).is_none(), "0 = never");
    }

    #[test]
    fn the_replan_intervals_change_at_run_time() {
        let p = ParamSet::from_texts("global_planner_node", "/", &[], &[]).unwrap();
        let (params, _, table) = PlannerNodeParams::read_declared(p).unwrap();
        let changes = [
            ("replan_on_fallback_s".to_string(), ParamValue::Double(4.0)),
            ("replan_on_uncovered_s".to_string(), ParamValue::Double(0.0)),
        ];
        let n = params.with_changes(&table, &changes).unwrap();
        assert_eq!(
            (n.replan_on_fallback_s, n.replan_on_uncovered_s),
            (4.0, 0.0)
        );
    }

    /// Job `seq`'s outcome: a 100-cell reference eastwards from the start (its points).
    fn put_reference(c: &mut PlannerCore, m: &Scenario, seq: u64) -> [(f64, f64, f64); 2] {
        let (r0, c0, h0) = (m.start.r, m.start.c, m.start.h_asl_m);
        let pts = [(r0, c0, h0), (r0, c0 + 100.0, h0)];
        let path = ReferencePath::from_polyline(&pts, 30.0, 100.0, 0.0, 25.0, |_, _, _, _| 0.0);
        c.on_plan(seq, Some((std::sync::Arc::new(path), Time::default())));
        pts
    }

    fn core() -> (PlannerCore, Scenario) {
        let p = ParamSet::from_texts("global_planner_node", "/", &[], &[]).unwrap();
        let (params, model) = PlannerNodeParams::read(p).unwrap();
        (PlannerCore::new(params), model)
    }

    fn track(id: &str, x: f64, t: f64) -> IdTrack {
        IdTrack {
            id: id.into(),
            track: RadarTrack {
                t_obs_s: t,
                position: MapPoint {
                    x_m: x,
                    y_m: 30_000.0,
                },
                velocity_mps: (8.0, 0.0),
                antenna_agl_m: 15.0,
                route: None,
                r_max_m: None,
                sigma_ref_m2: None,
                uncertainty: Default::default(),
            },
        }
    }

    #[test]
    fn plans_once_state_and_goal_are_known_and_on_intelligence_changes() {
        let (mut c, m) = core();
        assert!(c.poll(0.0, &m).is_none());
        c.on_tracks(vec![track("a", 10_000.0, 0.0)]);
        c.on_goal((600.0, 1500.0));
        assert_eq!(c.blocked(0.0).as_deref(), Some("no UAV state yet"));
        c.on_state(m.start, 0.0);
        let j = c.poll(0.5, &m).unwrap();
        assert_eq!(j.reason, ReplanReason::Initial);
        assert_eq!(j.tracks.len(), 1);
        // Propagated by the state's age: 0.5 s at 166.7 m/s.
        let moved =
            ((j.start.r - m.start.r).powi(2) + (j.start.c - m.start.c).powi(2)).sqrt() * 30.0;
        assert!((moved - 0.5 * m.limits.speed_mps).abs() < 1.0, "{moved}");
        assert!(c.poll(0.6, &m).is_none());
        // Same ids, on their predicted positions: no replan.
        c.on_state(m.start, 10.0);
        c.on_tracks(vec![track("a", 10_080.0, 10.0)]);
        assert!(c.poll(10.0, &m).is_none());
        // A new radar appears.
        c.on_tracks(vec![track("a", 10_160.0, 20.0), track("b", 5_000.0, 20.0)]);
        c.on_state(m.start, 20.0);
        let j = c.poll(20.0, &m).unwrap();
        assert_eq!(
            j.reason,
            ReplanReason::TracksChanged {
                appeared: vec!["b".into()],
                disappeared: vec![]
            }
        );
        // Deviation beyond 1000 m.
        c.on_tracks(vec![track("a", 12_000.0, 30.0), track("b", 5_000.0, 30.0)]);
        c.on_state(m.start, 30.0);
        match c.poll(30.0, &m).unwrap().reason {
            ReplanReason::TrackDeviated { id, deviation_m } => {
                assert_eq!(id, "a");
                assert!((deviation_m - (12_000.0 - 10_240.0)).abs() < 1e-6);
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn churn_is_rate_limited_and_stale_state_blocks() {
        let (mut c, m) = core();
        c.on_goal((600.0, 1500.0));
        c.on_state(m.start, 0.0);
        assert!(c.blocked(0.0).unwrap().contains("no radar tracks"));
        assert!(c.poll(0.0, &m).is_none());
        c.allow_without_tracks();
        assert!(c.poll(0.0, &m).is_some());
        for k in 1..10 {
            let t = k as f64 * 0.1;
            c.on_tracks(vec![track(&format!("x{k}"), 1000.0, t)]);
            c.on_state(m.start, t);
            assert!(c.poll(t, &m).is_none(), "started again at {t}");
        }
        c.on_state(m.start, 2.0);
        let j = c.poll(2.0, &m).unwrap();
        assert_eq!(j.tracks[0].id, "x9");
        c.on_goal((500.0, 1400.0));
        assert!(c.poll(10.0, &m).is_none());
        assert!(c.blocked(10.0).unwrap().contains("old"));
    }
}
