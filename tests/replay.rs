//! Deterministic replay (`risk_guidance::ros::replay`) without DDS: an in-process lockstep run
//! of the two node cores on the default scenario is recorded as bag messages (CDR, as a bag
//! holds them); replay reproduces every command and reference bit for bit, and a recording
//! altered in one bit of one message is reported at exactly that message.

use std::path::PathBuf;

use risk_guidance::kinematics::{Integration, step};
use risk_guidance::report::bag::cdr;
use risk_guidance::ros::convert::{
    header, odometry_of, reference_from_msg, reference_to_msg, state_from_odometry, time_s,
    to_time, tracks_from_msg,
};
use risk_guidance::ros::mpc_core::{MpcCore, MpcNodeParams};
use risk_guidance::ros::params::ParamSet;
use risk_guidance::ros::planner_core::{PlannerCore, PlannerNodeParams};
use risk_guidance::ros::replay::{BagMessage, replay};
use risk_guidance::ros::{
    Clock, GuidanceCommand, PlanStatus, Point, Pose, PoseStamped, RadarTrack, RadarTrackArray,
    RosMessage, Vector3,
};
use risk_guidance::sim::{Scenario, radar_truth, tracks_at};
use serde::Serialize;

fn params() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/params.yaml")
}

fn nodes() -> ((PlannerNodeParams, Scenario), (MpcNodeParams, Scenario)) {
    let over = [("use_sim_time".to_string(), "true".to_string())];
    let p = ParamSet::load("global_planner_node", "/", &[params()], &over).unwrap();
    let planner = PlannerNodeParams::read(p).unwrap();
    let p = ParamSet::load("mpc_node", "/", &[params()], &over).unwrap();
    let mpc = MpcNodeParams::read(p).unwrap();
    (planner, mpc)
}

struct Rec(Vec<BagMessage>);

impl Rec {
    fn add<M: Serialize + RosMessage>(&mut self, topic: &str, t_s: f64, m: &M) {
        self.0.push(BagMessage {
            topic: topic.into(),
            log_time_ns: (t_s * 1e9).round() as u64,
            data: cdr(m).unwrap(),
        });
    }
}

/// How the recorder's order may differ from the MPC node's.
#[derive(Clone, Copy, Default)]
struct Delivery {
    /// At this control update (index) the MPC has not yet seen the odometry and tracks of the
    /// last sample period before it (nor the odometry before that): it steps from inputs a
    /// full sample older than any cut of the bag's order allows, and gets them after.
    lag_update: Option<usize>,
    /// The recorder gets each reference path after the MPC's next command.
    late_reference: bool,
}

/// Records `periods` control periods of a lockstep flight of both cores, with the
/// recorder's order as `delivery` says, and each update's `MpcStatus`.
fn record(periods: usize, delivery: Delivery) -> Vec<BagMessage> {
    let ((pp, pm), (mp, mm)) = nodes();
    let frame = "map";
    let truth = radar_truth(&pm, 1);
    let mut planner = PlannerCore::new(pp.clone());
    let mut mpc = MpcCore::new(mp.clone(), mm.clone());
    let mut rec = Rec(Vec::new());
    let mut s = pm.start;
    let (mut w, mut vz) = (0.0, 0.0);
    let v = pm.limits.speed_mps;
    let goal_map = pm.terrain.geometry().to_map(risk_guidance::geo::GridPoint {
        r: pm.goal.0,
        c: pm.goal.1,
    });
    let mut seq_published = 0;
    let mut withheld: Vec<Withheld> = Vec::new();
    let mut late: Vec<(risk_guidance::ros::ReferencePath, PlanStatus)> = Vec::new();
    let dt = 0.5;
    let steps_per_period = (mp.control_period_s / dt).round() as usize;
    for k in 0..=(periods * steps_per_period) {
        let t = k as f64 * dt;
        let odom = odometry_of(&s, t, &pm.terrain, frame, v, vz, w);
        rec.add("/odom", t, &odom);
        let (st, ts) = state_from_odometry(&odom, &pm.terrain, frame).unwrap();
        planner.on_state(st, ts);
        // Withheld from the MPC: the two samples before a lagging update.
        let lagging = delivery
            .lag_update
            .is_some_and(|u| k + 1 >= u * steps_per_period && k <= u * steps_per_period);
        if lagging {
            withheld.push(Withheld::State(st, ts));
        } else {
            mpc.on_state(st, ts);
        }
        if k % 2 == 0 {
            let tracks = tracks_at(&pm, &truth, t);
            let msg = RadarTrackArray {
                header: header(t, frame),
                tracks: pm
                    .radars
                    .iter()
                    .zip(&tracks)
                    .map(|(spec, tr)| RadarTrack {
                        id: spec.id.clone(),
                        stamp: to_time(t),
                        position: Point {
                            x: tr.position.x_m,
                            y: tr.position.y_m,
                            z: 0.0,
                        },
                        velocity: Vector3 {
                            x: tr.velocity_mps.0,
                            y: tr.velocity_mps.1,
                            z: 0.0,
                        },
                        antenna_height_agl_m: tr.antenna_agl_m,
                        ..RadarTrack::default()
                    })
                    .collect(),
            };
            rec.add("/radar_tracks", t, &msg);
            planner.on_tracks(tracks_from_msg(&msg, &pm.terrain, frame).unwrap());
            let v = tracks_from_msg(&msg, &mm.terrain, frame).unwrap();
            if lagging {
                withheld.push(Withheld::Tracks(v));
            } else {
                mpc.on_tracks(v);
            }
        }
        rec.add("/clock", t, &Clock { clock: to_time(t) });
        if k == 0 {
            let g = PoseStamped {
                header: header(t, frame),
                pose: Pose {
                    position: Point {
                        x: goal_map.x_m,
                        y: goal_map.y_m,
                        z: 0.0,
                    },
                    ..Pose::default()
                },
            };
            rec.add("/goal_pose", t, &g);
            planner.on_goal(pm.goal);
        }
        if let Some(job) = planner.poll(t, &pm) {
            let o = job.run(&pm, &|| false).unwrap();
            let r = reference_to_msg(&o.path, &pm.terrain, job.start_time_s, frame);
            let ps = PlanStatus {
                header: header(t, frame),
                error_code: PlanStatus::NONE,
                error_msg: format!("plan #{}: {}", job.seq, job.reason),
                ..PlanStatus::default()
            };
            if delivery.late_reference {
                late.push((r.clone(), ps));
            } else {
                rec.add("/reference_path", t, &r);
                rec.add("/plan_status", t, &ps);
            }
            seq_published += 1;
            mpc.on_reference(
                reference_from_msg(&r, &mm.terrain, frame).unwrap(),
                time_s(&r.header.stamp),
            );
        }
        if k % steps_per_period == 0 {
            let out = mpc.step(t);
            rec.add("/guidance_command", t, &out.command);
            rec.add("/mpc_status", t, &out.status);
            for (r, ps) in late.drain(..) {
                rec.add("/reference_path", t, &r);
                rec.add("/plan_status", t, &ps);
            }
            for w in withheld.drain(..) {
                match w {
                    Withheld::State(st, ts) => mpc.on_state(st, ts),
                    Withheld::Tracks(v) => mpc.on_tracks(v),
                }
            }
            (w, vz) = (out.command.heading_rate_rad_s, out.command.climb_rate_m_s);
        }
        s = step(
            &s,
            w,
            vz,
            dt,
            &pm.terrain,
            &pm.limits,
            pm.sim.altitude_model,
            Integration::Arc,
        )
        .0;
    }
    assert!(seq_published >= 1);
    rec.0
}

/// An MPC input held back from the core.
enum Withheld {
    State(risk_guidance::kinematics::UavState, f64),
    Tracks(Vec<risk_guidance::ros::convert::IdTrack>),
}

#[test]
fn a_recorded_run_replays_bit_for_bit_and_a_one_bit_change_is_named() {
    let bag = record(12, Delivery::default());
    let n_cmd = bag
        .iter()
        .filter(|m| m.topic == "/guidance_command")
        .count();
    let n_ref = bag.iter().filter(|m| m.topic == "/reference_path").count();
    let (planner, mpc) = nodes();
    let r = replay(&bag, &planner, &mpc).unwrap();
    assert_eq!(r.first_difference, None, "{r:?}");
    assert_eq!((r.commands, r.references), (n_cmd, n_ref), "{r:?}");
    assert_eq!(r.pinned, 0, "in the bag's order: nothing to pin");
    assert!(n_cmd >= 12 && n_ref >= 1);

    // One bit of the 8th command's heading rate (the last byte of the f64 after the stamp).
    let mut altered = bag.clone();
    let (pos, _) = altered
        .iter()
        .enumerate()
        .filter(|(_, m)| m.topic == "/guidance_command")
        .nth(7)
        .unwrap();
    let m = &mut altered[pos];
    let mut c: GuidanceCommand = risk_guidance::ros::replay::decode(&m.data).unwrap();
    c.heading_rate_rad_s = f64::from_bits(c.heading_rate_rad_s.to_bits() ^ 1);
    m.data = cdr(&c).unwrap();
    let r = replay(&altered, &planner, &mpc).unwrap();
    let d = r.first_difference.expect("the altered command is found");
    assert_eq!(
        (d.topic.as_str(), d.index),
        ("/guidance_command", 7),
        "{d:?}"
    );
    assert!(d.what.contains("heading_rate_rad_s"), "{}", d.what);
    assert_eq!(r.commands, 7);

    // One waypoint of the reference.
    let mut altered = bag.clone();
    let pos = altered
        .iter()
        .position(|m| m.topic == "/reference_path")
        .unwrap();
    let mut rp: risk_guidance::ros::ReferencePath =
        risk_guidance::ros::replay::decode(&altered[pos].data).unwrap();
    rp.waypoints[3].position.y += 1e-9;
    altered[pos].data = cdr(&rp).unwrap();
    let r = replay(&altered, &planner, &mpc).unwrap();
    let d = r.first_difference.expect("the altered reference is found");
    assert_eq!(d.topic, "/reference_path");
    assert!(d.what.contains("waypoints[3].position.y"), "{}", d.what);
}

/// The bag without its `/mpc_status` messages.
fn without_status(bag: &[BagMessage]) -> Vec<BagMessage> {
    bag.iter()
        .filter(|m| m.topic != "/mpc_status")
        .cloned()
        .collect()
}

#[test]
fn an_update_from_inputs_older_than_the_bag_order_allows_is_reproduced_from_its_status() {
    let (planner, mpc) = nodes();
    // Update 5 stepped from the odometry and tracks of a sample before any cut of its window.
    let bag = record(
        8,
        Delivery {
            lag_update: Some(5),
            ..Delivery::default()
        },
    );
    let n_cmd = bag
        .iter()
        .filter(|m| m.topic == "/guidance_command")
        .count();
    let r = replay(&bag, &planner, &mpc).unwrap();
    assert_eq!(r.first_difference, None, "{r:?}");
    assert_eq!((r.commands, r.pinned), (n_cmd, 1), "{r:?}");
    // Without the status naming its inputs, that update is a difference: the pin is needed.
    let r = replay(&without_status(&bag), &planner, &mpc).unwrap();
    let d = r.first_difference.expect("the lagging update differs");
    assert_eq!(
        (d.topic.as_str(), d.index),
        ("/guidance_command", 5),
        "{d:?}"
    );

    // A reference the recorder got after the command that already followed it.
    let bag = record(
        4,
        Delivery {
            late_reference: true,
            ..Delivery::default()
        },
    );
    let r = replay(&bag, &planner, &mpc).unwrap();
    assert_eq!(r.first_difference, None, "{r:?}");
    assert!(r.pinned >= 1 && r.references >= 1, "{r:?}");
    let r = replay(&without_status(&bag), &planner, &mpc).unwrap();
    assert!(r.first_difference.is_some(), "{r:?}");
}
