//! The ROS params-file parser and both nodes' parameter readers on arbitrary text: `Ok` or a
//! typed `ParamError`, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use risk_guidance::ros::mpc_core::MpcNodeParams;
use risk_guidance::ros::params::ParamSet;
use risk_guidance::ros::planner_core::PlannerNodeParams;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let texts = [("fuzz.yaml".to_string(), text.to_string())];
    for node in ["mpc_node", "global_planner_node"] {
        let Ok(p) = ParamSet::from_texts(node, "/", &texts, &[]) else {
            continue;
        };
        if node == "mpc_node" {
            let _ = MpcNodeParams::read(p);
        } else {
            let _ = PlannerNodeParams::read(p);
        }
    }
});
