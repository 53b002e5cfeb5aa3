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
