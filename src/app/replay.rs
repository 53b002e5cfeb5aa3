//! `replay`: a recorded bag through the node cores ([`crate::ros::replay`]), with the nodes'
//! parameters read as the nodes read them.

use std::path::Path;

use crate::ros::mpc_core::MpcNodeParams;
use crate::ros::params::ParamSet;
use crate::ros::planner_core::PlannerNodeParams;
use crate::ros::replay::{ReplayReport, read_bag, replay as run};

use super::AppError;

/// Replays `bag` with the nodes' parameters: `params_file` plus `overrides` (`NAME:=VALUE`,
/// each applied to whichever node reads it, as a `/**` section would be); `use_sim_time` is
/// true, as a replayable recording requires.
pub fn replay(
    bag: &Path,
    params_file: &Path,
    overrides: &[String],
    data_dir: Option<&Path>,
) -> Result<ReplayReport, AppError> {
    let text = std::fs::read_to_string(params_file).map_err(|e| AppError::Io {
        path: params_file.to_path_buf(),
        source: e,
    })?;
    let mut extra = String::from("/**:\n  ros__parameters:\n    use_sim_time: true\n");
    if let Some(d) = data_dir {
        extra.push_str(&format!("    data_dir: {:?}\n", d.display().to_string()));
    }
    for o in overrides {
        let (k, v) = o.split_once(":=").ok_or_else(|| AppError::Argument {
            field: "-p",
            message: format!("{o:?}: expected NAME:=VALUE"),
        })?;
        // The value stays YAML (a number, a bool, a string), quoted keys keep dots literal.
        extra.push_str(&format!("    {:?}: {v}\n", k.trim()));
    }
    let texts = vec![
        (params_file.display().to_string(), text),
        ("-p".to_string(), extra),
    ];
    let param = |e: crate::ros::params::ParamError| AppError::Argument {
        field: "--params-file / -p",
        message: e.to_string(),
    };
    let planner = PlannerNodeParams::read(
        ParamSet::from_texts("global_planner_node", "/", &texts, &[]).map_err(param)?,
    )
    .map_err(param)?;
    let mpc =
        MpcNodeParams::read(ParamSet::from_texts("mpc_node", "/", &texts, &[]).map_err(param)?)
            .map_err(param)?;
    let messages = read_bag(bag).map_err(|e| AppError::Argument {
        field: "BAG",
        message: e.to_string(),
    })?;
    run(&messages, &planner, &mpc).map_err(|e| AppError::Argument {
        field: "BAG",
        message: e.to_string(),
    })
}
