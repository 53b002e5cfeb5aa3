//! Deterministic replay of a recorded flight: a rosbag2 MCAP bag's inputs (`/clock`, `/odom`,
//! `/radar_tracks`, `/goal_pose`; `/mpc_status` for the planner) are fed, in the bag's order,
//! through the same node cores the nodes run ([`PlannerCore`], [`MpcCore`], the track gates),
//! and every recorded `GuidanceCommand` and `ReferencePath` is reproduced and compared bit for
//! bit (CDR bytes) — or the first message that differs is named, with the first differing
//! field.
//!
//! What is replayed, and how:
//! - The MPC core is stepped at each recorded command's stamp (the node's clock at that
//!   update), with every input recorded before the command. It follows the *recorded*
//!   `/reference_path` messages (so an MPC check does not depend on the planner's), and a
//!   restart of `mpc_node` (its "mpc_node ready" line on `/rosout`) starts a fresh core with
//!   the last reference re-delivered (the topic is latched).
//! - Each recorded reference is stamped with its plan's start time `T`: the planner core, fed
//!   every input up to `T`, starts the plan at `T` and runs it to completion (a superseded plan
//!   was never published, so it is never asked for). A restart of `global_planner_node` starts
//!   a fresh core.
//! - Assumed: the bag was recorded with `use_sim_time` (the node clock is `/clock`), and the
//!   nodes saw their inputs in the bag's order (a lockstep simulation with a held clock, like
//!   the project's harness, guarantees it up to DDS delivery; a live flight recorded by `ros2
//!   bag record` mostly does); where delivery order is uncertain the window of possible cuts
//!   is searched ([`replay`]).

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::sim::Scenario;

use super::convert::{
    TrackGate, goal_from_pose, reference_from_msg, reference_to_msg, state_from_odometry, time_s,
    track_status, tracks_from_msg,
};
use super::mpc_core::{MpcCore, MpcNodeParams};
use super::planner_core::{PlannerCore, PlannerNodeParams, same_goal};
use super::{Clock, GuidanceCommand, MpcStatus, Odometry, PoseStamped, RadarTrackArray, Time};
use super::{ReferencePath, RosoutLog};

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The bag could not be read.
    #[error("bag {path}: {message}")]
    Bag {
        /// File or directory.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A recorded message could not be decoded.
    #[error("bag message {index} on {topic}: {message}")]
    Decode {
        /// Topic.
        topic: String,
        /// Index of the message in the bag (0-based, all topics).
        index: usize,
        /// The decoder's message.
        message: String,
    },
}

/// One recorded message.
#[derive(Debug, Clone)]
pub struct BagMessage {
    /// Topic.
    pub topic: String,
    /// Log time [ns].
    pub log_time_ns: u64,
    /// CDR with its encapsulation header.
    pub data: Vec<u8>,
}

/// The `.mcap` file of a rosbag2 directory (or the file itself).
fn mcap_file(path: &Path) -> Result<PathBuf, ReplayError> {
    let bad = |m: String| ReplayError::Bag {
        path: path.display().to_string(),
        message: m,
    };
    if path.is_file() {
        return Ok(path.to_path_buf());
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| bad(e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    match files.len() {
        1 => Ok(files.remove(0)),
        0 => Err(bad("no .mcap file (only MCAP rosbag2 bags are read)".into())),
        n => Err(bad(format!(
            "{n} .mcap files: split bags are not supported"
        ))),
    }
}

/// Every message of an MCAP bag, in file order (the order it was recorded in).
pub fn read_bag(path: &Path) -> Result<Vec<BagMessage>, ReplayError> {
    let file = mcap_file(path)?;
    let bad = |m: String| ReplayError::Bag {
        path: file.display().to_string(),
        message: m,
    };
    let bytes = std::fs::read(&file).map_err(|e| bad(e.to_string()))?;
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes).map_err(|e| bad(e.to_string()))? {
        let m = m.map_err(|e| bad(e.to_string()))?;
        out.push(BagMessage {
            topic: m.channel.topic.clone(),
            log_time_ns: m.log_time,
            data: m.data.into_owned(),
        });
    }
    Ok(out)
}

/// Decodes CDR (either byte order, per the encapsulation header).
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, String> {
    if data.len() < 4 {
        return Err(format!("{} bytes: no CDR encapsulation header", data.len()));
    }
    let body = &data[4..];
    let r = match data[1] {
        0x01 | 0x03 => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        0x00 | 0x02 => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        k => return Err(format!("encapsulation kind {k:#04x} is not CDR")),
    };
    r.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// Decodes an `MpcStatus`, also as recorded before it had `uncertainty_uncovered` (session 23):
/// such a message ends one byte short of the field (or a zero padding byte stands in for it),
/// and reads as `false`.
pub fn decode_status(data: &[u8]) -> Result<MpcStatus, String> {
    decode(data).or_else(|e| {
        let mut longer = data.to_vec();
        longer.push(0);
        decode(&longer).map_err(|_| e)
    })
}

/// CDR bytes (little endian, no header) of a message: the form compared.
fn bytes<T: Serialize>(m: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).unwrap_or_default()
}

/// The first message that differs.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// Topic of the recorded message.
    pub topic: String,
    /// Its index among that topic's messages (0-based).
    pub index: usize,
    /// Its log time [ns].
    pub log_time_ns: u64,
    /// What differs (the first field, recorded vs replayed).
    pub what: String,
}

/// What a replay found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayReport {
    /// Messages read.
    pub messages: usize,
    /// Guidance commands reproduced bit for bit.
    pub commands: usize,
    /// Reference paths reproduced bit for bit.
    pub references: usize,
    /// Recorded commands / references not compared (after the first difference, or a
    /// reference whose plan status was not recorded).
    pub not_compared: usize,
    /// Commands reproduced only from the inputs their recorded `MpcStatus` names (its
    /// `state_stamp`, `reference_stamp` and track ages): the node had seen its topics in
    /// another order than the bag holds them (DDS orders each topic, not one across topics).
    pub pinned: usize,
    /// Node starts ("… ready") seen on `/rosout` (planner, MPC).
    pub restarts: (usize, usize),
    /// The first difference, if any.
    pub first_difference: Option<Difference>,
}

/// The first field where two values' JSON forms differ (`a.b[3].c: x vs y`).
fn first_field_difference<T: Serialize>(recorded: &T, replayed: &T) -> String {
    fn walk(p: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
        use serde_json::Value as V;
        match (a, b) {
            (V::Object(x), V::Object(y)) => x.iter().find_map(|(k, va)| {
                let vb = y.get(k).unwrap_or(&V::Null);
                walk(&format!("{p}.{k}"), va, vb)
            }),
            (V::Array(x), V::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (va, vb))| walk(&format!("{p}[{i}]"), va, vb)),
            (V::Array(x), V::Array(y)) => Some(format!(
                "{p}: {} elements recorded, {} replayed",
                x.len(),
                y.len()
            )),
            (x, y) if x != y => Some(format!("{p}: recorded {x}, replayed {y}")),
            _ => None,
        }
    }
    let a = serde_json::to_value(recorded).unwrap_or_default();
    let b = serde_json::to_value(replayed).unwrap_or_default();
    walk("", &a, &b).unwrap_or_else(|| "the CDR bytes differ (floating-point bits)".into())
}

/// The MPC's side of the replay: its core, its track gate and the last reference.
#[derive(Clone)]
struct MpcSide {
    core: MpcCore,
    gate: TrackGate,
    last_ref: Option<ReferencePath>,
}

impl MpcSide {
    fn new(mp: &MpcNodeParams, model: &Scenario) -> Self {
        MpcSide {
            core: MpcCore::new(mp.clone(), model.clone()),
            gate: TrackGate::new(mp.tracks),
            last_ref: None,
        }
    }

    /// Applies one recorded message as the MPC node would (`now`: the node clock then).
    fn apply(&mut self, m: &Decoded, now: f64, mp: &MpcNodeParams, model: &Scenario) {
        let frame = &mp.common.frame_id;
        match m {
            Decoded::Odom(o) => match state_from_odometry(o, &model.terrain, frame) {
                Ok((s, t)) => self.core.on_state(s, t),
                Err(e) => self.core.note_rejection(e.to_string()),
            },
            Decoded::Tracks(a) => {
                match tracks_from_msg(a, &model.terrain, frame)
                    .and_then(|v| self.gate.admit(v, now))
                {
                    Ok(v) => self.core.on_tracks(v),
                    Err(e) => self.core.note_rejection(e.to_string()),
                }
            }
            Decoded::Reference(r) => {
                match reference_from_msg(r, &model.terrain, frame) {
                    Ok(lr) => {
                        self.core.on_reference(lr, time_s(&r.header.stamp));
                    }
                    Err(e) => self.core.note_rejection(e.to_string()),
                }
                self.last_ref = Some(r.clone());
            }
            Decoded::Rosout(l) if l.msg == "mpc_node ready" => {
                let last = self.last_ref.take();
                *self = MpcSide::new(mp, model);
                // The reference is latched: the restarted node gets it again.
                if let Some(r) = last {
                    self.apply(&Decoded::Reference(r), now, mp, model);
                }
            }
            _ => {}
        }
    }
}

/// The messages replay reads, decoded once.
#[derive(Debug, Clone)]
enum Decoded {
    Clock(f64),
    Odom(Box<Odometry>),
    Tracks(RadarTrackArray),
    Goal(PoseStamped),
    Rosout(RosoutLog),
    Reference(ReferencePath),
    Command(GuidanceCommand),
    Status(MpcStatus),
    Other,
}

fn decode_all(messages: &[BagMessage]) -> Result<Vec<Decoded>, ReplayError> {
    messages
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let e = |e: String| ReplayError::Decode {
                topic: m.topic.clone(),
                index: i,
                message: e,
            };
            Ok(match m.topic.as_str() {
                "/clock" => Decoded::Clock(time_s(&decode::<Clock>(&m.data).map_err(e)?.clock)),
                "/odom" => Decoded::Odom(Box::new(decode(&m.data).map_err(e)?)),
                "/radar_tracks" => Decoded::Tracks(decode(&m.data).map_err(e)?),
                "/goal_pose" => Decoded::Goal(decode(&m.data).map_err(e)?),
                "/rosout" => Decoded::Rosout(decode(&m.data).map_err(e)?),
                "/reference_path" => Decoded::Reference(decode(&m.data).map_err(e)?),
                "/guidance_command" => Decoded::Command(decode(&m.data).map_err(e)?),
                "/mpc_status" => Decoded::Status(decode_status(&m.data).map_err(e)?),
                _ => Decoded::Other,
            })
        })
        .collect()
}

/// The planner's side: its core, gate and goal (the node's dedup of repeated goals).
#[derive(Clone)]
struct PlannerSide {
    core: PlannerCore,
    gate: TrackGate,
    goal: Option<(f64, f64)>,
}

impl PlannerSide {
    fn new(p: &PlannerNodeParams) -> Self {
        PlannerSide {
            core: PlannerCore::new(p.clone()),
            gate: TrackGate::new(p.tracks),
            goal: None,
        }
    }

    /// Applies one recorded message as the planner node would (`now`: the node clock then).
    fn apply(&mut self, d: &Decoded, now: f64, pp: &PlannerNodeParams, model: &Scenario) {
        let frame = &pp.common.frame_id;
        match d {
            Decoded::Odom(o) => {
                if let Ok((s, t)) = state_from_odometry(o, &model.terrain, frame) {
                    self.core.on_state(s, t);
                }
            }
            Decoded::Tracks(a) => {
                if let Ok(v) =
                    tracks_from_msg(a, &model.terrain, frame).and_then(|v| self.gate.admit(v, now))
                {
                    self.core.on_tracks(v);
                }
            }
            Decoded::Goal(g) => {
                if let Ok(g) = goal_from_pose(g, &model.terrain, frame)
                    && !self
                        .goal
                        .is_some_and(|o| same_goal(o, g, model.terrain.cell_size_m()))
                {
                    self.goal = Some(g);
                    self.core.on_goal(g);
                }
            }
            Decoded::Status(st) => {
                self.core
                    .on_mpc_status(st.mode, st.uncertainty_uncovered, time_s(&st.header.stamp))
            }
            Decoded::Rosout(l) if l.msg == "global_planner_node ready" => *self = Self::new(pp),
            _ => {}
        }
    }
}

/// The cuts `[lo, hi]` at which a node whose clock read `t` may have acted: after the last
/// `/clock` before `t` was set, and before the first `/clock` past `t` (or `limit`).
fn window(dec: &[Decoded], from: usize, limit: usize, t: f64) -> (usize, usize) {
    let first_t = (from..limit).find(|&j| matches!(dec[j], Decoded::Clock(x) if x >= t));
    let lo = match first_t {
        Some(j) => (from..j)
            .rev()
            .find(|&q| matches!(dec[q], Decoded::Clock(_)))
            .map_or(from, |q| q + 1),
        None => from,
    };
    let hi = (from..limit)
        .find(|&j| matches!(dec[j], Decoded::Clock(x) if x > t))
        .unwrap_or(limit);
    (lo, hi.max(lo))
}

/// The recorded `MpcStatus` of the update stamped `stamp`: the one nearest to the command at
/// index `i` (a node publishes both at once; a recorder may hold them in either order).
fn recorded_status<'a>(dec: &'a [Decoded], i: usize, stamp: &Time) -> Option<&'a MpcStatus> {
    dec.iter()
        .enumerate()
        .filter_map(|(j, d)| match d {
            Decoded::Status(st) if st.header.stamp == *stamp => Some((j.abs_diff(i), st)),
            _ => None,
        })
        .min_by_key(|(k, _)| *k)
        .map(|(_, st)| st)
}

/// Sets `side`'s inputs to those `st` says the update at `t` used, where they differ from
/// what the cut gave: the odometry stamped `st.state_stamp` and the reference stamped
/// `st.reference_stamp` (the latest recorded before the command at `i`, the reference
/// anywhere: a node may get it before the recorder does), and the track array whose ages at
/// `t` are `st.tracks` (a zero-stamped track is observed at the node's clock on arrival: each
/// recorded clock is tried). False if a named input is not in the bag.
#[allow(clippy::too_many_arguments)]
fn pin_inputs(
    side: &mut MpcSide,
    st: &MpcStatus,
    t: f64,
    dec: &[Decoded],
    clock_at: &[Option<f64>],
    i: usize,
    mp: &MpcNodeParams,
    mm: &Scenario,
) -> bool {
    let frame = &mp.common.frame_id;
    let zero = Time::default();
    if side.core.state_stamp() != Some(st.state_stamp) {
        let odom = dec[..i].iter().rev().find_map(|d| match d {
            Decoded::Odom(o) if o.header.stamp == st.state_stamp => {
                state_from_odometry(o, &mm.terrain, frame).ok()
            }
            _ => None,
        });
        match odom {
            Some((s, ts)) => side.core.on_state(s, ts),
            // A zero stamp is "no state" (or one stamped at time zero, not recorded).
            None if st.state_stamp == zero => {}
            None => return false,
        }
    }
    if side.core.reference_stamp() != Some(st.reference_stamp) {
        let before = dec[..i].iter().rev();
        let after = dec[i..].iter();
        let r = before.chain(after).find_map(|d| match d {
            Decoded::Reference(r) if r.header.stamp == st.reference_stamp => Some(r.clone()),
            _ => None,
        });
        match r {
            Some(r) => side.apply(&Decoded::Reference(r), t, mp, mm),
            None if st.reference_stamp == zero => {}
            None => return false,
        }
    }
    if side.core.track_status(t) != st.tracks {
        let mut clocks: Vec<f64> = clock_at[..i].iter().rev().flatten().copied().collect();
        clocks.dedup();
        let found = dec[..i].iter().rev().find_map(|d| {
            let Decoded::Tracks(a) = d else { return None };
            let v = tracks_from_msg(a, &mm.terrain, frame).ok()?;
            let zero_stamped = v.iter().any(|x| x.track.t_obs_s == 0.0);
            let nows = if zero_stamped { &clocks[..] } else { &[t][..] };
            nows.iter().find_map(|&now| {
                let v = TrackGate::new(mp.tracks).admit(v.clone(), now).ok()?;
                (track_status(&v, t) == st.tracks).then_some(v)
            })
        });
        let Some(v) = found else { return false };
        side.core.on_tracks(v);
    }
    true
}

/// The MPC: every recorded command reproduced in order; the first that is not. Per command,
/// every cut of its window is tried (latest first); where none reproduces it, the cuts are
/// tried again with the inputs its recorded `MpcStatus` names ([`pin_inputs`]).
fn replay_mpc(
    messages: &[BagMessage],
    dec: &[Decoded],
    clock_at: &[Option<f64>],
    mpc: &(MpcNodeParams, Scenario),
) -> MpcReplay {
    let (mp, mm) = mpc;
    let mut ms = MpcSide::new(mp, mm);
    let mut applied = 0usize; // messages [0, applied) are in `ms`
    let mut out = MpcReplay::default();
    for (i, d) in dec.iter().enumerate() {
        let Decoded::Command(recorded) = d else {
            continue;
        };
        let t = time_s(&recorded.stamp);
        let (lo, hi) = window(dec, applied, i, t);
        let mut base = ms.clone();
        for (d, c) in dec[applied..lo].iter().zip(&clock_at[applied..lo]) {
            base.apply(d, c.unwrap_or(0.0), mp, mm);
        }
        let mut status = None;
        let mut found = None;
        let mut first_try = None;
        'passes: for pinned in [false, true] {
            // The status is looked up only when the bag's order reproduced nothing.
            if pinned {
                status = recorded_status(dec, i, &recorded.stamp);
                if status.is_none() {
                    break;
                }
            }
            for cut in (lo..=hi).rev() {
                let mut trial = base.clone();
                for (d, c) in dec[lo..cut].iter().zip(&clock_at[lo..cut]) {
                    trial.apply(d, c.unwrap_or(0.0), mp, mm);
                }
                if pinned
                    && !pin_inputs(
                        &mut trial,
                        status.expect("checked"),
                        t,
                        dec,
                        clock_at,
                        i,
                        mp,
                        mm,
                    )
                {
                    continue;
                }
                let step = trial.core.step(t);
                if bytes(&step.command) == bytes(recorded) {
                    found = Some((trial, cut, pinned));
                    break 'passes;
                }
                first_try.get_or_insert(step.command);
            }
        }
        match found {
            Some((trial, cut, pinned)) => {
                ms = trial;
                applied = cut;
                out.ok += 1;
                out.pinned += usize::from(pinned);
            }
            None => {
                let total = dec
                    .iter()
                    .filter(|d| matches!(d, Decoded::Command(_)))
                    .count();
                out.left = total - out.ok - 1;
                out.difference = Some((
                    i,
                    Difference {
                        topic: messages[i].topic.clone(),
                        index: out.ok,
                        log_time_ns: messages[i].log_time_ns,
                        what: first_field_difference(recorded, &first_try.unwrap_or_default()),
                    },
                ));
                return out;
            }
        }
    }
    out
}

/// What the MPC's replay found.
#[derive(Default)]
struct MpcReplay {
    /// Commands reproduced.
    ok: usize,
    /// Of those, reproduced from the inputs their status names.
    pinned: usize,
    /// Not compared (after the difference).
    left: usize,
    /// The first difference and its message index.
    difference: Option<(usize, Difference)>,
}

/// The planner: each recorded reference (stamped with its plan's start time `T`) rebuilt by
/// the core as it stood at `T`, over the window of cuts, latest first.
fn replay_planner(
    messages: &[BagMessage],
    dec: &[Decoded],
    clock_at: &[Option<f64>],
    planner: &(PlannerNodeParams, Scenario),
) -> (usize, usize, Option<(usize, Difference)>) {
    let (pp, pm) = planner;
    let frame = &pp.common.frame_id;
    let now = |j: usize| clock_at[j].unwrap_or(0.0);
    let refs: Vec<(usize, &ReferencePath)> = dec
        .iter()
        .enumerate()
        .filter_map(|(i, d)| match d {
            Decoded::Reference(r) => Some((i, r)),
            _ => None,
        })
        .collect();
    // The planner at each window's start, taken in one pass.
    let windows: Vec<(usize, usize)> = refs
        .iter()
        .map(|(i, r)| window(dec, 0, *i, time_s(&r.header.stamp)))
        .collect();
    let mut order: Vec<usize> = (0..refs.len()).collect();
    order.sort_by_key(|&k| windows[k].0);
    let mut snaps: Vec<Option<PlannerSide>> = vec![None; refs.len()];
    let mut side = PlannerSide::new(pp);
    let mut pos = 0;
    for &k in &order {
        while pos < windows[k].0 {
            side.apply(&dec[pos], now(pos), pp, pm);
            pos += 1;
        }
        snaps[k] = Some(side.clone());
    }
    let mut ok = 0;
    for (k, (i, recorded)) in refs.iter().enumerate() {
        let t = time_s(&recorded.header.stamp);
        let (lo, hi) = windows[k];
        let base = snaps[k].take().expect("a snapshot per reference");
        let mut first_try: Option<String> = None;
        let mut found = false;
        for cut in (lo..=hi).rev() {
            let mut trial = base.clone();
            for (d, c) in dec[lo..cut].iter().zip(&clock_at[lo..cut]) {
                trial.apply(d, c.unwrap_or(0.0), pp, pm);
            }
            // The node started a plan at T: whatever triggered it, the job is the core's. A
            // planner restarted since the last goal message can still have that goal: a
            // latched publisher's last sample reaches a new reader (and a reliable writer's
            // history may reach even a volatile one).
            let g = trial.goal.or_else(|| {
                dec[..cut].iter().rev().find_map(|d| match d {
                    Decoded::Goal(g) => goal_from_pose(g, &pm.terrain, frame).ok(),
                    _ => None,
                })
            });
            let Some(g) = g else {
                first_try.get_or_insert("no goal had been received".into());
                continue;
            };
            trial.goal = Some(g);
            trial.core.allow_without_tracks();
            trial.core.on_goal(g);
            let Some(job) = trial.core.poll(t, pm) else {
                first_try.get_or_insert(format!(
                    "the replayed planner could not start a plan at {t} s ({})",
                    trial.core.blocked(t).unwrap_or_default()
                ));
                continue;
            };
            match job.run(pm, &|| false) {
                Ok(o) => {
                    let mine = reference_to_msg(&o.path, &pm.terrain, job.start_time_s, frame);
                    if bytes(&mine) == bytes(*recorded) {
                        found = true;
                        break;
                    }
                    first_try.get_or_insert_with(|| first_field_difference(*recorded, &mine));
                }
                Err(e) => {
                    first_try.get_or_insert(format!("the replayed plan failed: {e}"));
                }
            }
        }
        if !found {
            let diff = Difference {
                topic: messages[*i].topic.clone(),
                index: k,
                log_time_ns: messages[*i].log_time_ns,
                what: first_try.unwrap_or_default(),
            };
            return (ok, refs.len() - ok - 1, Some((*i, diff)));
        }
        ok += 1;
    }
    (ok, 0, None)
}

/// Replays `messages` through fresh node cores built from the nodes' parameters and models.
///
/// The nodes' inputs at an action at node time `T` (an MPC update stamped `T`, a plan
/// started at `T`, the stamp of its reference) are the recorded messages before some cut:
/// the node had processed the `/clock` message that set `T` (give or take the messages
/// published just before it, which another DDS reader may deliver later) and nothing recorded
/// after the next `/clock` past `T` (nor, for a command, after the command). Every cut in that
/// window is tried, latest first, and the first that reproduces the message is kept (the
/// node's own order of delivery). Only when none does is the message a difference. The MPC
/// is stepped in order (its state carries over); each plan is rebuilt from the planner core
/// as it stood at `T`.
pub fn replay(
    messages: &[BagMessage],
    planner: &(PlannerNodeParams, Scenario),
    mpc: &(MpcNodeParams, Scenario),
) -> Result<ReplayReport, ReplayError> {
    let dec = decode_all(messages)?;
    let mut clock_at = Vec::with_capacity(dec.len());
    let mut c: Option<f64> = None;
    for d in &dec {
        clock_at.push(c);
        if let Decoded::Clock(t) = d {
            c = Some(*t);
        }
    }
    let restarts = (
        dec.iter()
            .filter(|d| matches!(d, Decoded::Rosout(l) if l.msg == "global_planner_node ready"))
            .count(),
        dec.iter()
            .filter(|d| matches!(d, Decoded::Rosout(l) if l.msg == "mpc_node ready"))
            .count(),
    );
    let MpcReplay {
        ok: commands,
        pinned,
        left: c_left,
        difference: c_diff,
    } = replay_mpc(messages, &dec, &clock_at, mpc);
    let (references, r_left, r_diff) = replay_planner(messages, &dec, &clock_at, planner);
    let first_difference = match (c_diff, r_diff) {
        (Some(a), Some(b)) => Some(if a.0 <= b.0 { a.1 } else { b.1 }),
        (a, b) => a.or(b).map(|x| x.1),
    };
    Ok(ReplayReport {
        messages: messages.len(),
        commands,
        references,
        not_compared: c_left + r_left,
        pinned,
        restarts,
        first_difference,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_recorded_before_the_uncovered_flag_still_decodes() {
        let st = MpcStatus {
            mode: 2,
            reason: "fallback".into(),
            uncertainty_uncovered: true,
            ..MpcStatus::default()
        };
        let mut data = vec![0, 1, 0, 0];
        data.extend(bytes(&st));
        assert_eq!(decode_status(&data).unwrap(), st);
        // The older layout: the same message without its last field.
        data.pop();
        let old = decode_status(&data).unwrap();
        assert_eq!((old.mode, old.uncertainty_uncovered), (2, false));
        assert_eq!(old.reason, "fallback");
        // A message cut shorter still is an error, as before.
        data.truncate(data.len() - 5);
        assert!(decode_status(&data).is_err());
    }
}
