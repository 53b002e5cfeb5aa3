//! The command line of a node: the subset of `--ros-args` that `ros2 run` / `ros2 launch` pass
//! (ros2-client does not parse it), plus the plain `--params-file FILE` form.

use std::path::PathBuf;

/// Parsed node arguments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeArgs {
    /// `--params-file FILE`, in order (later files override earlier ones).
    pub params_files: Vec<PathBuf>,
    /// `-p name:=value` overrides (value parsed as YAML), applied after the files.
    pub overrides: Vec<(String, String)>,
    /// `-r __node:=NAME`.
    pub node_name: Option<String>,
    /// `-r __ns:=/NS`.
    pub namespace: Option<String>,
    /// `-r from:=to` topic remappings.
    pub remaps: Vec<(String, String)>,
    /// `--log-level LEVEL` (`debug`, `info`, …; also `name:=level`, the level is taken).
    pub log_level: Option<String>,
}

/// A command-line error naming the argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("argument {arg}: {reason}")]
pub struct ArgsError {
    /// The argument.
    pub arg: String,
    /// What is wrong.
    pub reason: String,
}

fn split_assign(arg: &str, flag: &str) -> Result<(String, String), ArgsError> {
    arg.split_once(":=")
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .filter(|(a, _)| !a.is_empty())
        .ok_or_else(|| ArgsError {
            arg: format!("{flag} {arg}"),
            reason: "expected NAME:=VALUE".into(),
        })
}

impl NodeArgs {
    /// Parses the arguments after the program name. `--ros-args` and `--` markers are accepted
    /// and ignored; `--help` is reported by the caller.
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<NodeArgs, ArgsError> {
        let mut out = NodeArgs::default();
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| ArgsError {
                    arg: flag.to_string(),
                    reason: "missing value".into(),
                })
            };
            match a.as_str() {
                "--ros-args" | "--" => {}
                "--params-file" => out
                    .params_files
                    .push(PathBuf::from(value("--params-file")?)),
                "-p" | "--param" => {
                    let v = value(&a)?;
                    out.overrides.push(split_assign(&v, &a)?);
                }
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (from, to) = split_assign(&v, &a)?;
                    match from.as_str() {
                        "__node" | "__name" => out.node_name = Some(to),
                        "__ns" => out.namespace = Some(to),
                        _ => out.remaps.push((from, to)),
                    }
                }
                "--log-level" => {
                    let v = value("--log-level")?;
                    let level = v.rsplit_once(":=").map(|(_, l)| l.to_string()).unwrap_or(v);
                    out.log_level = Some(level.to_lowercase());
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--disable-stdout-logs"
                | "--enable-stdout-logs"
                | "--disable-external-lib-logs" => {}
                other => {
                    return Err(ArgsError {
                        arg: other.to_string(),
                        reason: "unknown argument (known: --params-file FILE, -p NAME:=VALUE, \
                                 -r __node:=NAME, -r __ns:=NS, -r FROM:=TO, --log-level LEVEL)"
                            .into(),
                    });
                }
            }
        }
        Ok(out)
    }

    /// The topic name after remapping (exact match on the name as the node spells it).
    pub fn remap<'a>(&'a self, topic: &'a str) -> &'a str {
        self.remaps
            .iter()
            .rev()
            .find(|(from, _)| from == topic)
            .map(|(_, to)| to.as_str())
            .unwrap_or(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn parses_what_ros2_launch_passes() {
        let a = NodeArgs::parse(v(
            "--ros-args -r __node:=planner -r __ns:=/uav1 --params-file /a.yaml --params-file /b.yaml \
             -p use_sim_time:=true -r odom:=/mavros/odom --log-level planner:=DEBUG",
        ))
        .unwrap();
        assert_eq!(a.node_name.as_deref(), Some("planner"));
        assert_eq!(a.namespace.as_deref(), Some("/uav1"));
        assert_eq!(
            a.params_files,
            vec![PathBuf::from("/a.yaml"), PathBuf::from("/b.yaml")]
        );
        assert_eq!(
            a.overrides,
            vec![("use_sim_time".to_string(), "true".to_string())]
        );
        assert_eq!(a.remap("odom"), "/mavros/odom");
        assert_eq!(a.remap("goal_pose"), "goal_pose");
        assert_eq!(a.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn errors_name_the_argument() {
        let e = NodeArgs::parse(v("--params-file")).unwrap_err();
        assert_eq!(e.arg, "--params-file");
        let e = NodeArgs::parse(v("-p use_sim_time")).unwrap_err();
        assert!(e.arg.contains("use_sim_time"), "{e}");
        let e = NodeArgs::parse(v("--frobnicate")).unwrap_err();
        assert_eq!(e.arg, "--frobnicate");
    }
}
