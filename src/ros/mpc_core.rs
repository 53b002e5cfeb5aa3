//! The MPC node's logic without transport: input bookkeeping, staleness, the safe behaviour,
//! and one control update.
//!
//! Every control period the node calls [`MpcCore::step`]. With a fresh state and a reference
//! path it runs the MPC from the state propagated to *now* with the last command (the state's
//! age is accounted for) and radar positions predicted from each track's stamp at constant
//! velocity (the tracks' age is accounted for). Without them it commands the **safe
//! behaviour**: a level turn at `loiter_turn_fraction · ω_max` (a holding pattern over the
//! current position), `feasible = false`, mode `FALLBACK`, and the status says why.

use crate::geo::grid_heading_to_enu_yaw;
use crate::kinematics::{AltitudeModel, Integration, UavState, step};
use crate::mpc::{Control, Mpc, MpcMode, SafeKind, safe_manoeuvre};
use crate::planner::ReferencePath as RefPath;
use crate::radar::{RadarTrack, TrackForecast};
use crate::sim::Scenario;

use super::convert::{IdTrack, TrackGateParams, header, to_time, track_status};
use super::node_params::{ParamTable, ParamValue, reread};
use super::params::{CommonParams, ParamError, ParamSet, read_node_and_model};
use super::{GuidanceCommand, MpcStatus, Time, Twist, TwistStamped, Vector3};

/// Parameters of `mpc_node`.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcNodeParams {
    /// Common parameters.
    pub common: CommonParams,
    /// Control period [s] (also the MPC step `Δt`).
    pub control_period_s: f64,
    /// A state older than this triggers the safe behaviour [s].
    pub state_timeout_s: f64,
    /// Tracks older than this are still used but reported as stale [s].
    pub track_timeout_s: f64,
    /// Also publish `geometry_msgs/TwistStamped`.
    pub publish_twist: bool,
    /// Topic of the twist.
    pub twist_topic: String,
    /// Heading rate of the safe holding turn, as a fraction of `ω_max`.
    pub loiter_turn_fraction: f64,
    /// Distance to the path's last point at which the goal counts as reached [m].
    pub goal_radius_m: f64,
    /// Track-stream policy (empty arrays, id churn).
    pub tracks: TrackGateParams,
    /// After (re)start, wait up to this long (wall time) for state, reference path and tracks
    /// before the first update, so that a restarted node resumes instead of holding [s].
    pub startup_wait_s: f64,
}

impl MpcNodeParams {
    /// Reads the node's keys and the model (consumes the set; unknown keys are errors).
    pub fn read(p: ParamSet) -> Result<(MpcNodeParams, Scenario), ParamError> {
        Self::read_declared(p).map(|(a, b, _)| (a, b))
    }

    /// As [`MpcNodeParams::read`], also returning the node's parameter table (every parameter
    /// declared, [`MPC_DYNAMIC`] settable at run time).
    pub fn read_declared(p: ParamSet) -> Result<(MpcNodeParams, Scenario, ParamTable), ParamError> {
        let (out, mut model, mut table) =
            read_node_and_model(p, Self::read_node, |o| &o.common, MPC_DYNAMIC)?;
        model.mpc.dt_s = out.control_period_s;
        let goal_radius_m = if out.goal_radius_m < 0.0 {
            model.goal_radius_m
        } else {
            out.goal_radius_m
        };
        table.override_value(
            "mpc.dt_s",
            ParamValue::Double(out.control_period_s),
            "this node: = control_period_s",
        );
        Ok((
            MpcNodeParams {
                goal_radius_m,
                ..out
            },
            model,
            table,
        ))
    }

    /// These parameters with the run-time node-level `changes` (of [`MPC_DYNAMIC`] keys,
    /// already checked by `table`) re-validated by the start-up rules.
    pub fn with_changes(
        &self,
        table: &ParamTable,
        changes: &[(String, ParamValue)],
    ) -> Result<MpcNodeParams, String> {
        let n = reread(table, changes, Self::read_node)?;
        Ok(MpcNodeParams {
            state_timeout_s: n.state_timeout_s,
            track_timeout_s: n.track_timeout_s,
            tracks: super::planner_core::dynamic_gate(self.tracks, n.tracks),
            ..self.clone()
        })
    }

    /// The node-level keys (no model; `goal_radius_m` as given, −1 = the scenario's).
    fn read_node(p: &mut ParamSet) -> Result<MpcNodeParams, ParamError> {
        // −1 (the default): the scenario's goal radius; else a radius in [0, 100 km].
        fn goal_radius(p: &mut ParamSet) -> Result<f64, ParamError> {
            let r = p.in_range("goal_radius_m", -1.0, -1.0, 100_000.0)?;
            if r < 0.0 && r != -1.0 {
                return p.in_range("goal_radius_m", r, 0.0, 100_000.0);
            }
            Ok(r)
        }
        let common = CommonParams::read(p)?;
        let control_period_s = p.positive_at_most("control_period_s", 3.0, 60.0)?;
        let out = MpcNodeParams {
            control_period_s,
            state_timeout_s: p.positive_at_most("state_timeout_s", 1.0, 3600.0)?,
            track_timeout_s: p.positive_at_most("track_timeout_s", 30.0, 86_400.0)?,
            publish_twist: p.bool("publish_twist", false)?,
            twist_topic: p.string("twist_topic", "cmd_vel")?,
            loiter_turn_fraction: p.positive_at_most("loiter_turn_fraction", 0.5, 1.0)?,
            goal_radius_m: goal_radius(p)?,
            tracks: super::planner_core::read_gate(p)?,
            startup_wait_s: p.in_range("startup_wait_s", 5.0, 0.0, 600.0)?,
            common,
        };
        if !(0.0..=1.0).contains(&out.loiter_turn_fraction) {
            return Err(ParamError::Value {
                key: "loiter_turn_fraction".into(),
                value: out.loiter_turn_fraction.to_string(),
                message: "must lie in [0, 1]".into(),
            });
        }
        Ok(out)
    }
}

/// The MPC node's parameters settable at run time: its timeouts and the cost weights.
pub const MPC_DYNAMIC: &[&str] = &[
    "state_timeout_s",
    "track_timeout_s",
    "id_churn_dwell_s",
    "track_future_tolerance_s",
    "track_drop_s",
    "mpc.weights.*",
];

/// A command is valid for this many control periods after its stamp (`valid_until`): the
/// next one is due after one, and one lost command is bridged.
pub const COMMAND_VALID_PERIODS: f64 = 1.5;

/// What one control period publishes.
#[derive(Debug, Clone)]
pub struct StepOutput {
    /// The command.
    pub command: GuidanceCommand,
    /// The status.
    pub status: MpcStatus,
    /// Predicted trajectory `(r, c, h_asl)` from the (propagated) current state; empty when
    /// the safe behaviour is commanded without a state.
    pub predicted: Vec<(f64, f64, f64)>,
    /// The command as a twist (linear.x ground speed, linear.z climb rate, angular.z yaw rate).
    pub twist: TwistStamped,
}

/// The MPC node's state. Cloning is cheap (the model is shared): replay tries alternatives
/// on clones.
#[derive(Clone)]
pub struct MpcCore {
    params: MpcNodeParams,
    model: std::sync::Arc<Scenario>,
    mpc: Mpc,
    state: Option<(UavState, f64)>,
    tracks: Option<Vec<IdTrack>>,
    /// The reference path and its message's header stamp [s].
    reference: Option<(RefPath, f64)>,
    prev: Control,
    rejections: Vec<String>,
    /// Node time of the last odometry-band warning logged [s].
    last_odom_warning_s: f64,
    /// The (propagated) state the last update solved from; `None` after a safe behaviour.
    solved: Option<UavState>,
    /// A reference (and stamp) that arrived while another was in force: the next update tries
    /// it and adopts it by [`crate::mpc::adopt_replan`].
    candidate: Option<(RefPath, f64)>,
    /// The last candidate not adopted (a re-delivery of it changes nothing).
    discarded: Option<(RefPath, f64)>,
}

fn mode_code(m: MpcMode) -> u8 {
    match m {
        MpcMode::Normal => GuidanceCommand::MODE_NORMAL,
        MpcMode::Stall => GuidanceCommand::MODE_STALL,
        MpcMode::Fallback => GuidanceCommand::MODE_FALLBACK,
    }
}

impl MpcCore {
    /// A core for `model` with `params`.
    pub fn new(params: MpcNodeParams, model: Scenario) -> Self {
        MpcCore {
            mpc: Mpc::new(model.mpc),
            params,
            model: std::sync::Arc::new(model),
            state: None,
            tracks: None,
            reference: None,
            prev: Control::default(),
            rejections: Vec::new(),
            last_odom_warning_s: f64::NEG_INFINITY,
            solved: None,
            candidate: None,
            discarded: None,
        }
    }

    /// Applies run-time parameter `changes` (checked by `table`): node keys re-validated by
    /// the start-up rules, `mpc.weights.*` by the scenario's (`validate_mpc`). Nothing
    /// changes unless all pass. The next update uses them.
    pub fn apply_changes(
        &mut self,
        table: &ParamTable,
        changes: &[(String, ParamValue)],
    ) -> Result<(), String> {
        let (weights, node): (Vec<_>, Vec<_>) = changes
            .iter()
            .cloned()
            .partition(|(n, _)| n.starts_with("mpc.weights."));
        let params = self.params.with_changes(table, &node)?;
        let mut w = serde_norway::to_value(self.model.mpc.weights).map_err(|e| e.to_string())?;
        for (n, v) in &weights {
            let key = n.trim_start_matches("mpc.weights.");
            let ParamValue::Double(x) = v else {
                return Err(format!("parameter '{n}' must be a number"));
            };
            w[key] = serde_norway::Value::from(*x);
        }
        let w: crate::mpc::CostWeights =
            serde_norway::from_value(w).map_err(|e| format!("mpc.weights: {e}"))?;
        let mut mp = self.model.mpc;
        mp.weights = w;
        crate::sim::validate_mpc(&mp).map_err(|e| e.to_string())?;
        self.params = params;
        std::sync::Arc::make_mut(&mut self.model).mpc.weights = w;
        self.mpc.set_weights(w);
        Ok(())
    }

    /// Parameters.
    pub fn params(&self) -> &MpcNodeParams {
        &self.params
    }

    /// The model.
    pub fn model(&self) -> &Scenario {
        &self.model
    }

    /// A new state with its stamp [s].
    pub fn on_state(&mut self, s: UavState, stamp_s: f64) {
        self.state = Some((s, stamp_s));
    }

    /// A new (validated) track array.
    pub fn on_tracks(&mut self, tracks: Vec<IdTrack>) {
        self.tracks = Some(tracks);
    }

    /// A reference path with its message's header stamp [s]: tracking restarts on a new one.
    /// The one in force delivered again (a latched sample after a DDS rediscovery, a planner
    /// republishing its plan) changes nothing, so a re-delivery cannot move the tracker.
    /// A new path arriving while another is in force (a planner's replan) is a candidate: the
    /// next update solves on both and adopts it when it is at most `sim.replan_max_detour`
    /// times as long as what is left of the current one, or when the solve on it restores a
    /// cover the current one has lost ([`crate::mpc::adopt_replan`], as `simulate` does);
    /// otherwise the current one stays and the status says so. A path to another goal (its
    /// end farther than `goal_radius_m`, at least one cell, from the current one's) is adopted
    /// at once. Returns whether the path was new.
    pub fn on_reference(&mut self, p: RefPath, stamp_s: f64) -> bool {
        let same =
            |r: &Option<(RefPath, f64)>| r.as_ref().is_some_and(|(q, t)| *t == stamp_s && *q == p);
        if same(&self.reference) || same(&self.candidate) || same(&self.discarded) {
            return false;
        }
        // A path to another goal (a new goal pose) is the mission changing: adopted at once.
        let same_goal = self.reference.as_ref().is_some_and(|(q, _)| {
            let (a, b) = (q.points.last().unwrap(), p.points.last().unwrap());
            let cell = self.model.terrain.cell_size_m();
            ((a.r - b.r).powi(2) + (a.c - b.c).powi(2)).sqrt() * cell
                <= self.params.goal_radius_m.max(cell)
        });
        if same_goal {
            self.candidate = Some((p, stamp_s));
        } else {
            self.candidate = None;
            self.reference = Some((p, stamp_s));
            self.mpc.reset_tracking();
        }
        true
    }

    /// Stamp of the state the next update flies from.
    pub fn state_stamp(&self) -> Option<Time> {
        self.state.map(|(_, t)| to_time(t))
    }

    /// Header stamp of the reference the next update follows.
    pub fn reference_stamp(&self) -> Option<Time> {
        self.reference.as_ref().map(|(_, t)| to_time(*t))
    }

    /// The tracks the next update assumes, as its status lists them at `now_s`.
    pub fn track_status(&self, now_s: f64) -> Vec<crate::ros::TrackStatus> {
        track_status(self.tracks.as_deref().unwrap_or(&[]), now_s)
    }

    /// Ages at `now_s` of the state (by its stamp) and of the oldest track (by observation).
    pub fn input_ages(&self, now_s: f64) -> super::diagnostics::InputAges {
        super::diagnostics::InputAges {
            state_s: self.state.as_ref().map(|(_, t)| now_s - t),
            tracks_s: self
                .tracks
                .as_ref()
                .and_then(|v| v.iter().map(|t| now_s - t.track.t_obs_s).reduce(f64::max)),
        }
    }

    /// Whether state, reference path and tracks have all been received.
    pub fn ready(&self) -> bool {
        self.state.is_some() && self.reference.is_some() && self.tracks.is_some()
    }

    /// The inputs not received yet, by topic: `odom` (state), `reference_path`,
    /// `radar_tracks`; empty once [`MpcCore::ready`].
    pub fn missing_inputs(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.state.is_none() {
            v.push("odom");
        }
        if self.reference.is_none() {
            v.push("reference_path");
        }
        if self.tracks.is_none() {
            v.push("radar_tracks");
        }
        v
    }

    /// Whether a reference path is held.
    pub fn has_reference(&self) -> bool {
        self.reference.is_some()
    }

    /// Records a rejected input; reported in the next status.
    pub fn note_rejection(&mut self, what: String) {
        if self.rejections.len() < 8 {
            self.rejections.push(what);
        }
    }

    /// The safe behaviour, checked against the terrain: from a known (or propagated) state
    /// [`safe_manoeuvre`] (a clear holding circle, a circle climbing until it clears, or a
    /// climb-out); without any state a climbing holding turn (the terrain cannot be checked).
    /// The reason says which.
    fn safe(
        &mut self,
        now_s: f64,
        state: Option<UavState>,
        reason: String,
        mode: u8,
    ) -> StepOutput {
        let lim = self.model.limits;
        let p = self.model.mpc;
        let frac = self.params.loiter_turn_fraction;
        let (u, what) = match state {
            Some(s) => {
                let m = safe_manoeuvre(&self.model.terrain, &lim, &s, frac, p.dt_s);
                let what = match m.kind {
                    SafeKind::Hold { radius_m, .. } if m.control.climb_rate_m_s < 0.0 => {
                        format!(
                            "holding circle (radius {radius_m:.0} m) clear of the terrain, descending at {:.1} m/s towards the band (AGL bound {:.0} m)",
                            -m.control.climb_rate_m_s, m.min_agl_bound_m
                        )
                    }
                    SafeKind::Hold { radius_m, .. } => format!(
                        "holding circle (radius {radius_m:.0} m) clear of the terrain (AGL bound {:.0} m)",
                        m.min_agl_bound_m
                    ),
                    SafeKind::ClimbHold {
                        radius_m,
                        target_h_asl_m,
                        ..
                    } => format!(
                        "no level holding circle clears the terrain: circling (radius {radius_m:.0} m) while climbing at {:.1} m/s up to {target_h_asl_m:.0} m ASL, where it clears (AGL bound {:.0} m)",
                        m.control.climb_rate_m_s, m.min_agl_bound_m
                    ),
                    SafeKind::ClimbOut { heading_rad } => format!(
                        "no holding circle clears the terrain: climbing out at {:.1} m/s towards ENU yaw {:.0} deg (AGL bound {:.0} m {})",
                        m.control.climb_rate_m_s,
                        grid_heading_to_enu_yaw(heading_rad).to_degrees(),
                        m.min_agl_bound_m,
                        if m.on_map {
                            format!("over {:.0} s", crate::mpc::CLIMB_OUT_HORIZON_S)
                        } else {
                            "until it leaves the map: no heading stays on it".to_string()
                        }
                    ),
                };
                (m.control, what)
            }
            None => (
                Control {
                    heading_rate_rad_s: frac * lim.omega_max_rad_s,
                    climb_rate_m_s: lim.vz_max_mps,
                },
                "terrain cannot be checked without a state: climbing holding turn".to_string(),
            ),
        };
        self.prev = u;
        let mut predicted = Vec::new();
        if let Some(mut s) = state {
            for _ in 0..p.n1 + p.n2 {
                s = step(
                    &s,
                    u.heading_rate_rad_s,
                    u.climb_rate_m_s,
                    p.dt_s,
                    &self.model.terrain,
                    &lim,
                    AltitudeModel::Strict,
                    Integration::Arc,
                )
                .0;
                predicted.push((s.r, s.c, s.h_asl_m));
            }
        }
        let command = self.command(now_s, u, false, f64::NAN, mode);
        let status = MpcStatus {
            header: header(now_s, &self.params.common.frame_id),
            candidates: 0,
            feasible_count: 0,
            best_cost: f64::NAN,
            min_margin: f64::NAN,
            mode,
            solve_time_s: 0.0,
            reason: format!("{reason}: {what}"),
            tracks: self.track_status(now_s),
            state_stamp: self.state_stamp().unwrap_or_default(),
            reference_stamp: self.reference_stamp().unwrap_or_default(),
            uncertainty_uncovered: false,
        };
        self.output(now_s, command, status, predicted)
    }

    /// Checks a (propagated) state against the terrain and the AGL band: a note for the
    /// status, and a warning logged at most once per second.
    fn check_band(&mut self, now_s: f64, s: &UavState) -> Option<String> {
        let lim = &self.model.limits;
        if !self.model.terrain.contains(s.r, s.c) {
            return None;
        }
        let agl = s.h_asl_m - self.model.terrain.elevation(s.r, s.c);
        let note = if agl < 0.0 {
            format!("odometry is {:.1} m below the terrain", -agl)
        } else if agl < lim.h_min_agl_m || agl > lim.h_max_agl_m {
            format!(
                "odometry AGL {agl:.1} m is outside [{}, {}] m",
                lim.h_min_agl_m, lim.h_max_agl_m
            )
        } else {
            return None;
        };
        if now_s - self.last_odom_warning_s >= 1.0 {
            log::warn!("{note}");
            self.last_odom_warning_s = now_s;
        }
        Some(note)
    }

    fn command(
        &self,
        now_s: f64,
        u: Control,
        feasible: bool,
        margin: f64,
        mode: u8,
    ) -> GuidanceCommand {
        GuidanceCommand {
            stamp: to_time(now_s),
            // Grid heading runs clockwise (ψ = −yaw): the ENU yaw rate is −ω.
            heading_rate_rad_s: -u.heading_rate_rad_s,
            climb_rate_m_s: u.climb_rate_m_s,
            ground_speed_m_s: self.model.limits.speed_mps,
            feasible,
            min_margin: margin,
            mode,
            valid_until: to_time(now_s + COMMAND_VALID_PERIODS * self.params.control_period_s),
        }
    }

    /// The step's output: `command` with its twist, `status` and `predicted`.
    fn output(
        &self,
        now_s: f64,
        command: GuidanceCommand,
        status: MpcStatus,
        predicted: Vec<(f64, f64, f64)>,
    ) -> StepOutput {
        let twist = self.twist(now_s, &command);
        StepOutput {
            command,
            status,
            predicted,
            twist,
        }
    }

    fn twist(&self, now_s: f64, c: &GuidanceCommand) -> TwistStamped {
        TwistStamped {
            header: header(now_s, "base_link"),
            twist: Twist {
                linear: Vector3 {
                    x: c.ground_speed_m_s,
                    y: 0.0,
                    z: c.climb_rate_m_s,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: c.heading_rate_rad_s,
                },
            },
        }
    }

    /// One control update at node time `now_s`.
    pub fn step(&mut self, now_s: f64) -> StepOutput {
        self.solved = None;
        let mut notes: Vec<String> = std::mem::take(&mut self.rejections)
            .into_iter()
            .map(|r| format!("rejected input: {r}"))
            .collect();
        let join = |mut notes: Vec<String>, head: String| {
            notes.insert(0, head);
            notes.join("; ")
        };
        let Some((s, t)) = self.state else {
            return self.safe(
                now_s,
                None,
                join(notes, "no UAV state yet".into()),
                GuidanceCommand::MODE_HOLD,
            );
        };
        let age = now_s - t;
        // The state now: flown on with the command in force for the state's age.
        let lim = self.model.limits;
        let model_alt = self.model.sim.altitude_model;
        let state = if age > 1e-3 {
            step(
                &s,
                self.prev.heading_rate_rad_s,
                self.prev.climb_rate_m_s,
                age,
                &self.model.terrain,
                &lim,
                model_alt,
                Integration::Arc,
            )
            .0
        } else {
            s
        };
        if let Some(n) = self.check_band(now_s, &state) {
            notes.insert(0, n);
        }
        if age > self.params.state_timeout_s {
            return self.safe(
                now_s,
                Some(state),
                join(
                    notes,
                    format!(
                        "UAV state is {age:.2} s old (state_timeout_s = {}), flown on with the last command",
                        self.params.state_timeout_s
                    ),
                ),
                GuidanceCommand::MODE_HOLD,
            );
        }
        let Some((reference, _)) = &self.reference else {
            return self.safe(
                now_s,
                Some(state),
                join(notes, "no reference path yet".into()),
                GuidanceCommand::MODE_HOLD,
            );
        };
        let last = reference.points.last().unwrap();
        let to_goal = ((state.r - last.r).powi(2) + (state.c - last.c).powi(2)).sqrt()
            * self.model.terrain.cell_size_m();
        if to_goal <= self.params.goal_radius_m {
            return self.safe(
                now_s,
                Some(state),
                join(
                    notes,
                    format!("goal reached ({to_goal:.0} m from the path's end)"),
                ),
                GuidanceCommand::MODE_GOAL_REACHED,
            );
        }
        let tracks: Vec<RadarTrack> = match &self.tracks {
            None => {
                notes.push("no radar tracks received: no radar assumed".into());
                Vec::new()
            }
            Some(v) => {
                let oldest = v
                    .iter()
                    .map(|t| now_s - t.track.t_obs_s)
                    .fold(0.0, f64::max);
                if oldest > self.params.track_timeout_s {
                    notes.push(format!(
                        "radar tracks up to {oldest:.1} s old (track_timeout_s = {}): predicted on",
                        self.params.track_timeout_s
                    ));
                }
                v.iter().map(|t| t.track.clone()).collect()
            }
        };
        let fc = TrackForecast::new(&self.model.terrain, &tracks);
        let before = self.candidate.is_some().then(|| self.mpc.plan_memory());
        let mut out = self.mpc.update(
            &self
                .model
                .mpc_input(state, now_s, self.prev, reference, &fc),
        );
        if let (Some((path, stamp)), Some(memory)) = (self.candidate.take(), before) {
            // Solve this update again on the candidate, from the memory the first solve had.
            let remaining_m = reference.length_m() - out.status.progress_m;
            let input = self.model.mpc_input(state, now_s, self.prev, &path, &fc);
            let verdict;
            (out, verdict) = crate::mpc::retry_replan(
                &mut self.mpc,
                memory,
                out,
                &input,
                remaining_m,
                self.model.sim.replan_max_detour,
                false,
            );
            match verdict {
                Ok(()) => {
                    self.reference = Some((path, stamp));
                    self.discarded = None;
                }
                Err(d) => {
                    log::info!("{d}; keeping the current reference");
                    notes.push(format!("{d}; keeping the current reference"));
                    self.discarded = Some((path, stamp));
                }
            }
        }
        self.prev = out.control;
        self.solved = Some(state);
        if let Some(r) = &out.status.reason {
            notes.insert(0, r.clone());
        }
        let command = self.command(
            now_s,
            out.control,
            out.feasible,
            out.status.min_margin,
            mode_code(out.status.mode),
        );
        let status = MpcStatus {
            header: header(now_s, &self.params.common.frame_id),
            candidates: out.status.candidates as u32,
            feasible_count: out.status.feasible_count as u32,
            best_cost: out.status.best_cost,
            min_margin: out.status.min_margin,
            mode: mode_code(out.status.mode),
            solve_time_s: out.status.solve_time_s,
            reason: notes.join("; "),
            tracks: self.track_status(now_s),
            state_stamp: self.state_stamp().unwrap_or_default(),
            reference_stamp: self.reference_stamp().unwrap_or_default(),
            uncertainty_uncovered: out.status.uncertainty_uncovered,
        };
        let mut predicted = vec![(state.r, state.c, state.h_asl_m)];
        predicted.extend(out.predicted.iter().map(|p| (p.r, p.c, p.h_asl_m)));
        self.output(now_s, command, status, predicted)
    }

    /// RViz markers of the update that produced `out` ([`super::markers::mpc_markers`]): the
    /// first-step fan (feasible / infeasible candidates) and the radar sites per instant when
    /// the MPC solved; the status text always.
    pub fn markers(&self, out: &StepOutput) -> super::MarkerArray {
        let t = &self.model.terrain;
        let g = t.geometry();
        let to_point = |r: f64, c: f64, h: f64| {
            let m = g.to_map(crate::geo::GridPoint { r, c });
            super::Point {
                x: m.x_m,
                y: m.y_m,
                z: h,
            }
        };
        let aircraft = out
            .predicted
            .first()
            .map(|&(r, c, h)| to_point(r, c, h))
            .unwrap_or_default();
        let mut fan: Vec<super::markers::FanRay> = Vec::new();
        let mut sites = Vec::new();
        if let Some(s) = self.solved {
            let dt = self.model.mpc.dt_s;
            let speed_px = self.model.limits.speed_mps / t.cell_size_m();
            let mut seen: std::collections::BTreeMap<usize, usize> = Default::default();
            for e in self.mpc.last_rollouts() {
                let k = *seen.entry(e.first).or_insert_with(|| {
                    let (r, c, _) = crate::kinematics::advance_horizontal(
                        &s,
                        e.first_heading_rate_rad_s,
                        speed_px,
                        dt,
                        Integration::Arc,
                    );
                    fan.push(super::markers::FanRay {
                        end: to_point(r, c, s.h_asl_m + e.first_climb_m_s * dt),
                        feasible: false,
                    });
                    fan.len() - 1
                });
                fan[k].feasible |= e.feasible;
            }
            sites = self.mpc.last_instant_sites();
        }
        let mode = match out.command.mode {
            GuidanceCommand::MODE_NORMAL => "normal",
            GuidanceCommand::MODE_STALL => "stall",
            GuidanceCommand::MODE_FALLBACK => "fallback",
            GuidanceCommand::MODE_GOAL_REACHED => "goal reached",
            GuidanceCommand::MODE_HOLD => "hold",
            _ => "?",
        };
        let reason: String = out.status.reason.chars().take(120).collect();
        super::markers::mpc_markers(
            super::convert::time_s(&out.command.stamp),
            &self.params.common.frame_id,
            t,
            aircraft,
            &fan,
            &sites,
            &format!(
                "{mode}: {}/{} feasible{}{reason}",
                out.status.feasible_count,
                out.status.candidates,
                if reason.is_empty() { "" } else { " — " }
            ),
        )
    }

    /// ENU yaw of a state [rad] (for logs).
    pub fn yaw_of(s: &UavState) -> f64 {
        grid_heading_to_enu_yaw(s.psi_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::planner_core::{PlannerCore, PlannerNodeParams};

    fn cores() -> (MpcCore, PlannerCore, Scenario) {
        let p = ParamSet::from_texts("mpc_node", "/", &[], &[]).unwrap();
        let (params, model) = MpcNodeParams::read(p).unwrap();
        let p = ParamSet::from_texts("global_planner_node", "/", &[], &[]).unwrap();
        let (pp, pm) = PlannerNodeParams::read(p).unwrap();
        (MpcCore::new(params, model), PlannerCore::new(pp), pm)
    }

    #[test]
    fn safe_behaviour_until_inputs_arrive_then_feasible_commands() {
        let (mut mpc, mut planner, model) = cores();
        let o = mpc.step(0.0);
        assert_eq!(o.command.mode, GuidanceCommand::MODE_HOLD);
        assert_eq!(o.status.mode, GuidanceCommand::MODE_HOLD);
        assert!(!o.command.feasible && o.status.reason.contains("no UAV state"));
        // Valid for 1.5 control periods (3 s by default).
        assert_eq!(o.command.valid_until, to_time(4.5));
        mpc.on_state(model.start, 0.0);
        let o = mpc.step(0.5);
        assert!(
            o.status.reason.contains("no reference path"),
            "{}",
            o.status.reason
        );
        assert_eq!(o.predicted.len(), 12);
        assert_eq!(o.command.mode, GuidanceCommand::MODE_HOLD);
        // Stale state.
        let o = mpc.step(5.0);
        assert!(o.status.reason.contains("old"), "{}", o.status.reason);
        assert_eq!(o.command.mode, GuidanceCommand::MODE_HOLD);
        // Plan with no radar known, then a normal update.
        planner.on_goal(model.goal);
        planner.on_state(model.start, 0.0);
        planner.on_tracks(Vec::new());
        let job = planner.poll(0.0, &model).unwrap();
        let plan = job.run(&model, &|| false).unwrap();
        let end = *plan.path.points.last().unwrap();
        assert!(mpc.on_reference(plan.path.clone(), 0.0));
        // The same path delivered again keeps the tracker; a new stamp is a new path (a
        // candidate while another is in force, adopted by the next update: no longer).
        assert!(!mpc.on_reference(plan.path.clone(), 0.0));
        assert!(mpc.on_reference(plan.path.clone(), 1.0));
        assert!(!mpc.on_reference(plan.path.clone(), 1.0));
        assert_eq!(mpc.reference_stamp(), Some(to_time(0.0)));
        mpc.on_tracks(Vec::new());
        mpc.on_state(model.start, 0.0);
        mpc.note_rejection("radar_tracks: tracks[0].position.x = NaN: must be finite".into());
        let o = mpc.step(0.0);
        assert_eq!(o.status.reference_stamp, to_time(1.0));
        assert!(o.command.feasible, "{:?}", o.status);
        assert_eq!(o.command.mode, GuidanceCommand::MODE_NORMAL);
        assert!(
            o.status.reason.contains("rejected input"),
            "{}",
            o.status.reason
        );
        assert_eq!(o.predicted.len(), 13);
        assert_eq!(o.twist.twist.angular.z, o.command.heading_rate_rad_s);
        // The note is reported once.
        mpc.on_state(model.start, 3.0);
        assert!(!mpc.step(3.0).status.reason.contains("rejected"));
        // At the path's end: goal reached, a hold of its own mode.
        let at_goal = UavState {
            r: end.r,
            c: end.c,
            h_asl_m: end.h_asl_m,
            ..model.start
        };
        mpc.on_state(at_goal, 6.0);
        let o = mpc.step(6.0);
        assert_eq!(o.command.mode, GuidanceCommand::MODE_GOAL_REACHED);
        assert!(
            o.status.reason.contains("goal reached"),
            "{}",
            o.status.reason
        );
    }

    /// Flat ground and one static radar 6 km north of an eastbound route, its 5 km gate
    /// binding; with a 3 km position σ no rollout is certified for every position it may hold
    /// (every update flies the predicted-position rollout, flagged), with 10 m they are.
    #[test]
    fn a_new_path_is_adopted_if_short_or_if_it_restores_a_lost_cover() {
        use crate::geo::{Georef, MapPoint};
        use crate::radar::{RadarTrack as Lib, TrackUncertainty};
        let (node, _, mut model) = cores();
        let n = 500;
        let cell = 100.0;
        model.terrain =
            crate::terrain::Terrain::new(n, n, cell, vec![0.0; n * n], Georef::synthetic())
                .unwrap();
        let mut core = MpcCore::new(node.params.clone(), model.clone());
        let track = |sigma: f64| {
            vec![IdTrack {
                id: "r".into(),
                track: Lib {
                    t_obs_s: 0.0,
                    position: MapPoint {
                        x_m: 250.0 * cell,
                        y_m: (n as f64 - 1.0 - 340.0) * cell,
                    },
                    velocity_mps: (0.0, 0.0),
                    antenna_agl_m: 15.0,
                    route: None,
                    r_max_m: Some(5000.0),
                    sigma_ref_m2: Some(1e-3),
                    uncertainty: TrackUncertainty {
                        position_sigma_m: sigma,
                        ..Default::default()
                    },
                },
            }]
        };
        let lim = model.limits;
        let path = |end_c: f64, detour_r: f64| {
            RefPath::from_polyline(
                &[
                    (400.0, 190.0, 100.0),
                    (400.0 + detour_r, 0.5 * (190.0 + end_c), 100.0),
                    (400.0, end_c, 100.0),
                ],
                cell,
                100.0,
                0.0,
                lim.speed_mps,
                |_, _, _, _| f64::INFINITY,
            )
        };
        let at = |c: f64| UavState {
            r: 400.0,
            c,
            psi_rad: 0.0,
            h_asl_m: 100.0,
        };
        let current = path(490.0, 0.0);
        assert!(core.on_reference(current.clone(), 1.0));
        core.on_tracks(track(3000.0));
        core.on_state(at(200.0), 0.0);
        let o = core.step(0.0);
        assert!(
            o.status.uncertainty_uncovered && o.command.feasible,
            "{:?}",
            o.status
        );
        // A detour 2.6 times as long as what is left of the current one: tried, and since the
        // update on it is not covered either, not adopted.
        let long = path(490.0, -350.0);
        assert!(long.length_m() > 2.0 * (current.length_m() - 1000.0));
        assert!(core.on_reference(long.clone(), 2.0));
        core.on_state(at(200.0), 3.0);
        let o = core.step(3.0);
        assert_eq!(
            o.status.reference_stamp,
            to_time(1.0),
            "{}",
            o.status.reason
        );
        assert!(
            o.status.reason.contains("was not adopted"),
            "{}",
            o.status.reason
        );
        // Delivered again: changes nothing.
        assert!(!core.on_reference(long, 2.0));
        // A path hardly longer: adopted though the update on it is not covered.
        let near = path(490.0, 5.0);
        assert!(core.on_reference(near, 3.0));
        core.on_state(at(200.0), 6.0);
        let o = core.step(6.0);
        assert_eq!(
            o.status.reference_stamp,
            to_time(3.0),
            "{}",
            o.status.reason
        );
        assert!(o.status.uncertainty_uncovered);
        // Covered again: a long detour is not adopted (it restores nothing), a short path is.
        core.on_tracks(track(10.0));
        core.on_state(at(200.0), 9.0);
        assert!(!core.step(9.0).status.uncertainty_uncovered);
        assert!(core.on_reference(path(490.0, -350.0), 4.0));
        core.on_state(at(200.0), 12.0);
        let o = core.step(12.0);
        assert_eq!(
            o.status.reference_stamp,
            to_time(3.0),
            "{}",
            o.status.reason
        );
        assert!(
            o.status.reason.contains("current one is covered"),
            "{}",
            o.status.reason
        );
        assert!(core.on_reference(path(490.0, 0.0), 5.0));
        core.on_state(at(200.0), 15.0);
        assert_eq!(core.step(15.0).status.reference_stamp, to_time(5.0));
        // A path to another goal is adopted on arrival, however long.
        let elsewhere = RefPath::from_polyline(
            &[
                (400.0, 190.0, 100.0),
                (50.0, 340.0, 100.0),
                (60.0, 480.0, 100.0),
            ],
            cell,
            100.0,
            0.0,
            lim.speed_mps,
            |_, _, _, _| f64::INFINITY,
        );
        assert!(core.on_reference(elsewhere, 6.0));
        assert_eq!(core.reference_stamp(), Some(to_time(6.0)));
    }
}
