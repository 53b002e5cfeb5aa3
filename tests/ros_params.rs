//! The shipped ROS params file and the nodes' parameter errors (no DDS involved: the nodes
//! validate their parameters before creating a participant).

use std::path::PathBuf;
use std::process::Command;

use risk_guidance::ros::mpc_core::MpcNodeParams;
use risk_guidance::ros::params::ParamSet;
use risk_guidance::ros::planner_core::PlannerNodeParams;

fn config() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/params.yaml")
}

#[test]
fn shipped_params_file_is_read_completely_by_both_nodes() {
    for ns in ["/", "/uav1"] {
        let p = ParamSet::load("global_planner_node", ns, &[config()], &[]).unwrap();
        let (pp, model) = PlannerNodeParams::read(p).unwrap();
        assert_eq!(pp.replan_deviation_m, 1000.0);
        assert_eq!(model.mpc.dt_s, 3.0);
        let p = ParamSet::load("mpc_node", ns, &[config()], &[]).unwrap();
        let (mp, model) = MpcNodeParams::read(p).unwrap();
        assert_eq!(mp.control_period_s, 3.0);
        assert_eq!(mp.goal_radius_m, model.goal_radius_m);
        assert!(!mp.publish_twist);
        assert_eq!(model.sim.replan_max_detour, 2.0);
    }
    // The model key is read from the mpc_node section (and checked: ≥ 1).
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.yaml");
    for (v, ok) in [("3.5", true), ("0.5", false)] {
        std::fs::write(
            &f,
            format!("mpc_node:\n  ros__parameters:\n    sim:\n      replan_max_detour: {v}\n"),
        )
        .unwrap();
        let p = ParamSet::load("mpc_node", "/", &[config(), f.clone()], &[]).unwrap();
        match MpcNodeParams::read(p) {
            Ok((_, model)) => assert!(ok && model.sim.replan_max_detour == 3.5),
            Err(e) => assert!(!ok && e.to_string().contains("replan_max_detour"), "{e}"),
        }
    }
}

fn node(bin: &str, args: &[&str]) -> (i32, String) {
    let exe = match bin {
        "mpc_node" => env!("CARGO_BIN_EXE_mpc_node"),
        _ => env!("CARGO_BIN_EXE_global_planner_node"),
    };
    let out = Command::new(exe)
        .args(args)
        .env("ROS_DOMAIN_ID", "250")
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

#[test]
fn nodes_refuse_bad_parameters_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.yaml");
    std::fs::write(
        &f,
        "mpc_node:\n  ros__parameters:\n    control_period_s: -3.0\n",
    )
    .unwrap();
    let fs = f.to_str().unwrap();
    let (code, err) = node("mpc_node", &["--ros-args", "--params-file", fs]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("control_period_s") && err.contains("-3"),
        "{err}"
    );
    std::fs::write(
        &f,
        "global_planner_node:\n  ros__parameters:\n    replan_deviaton_m: 5\n",
    )
    .unwrap();
    let (code, err) = node("global_planner_node", &["--params-file", fs]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("replan_deviaton_m"), "{err}");
    let (code, err) = node("mpc_node", &["--ros-args", "-p", "mpc.weights.risk:=-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("mpc.weights.risk"), "{err}");
    let (code, err) = node(
        "mpc_node",
        &["--ros-args", "-p", "dem:=/nonexistent/dem.tif"],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("dem") && err.contains("/nonexistent/dem.tif"),
        "{err}"
    );
    let (code, err) = node("global_planner_node", &["--params-file"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--params-file"), "{err}");
    std::fs::write(&f, "global_planner_node: [1, 2]\n").unwrap();
    let (code, err) = node("global_planner_node", &["--params-file", fs]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ros__parameters"), "{err}");
}

#[test]
fn a_bad_domain_id_is_refused() {
    let exe = env!("CARGO_BIN_EXE_mpc_node");
    let out = Command::new(exe)
        .env("ROS_DOMAIN_ID", "999")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ROS_DOMAIN_ID") && err.contains("999"),
        "{err}"
    );
}

#[test]
fn a_model_parameter_error_is_printed_once_in_an_error_chain() {
    // The nodes print `{:#}` of an anyhow chain: the model error must not appear twice.
    let p = risk_guidance::ros::params::ParamSet::from_texts(
        "mpc_node",
        "/",
        &[],
        &[("uav.speed_kmh".into(), "-1".into())],
    )
    .unwrap();
    let e = risk_guidance::ros::mpc_core::MpcNodeParams::read(p).unwrap_err();
    let chain = format!("{:#}", anyhow::Error::new(e).context("invalid parameters"));
    assert_eq!(chain.matches("uav.speed_kmh").count(), 1, "{chain}");
}

/// Every parameter a node reads is declared with its effective value (the default when the
/// file gives none); the model sections are declared read-only with their defaults filled in.
#[test]
fn every_parameter_is_declared_with_its_effective_value() {
    use risk_guidance::ros::node_params::ParamValue;
    let p = ParamSet::load(
        "mpc_node",
        "/",
        &[config()],
        &[("track_drop_s".into(), "7".into())],
    )
    .unwrap();
    let (mp, model, t) = MpcNodeParams::read_declared(p).unwrap();
    let val = |n: &str| {
        t.get(n)
            .unwrap_or_else(|| panic!("{n} not declared"))
            .value
            .clone()
    };
    assert_eq!(val("track_drop_s"), ParamValue::Double(7.0));
    assert_eq!(
        val("control_period_s"),
        ParamValue::Double(mp.control_period_s)
    );
    assert_eq!(val("frame_id"), ParamValue::String("map".into()));
    assert_eq!(
        val("mpc.weights.risk"),
        ParamValue::Double(model.mpc.weights.risk)
    );
    assert_eq!(val("mpc.n1"), ParamValue::Integer(model.mpc.n1 as i64));
    assert_eq!(
        val("uav.speed_kmh"),
        ParamValue::Double(model.limits.speed_mps * 3.6)
    );
    // Run-time settable: the MPC weights and the timeouts; the rest read-only.
    assert!(!t.get("mpc.weights.risk").unwrap().read_only);
    assert!(!t.get("state_timeout_s").unwrap().read_only);
    assert!(t.get("control_period_s").unwrap().read_only);
    assert!(t.get("mpc.n1").unwrap().read_only);
    // The list is complete: nothing the node read is missing from it.
    let (names, _) = t.list(&[], 0);
    for need in [
        "use_sim_time",
        "startup_wait_s",
        "radar_max_speed_m_s",
        "sim.altitude_model",
    ] {
        assert!(names.iter().any(|n| n == need), "{need} not listed");
    }
}

/// A run-time change is validated by the start-up rules before anything changes.
#[test]
fn run_time_changes_are_validated_like_the_params_file() {
    use risk_guidance::ros::mpc_core::MpcCore;
    use risk_guidance::ros::node_params::{ParamValue, set_atomically, set_each};
    let p = ParamSet::load("mpc_node", "/", &[config()], &[]).unwrap();
    let (mp, model, mut t) = MpcNodeParams::read_declared(p).unwrap();
    let mut core = MpcCore::new(mp, model);
    let ch = |n: &str, v: f64| (n.to_string(), ParamValue::Double(v));
    let r = set_each(
        &mut t,
        &[
            ch("mpc.weights.risk", 4.0),
            ch("state_timeout_s", 4000.0),
            ch("track_timeout_s", 12.0),
        ],
        |t, c| core.apply_changes(t, c),
    );
    assert!(r[0].is_ok(), "{r:?}");
    let e = r[1].as_ref().unwrap_err();
    assert!(e.contains("state_timeout_s") && e.contains("4000"), "{e}");
    assert!(r[2].is_ok());
    assert_eq!(core.model().mpc.weights.risk, 4.0);
    assert_eq!(core.params().state_timeout_s, 1.0);
    assert_eq!(core.params().track_timeout_s, 12.0);
    // All or nothing.
    let e = set_atomically(
        &mut t,
        &[
            ch("mpc.weights.risk", 5.0),
            ch("mpc.weights.tracking", -1.0),
        ],
        |t, c| core.apply_changes(t, c),
    )
    .unwrap_err();
    assert!(e.contains("mpc.weights.tracking"), "{e}");
    assert_eq!(core.model().mpc.weights.risk, 4.0);
    assert_eq!(
        t.get("mpc.weights.risk").unwrap().value,
        ParamValue::Double(4.0)
    );
    // Read-only keys never reach the core.
    let e = set_atomically(&mut t, &[ch("control_period_s", 2.0)], |_, _| {
        panic!("a read-only change reached the core")
    })
    .unwrap_err();
    assert!(e.contains("read-only"), "{e}");
    // The planner: replan thresholds.
    let p = ParamSet::load("global_planner_node", "/", &[config()], &[]).unwrap();
    let (pp, _, t) = PlannerNodeParams::read_declared(p).unwrap();
    let np = pp
        .with_changes(
            &t,
            &[ch("replan_deviation_m", 20.0), ch("track_drop_s", 9.0)],
        )
        .unwrap();
    assert_eq!((np.replan_deviation_m, np.tracks.track_drop_s), (20.0, 9.0));
    assert_eq!(np.goal_agl_m, pp.goal_agl_m);
    assert!(
        pp.with_changes(&t, &[ch("replan_min_interval_s", -1.0)])
            .is_err()
    );
}
