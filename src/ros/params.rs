//! ROS 2 parameter files (`node_name: ros__parameters: {...}`) read into a flat, typed set.
//!
//! Sections that apply to a node: `/**` (and `**`), then the node's own name in any of the
//! spellings ROS accepts (`name`, `/name`, `/ns/name`, `ns/name`, `/**/name`); later sections and
//! later files override earlier ones, `-p name:=value` overrides everything. Nested maps become
//! dotted names (`mpc.weights.risk`), as in ROS. Every key must be consumed by the node, so an
//! unknown or misspelled key is an error that names it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_norway::{Mapping, Value};

use super::node_params::{ParamDecl, ParamValue};
use crate::config::ConfigError;
use crate::sim::{DEFAULT_SCENARIO_YAML, Scenario};

/// A parameter error naming the key (or file) and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A file could not be read or parsed.
    #[error("params file {path}: {message}")]
    File {
        /// File.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The file is not in the ROS params shape.
    #[error("params file {path}: key `{key}`: {message}")]
    Shape {
        /// File.
        path: String,
        /// Offending key.
        key: String,
        /// What is expected.
        message: String,
    },
    /// A value has the wrong type or is out of range.
    #[error("parameter `{key}` = {value}: {message}")]
    Value {
        /// Dotted parameter name.
        key: String,
        /// Offending value.
        value: String,
        /// What is required.
        message: String,
    },
    /// A key no part of the node uses.
    #[error("unknown parameter `{key}` for node {node} (known: {known})")]
    Unknown {
        /// Dotted parameter name.
        key: String,
        /// Node.
        node: String,
        /// The keys the node accepts.
        known: String,
    },
    /// The model (scenario, DEM, overrides) is invalid. (Not a `source`: the message already
    /// carries it, and an error chain would print it twice.)
    #[error("model parameters: {0}")]
    Model(ConfigError),
}

impl From<ConfigError> for ParamError {
    fn from(e: ConfigError) -> Self {
        ParamError::Model(e)
    }
}

/// The flat parameter set of one node, with the keys consumed so far.
#[derive(Debug, Clone)]
pub struct ParamSet {
    node: String,
    values: BTreeMap<String, (Value, String)>,
    wildcard: std::collections::BTreeSet<String>,
    known: Vec<String>,
    decls: Vec<ParamDecl>,
}

fn flatten(prefix: &str, v: &Value, source: &str, out: &mut BTreeMap<String, (Value, String)>) {
    match v {
        Value::Mapping(m) if !m.is_empty() => {
            for (k, val) in m {
                let k = match k {
                    Value::String(s) => s.clone(),
                    other => serde_norway::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                };
                let key = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, val, source, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), (other.clone(), source.to_string()));
        }
    }
}

fn show(v: &Value) -> String {
    serde_norway::to_string(v)
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| format!("{v:?}"))
}

impl ParamSet {
    /// Reads the sections of `files` that apply to node `name` in namespace `namespace` (e.g.
    /// `/` or `/uav1`), then applies `overrides` (`name:=value`, the value parsed as YAML).
    pub fn load(
        name: &str,
        namespace: &str,
        files: &[PathBuf],
        overrides: &[(String, String)],
    ) -> Result<ParamSet, ParamError> {
        let mut texts = Vec::new();
        for f in files {
            let text = std::fs::read_to_string(f).map_err(|e| ParamError::File {
                path: f.display().to_string(),
                message: e.to_string(),
            })?;
            texts.push((f.display().to_string(), text));
        }
        Self::from_texts(name, namespace, &texts, overrides)
    }

    /// As [`ParamSet::load`] on in-memory `(source name, YAML text)` pairs.
    pub fn from_texts(
        name: &str,
        namespace: &str,
        texts: &[(String, String)],
        overrides: &[(String, String)],
    ) -> Result<ParamSet, ParamError> {
        let ns = namespace.trim_matches('/');
        let fqn = if ns.is_empty() {
            name.to_string()
        } else {
            format!("{ns}/{name}")
        };
        let mut spellings = vec![
            name.to_string(),
            format!("/{name}"),
            fqn.clone(),
            format!("/{fqn}"),
            format!("/**/{name}"),
        ];
        spellings.dedup();
        let mut values = BTreeMap::new();
        let mut wildcard = std::collections::BTreeSet::new();
        for (path, text) in texts {
            let doc: Value = serde_norway::from_str(text).map_err(|e| ParamError::File {
                path: path.clone(),
                message: e.to_string(),
            })?;
            let top = match doc {
                Value::Mapping(m) => m,
                Value::Null => Mapping::new(),
                other => {
                    return Err(ParamError::Shape {
                        path: path.clone(),
                        key: "<document>".into(),
                        message: format!("expected a mapping of node names, got {}", show(&other)),
                    });
                }
            };
            // Wildcards first, then the node's own sections, as ROS applies them.
            let mut sections: Vec<(u8, String, Value)> = Vec::new();
            for (k, v) in top {
                let Value::String(key) = k else { continue };
                let rank = if key == "/**" || key == "**" {
                    0
                } else if spellings.contains(&key) {
                    1
                } else {
                    continue;
                };
                sections.push((rank, key, v));
            }
            sections.sort_by_key(|s| s.0);
            for (rank, key, v) in sections {
                let Value::Mapping(m) = v else {
                    return Err(ParamError::Shape {
                        path: path.clone(),
                        key,
                        message: "expected `ros__parameters:` under the node name".into(),
                    });
                };
                for (k, params) in m {
                    let sub = match &k {
                        Value::String(s) => s.clone(),
                        other => show(other),
                    };
                    if sub != "ros__parameters" {
                        return Err(ParamError::Shape {
                            path: path.clone(),
                            key: format!("{key}.{sub}"),
                            message: "only `ros__parameters` may appear under a node name".into(),
                        });
                    }
                    let mut here = BTreeMap::new();
                    flatten("", &params, &format!("{path} [{key}]"), &mut here);
                    for k in here.keys() {
                        if rank == 0 {
                            wildcard.insert(k.clone());
                        } else {
                            wildcard.remove(k);
                        }
                    }
                    values.extend(here);
                }
            }
        }
        for (k, v) in overrides {
            let val: Value = serde_norway::from_str(v).unwrap_or(Value::String(v.clone()));
            values.insert(k.clone(), (val, "-p".to_string()));
            wildcard.remove(k);
        }
        values.remove("");
        Ok(ParamSet {
            node: name.to_string(),
            values,
            wildcard,
            known: Vec::new(),
            decls: Vec::new(),
        })
    }

    fn take(&mut self, key: &str) -> Option<Value> {
        self.known.push(key.to_string());
        self.values.remove(key).map(|(v, _)| v)
    }

    /// Records `key`'s effective value (the last reading wins).
    fn declare(
        &mut self,
        key: &str,
        value: ParamValue,
        constraints: &str,
        range: Option<(f64, f64)>,
    ) {
        self.decls.retain(|d| d.name != key);
        let mut d = ParamDecl::new(key, value);
        d.constraints = constraints.to_string();
        d.range = range;
        self.decls.push(d);
    }

    /// Narrows the recorded rule of `key`.
    fn constrain(&mut self, key: &str, constraints: String, range: Option<(f64, f64)>) {
        if let Some(d) = self.decls.iter_mut().rev().find(|d| d.name == key) {
            d.constraints = constraints;
            d.range = range;
        }
    }

    /// Every parameter read so far with its effective value (read-only; see
    /// [`super::node_params::ParamTable`]).
    pub fn declarations(&self) -> Vec<ParamDecl> {
        self.decls.clone()
    }

    fn bad(key: &str, v: &Value, message: &str) -> ParamError {
        ParamError::Value {
            key: key.to_string(),
            value: show(v),
            message: message.to_string(),
        }
    }

    /// A boolean (default when absent).
    pub fn bool(&mut self, key: &str, default: bool) -> Result<bool, ParamError> {
        let b = match self.take(key) {
            None => default,
            Some(Value::Bool(b)) => b,
            Some(v) => return Err(Self::bad(key, &v, "expected true or false")),
        };
        self.declare(key, ParamValue::Bool(b), "", None);
        Ok(b)
    }

    /// A finite number (integers accepted).
    pub fn f64(&mut self, key: &str, default: f64) -> Result<f64, ParamError> {
        let x = match self.take(key) {
            None => default,
            Some(v) => match v.as_f64() {
                Some(x) if x.is_finite() => x,
                _ => return Err(Self::bad(key, &v, "expected a finite number")),
            },
        };
        self.declare(key, ParamValue::Double(x), "finite", None);
        Ok(x)
    }

    /// A number `> 0`.
    pub fn positive(&mut self, key: &str, default: f64) -> Result<f64, ParamError> {
        let x = self.f64(key, default)?;
        self.constrain(key, "must be > 0".into(), None);
        if x > 0.0 {
            Ok(x)
        } else {
            Err(Self::bad(key, &Value::from(x), "must be > 0"))
        }
    }

    /// A number `≥ 0`.
    pub fn non_negative(&mut self, key: &str, default: f64) -> Result<f64, ParamError> {
        let x = self.f64(key, default)?;
        self.constrain(key, "must be >= 0".into(), None);
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(Self::bad(key, &Value::from(x), "must be >= 0"))
        }
    }

    /// A number in `[lo, hi]` (the error states the range).
    pub fn in_range(
        &mut self,
        key: &str,
        default: f64,
        lo: f64,
        hi: f64,
    ) -> Result<f64, ParamError> {
        let x = self.f64(key, default)?;
        self.constrain(key, format!("must be in [{lo}, {hi}]"), Some((lo, hi)));
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(Self::bad(
                key,
                &Value::from(x),
                &format!("must be in [{lo}, {hi}]"),
            ))
        }
    }

    /// A number in `(0, hi]` (the error states the range).
    pub fn positive_at_most(
        &mut self,
        key: &str,
        default: f64,
        hi: f64,
    ) -> Result<f64, ParamError> {
        let x = self.f64(key, default)?;
        self.constrain(key, format!("must be in (0, {hi}]"), None);
        if x > 0.0 && x <= hi {
            Ok(x)
        } else {
            Err(Self::bad(
                key,
                &Value::from(x),
                &format!("must be in (0, {hi}]"),
            ))
        }
    }

    /// A string.
    pub fn string(&mut self, key: &str, default: &str) -> Result<String, ParamError> {
        let s = match self.take(key) {
            None => default.to_string(),
            Some(Value::String(s)) => s,
            Some(v) => return Err(Self::bad(key, &v, "expected a string")),
        };
        self.declare(key, ParamValue::String(s.clone()), "", None);
        Ok(s)
    }

    /// An integer in `[lo, hi]` (a float with no fractional part is accepted).
    pub fn integer(
        &mut self,
        key: &str,
        default: i64,
        lo: i64,
        hi: i64,
    ) -> Result<i64, ParamError> {
        let i = match self.take(key) {
            None => default,
            Some(v) => match (v.as_i64(), v.as_f64()) {
                (Some(i), _) => i,
                (None, Some(x)) if x.fract() == 0.0 && x.abs() < 9e15 => x as i64,
                _ => return Err(Self::bad(key, &v, "expected an integer")),
            },
        };
        self.declare(
            key,
            ParamValue::Integer(i),
            &format!("must be in [{lo}, {hi}]"),
            None,
        );
        if (lo..=hi).contains(&i) {
            Ok(i)
        } else {
            Err(Self::bad(
                key,
                &Value::from(i),
                &format!("must be an integer in [{lo}, {hi}]"),
            ))
        }
    }

    /// Every remaining key under one of `prefixes` (`mpc` takes `mpc.*`), as a nested mapping
    /// (the shape of a scenario file).
    pub fn take_tree(&mut self, prefixes: &[&str]) -> Value {
        let keys: Vec<String> = self
            .values
            .keys()
            .filter(|k| {
                prefixes
                    .iter()
                    .any(|p| k.as_str() == *p || k.starts_with(&format!("{p}.")))
            })
            .cloned()
            .collect();
        let mut root = Mapping::new();
        for k in keys {
            let (v, _) = self.values.remove(&k).unwrap();
            let parts: Vec<&str> = k.split('.').collect();
            let mut m = &mut root;
            for p in &parts[..parts.len() - 1] {
                let e = m
                    .entry(Value::String(p.to_string()))
                    .or_insert_with(|| Value::Mapping(Mapping::new()));
                if !e.is_mapping() {
                    *e = Value::Mapping(Mapping::new());
                }
                m = e.as_mapping_mut().unwrap();
            }
            m.insert(Value::String(parts[parts.len() - 1].to_string()), v);
        }
        self.known.extend(prefixes.iter().map(|p| format!("{p}.*")));
        Value::Mapping(root)
    }

    /// Fails on the first key of the node's own sections (or `-p`) that nothing consumed.
    /// Unconsumed keys from `/**` sections are meant for other nodes: they are returned (to be
    /// logged), as ROS ignores undeclared parameters.
    pub fn finish(self) -> Result<Vec<String>, ParamError> {
        let mut ignored = Vec::new();
        for (key, (_, source)) in self.values {
            if self.wildcard.contains(&key) {
                ignored.push(key);
                continue;
            }
            return Err(ParamError::Unknown {
                key: format!("{key} (from {source})"),
                node: self.node,
                known: self.known.join(", "),
            });
        }
        Ok(ignored)
    }
}

/// Parameters every node reads.
#[derive(Debug, Clone, PartialEq)]
pub struct CommonParams {
    /// Follow `/clock`.
    pub use_sim_time: bool,
    /// Frame of positions in and out (`map`).
    pub frame_id: String,
    /// Scenario YAML for terrain and model parameters; empty = the embedded default.
    pub scenario: String,
    /// GeoTIFF DEM replacing the scenario's terrain; empty = keep.
    pub dem: String,
    /// Directory for relative DEM names in the scenario; empty = the default lookup.
    pub data_dir: String,
}

/// Model sections a params file may override (same keys as a scenario file).
pub const MODEL_SECTIONS: &[&str] = &[
    "uav",
    "radar",
    "rcs",
    "los_clearance_m",
    "planner",
    "mpc",
    "sim",
];

impl CommonParams {
    /// Reads the common keys.
    pub fn read(p: &mut ParamSet) -> Result<CommonParams, ParamError> {
        Ok(CommonParams {
            use_sim_time: p.bool("use_sim_time", false)?,
            frame_id: p.string("frame_id", "map")?,
            scenario: p.string("scenario", "")?,
            dem: p.string("dem", "")?,
            data_dir: p.string("data_dir", "")?,
        })
    }

    /// Loads the model: the scenario (or the embedded default) with `overrides` (the tree of
    /// [`MODEL_SECTIONS`] keys) merged in and `dem` replacing its terrain, validated.
    pub fn load_model(&self, overrides: Value) -> Result<Scenario, ParamError> {
        self.load_model_declared(overrides).map(|(m, _)| m)
    }

    /// As [`CommonParams::load_model`], also returning the effective model sections (every
    /// default filled in) that the node declares as read-only parameters.
    pub fn load_model_declared(&self, overrides: Value) -> Result<(Scenario, Value), ParamError> {
        let (text, source) = if self.scenario.is_empty() {
            (
                DEFAULT_SCENARIO_YAML.to_string(),
                "<embedded default>".to_string(),
            )
        } else {
            let t = std::fs::read_to_string(&self.scenario).map_err(|e| ParamError::Value {
                key: "scenario".into(),
                value: self.scenario.clone(),
                message: e.to_string(),
            })?;
            (t, self.scenario.clone())
        };
        let mut doc: Value = serde_norway::from_str(&text).map_err(|e| ConfigError::Parse {
            source_name: source.clone(),
            message: e.to_string(),
        })?;
        merge(&mut doc, overrides);
        let merged = serde_norway::to_string(&doc).map_err(|e| ConfigError::Parse {
            source_name: source.clone(),
            message: e.to_string(),
        })?;
        let data_dir = (!self.data_dir.is_empty()).then(|| PathBuf::from(&self.data_dir));
        let dem = (!self.dem.is_empty()).then(|| {
            let p = PathBuf::from(&self.dem);
            if p.is_relative() && p.exists() {
                std::env::current_dir().map(|d| d.join(&p)).unwrap_or(p)
            } else {
                p
            }
        });
        if let Some(d) = &dem
            && d.is_absolute()
            && !d.exists()
        {
            return Err(ParamError::Value {
                key: "dem".into(),
                value: self.dem.clone(),
                message: "file not found".into(),
            });
        }
        let name = format!("{source} + parameters");
        let model = Scenario::from_yaml(
            &merged,
            &name,
            data_dir.as_deref(),
            dem.as_deref().map(Path::new),
        )?;
        Ok((
            model,
            Scenario::effective_model_sections(&merged, &name, MODEL_SECTIONS)?,
        ))
    }
}

/// Reads one node: its own keys with `read_node`, then the model (`common`'s scenario with the
/// model sections of `p` merged in); every parameter read is declared in the returned table,
/// `dynamic` ones settable at run time. Unknown keys of the node's own sections are errors.
pub fn read_node_and_model<T>(
    mut p: ParamSet,
    read_node: impl FnOnce(&mut ParamSet) -> Result<T, ParamError>,
    common: impl Fn(&T) -> &CommonParams,
    dynamic: &[&str],
) -> Result<(T, Scenario, super::node_params::ParamTable), ParamError> {
    let out = read_node(&mut p)?;
    let decls = p.declarations();
    let (model, tree) = common(&out).load_model_declared(p.take_tree(MODEL_SECTIONS))?;
    for k in p.finish()? {
        log::debug!("parameter {k} (from a /** section) is not used by this node");
    }
    let mut table = super::node_params::ParamTable::new(decls);
    table.declare_model(&tree);
    table.make_dynamic(dynamic);
    Ok((out, model, table))
}

fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Mapping(b), Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str, over: &[(&str, &str)]) -> Result<ParamSet, ParamError> {
        let over: Vec<(String, String)> = over
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        ParamSet::from_texts(
            "mpc_node",
            "/uav1",
            &[("p.yaml".to_string(), text.to_string())],
            &over,
        )
    }

    #[test]
    fn wildcard_then_node_then_overrides() {
        let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    frame_id: world\n\
                    /uav1/mpc_node:\n  ros__parameters:\n    frame_id: map\n    mpc:\n      weights:\n        risk: 2.5\n\
                    global_planner_node:\n  ros__parameters:\n    replan_deviation_m: 5\n";
        let mut p = set(text, &[("control_period_s", "2.0")]).unwrap();
        let c = CommonParams::read(&mut p).unwrap();
        assert!(c.use_sim_time);
        assert_eq!(c.frame_id, "map");
        assert_eq!(p.positive("control_period_s", 3.0).unwrap(), 2.0);
        let tree = p.take_tree(MODEL_SECTIONS);
        assert_eq!(tree["mpc"]["weights"]["risk"].as_f64(), Some(2.5));
        p.finish().unwrap();
    }

    #[test]
    fn node_parameters_have_bounded_ranges() {
        let mut p = set(
            "mpc_node:\n  ros__parameters:\n    control_period_s: 1.0e9\n    startup_wait_s: 601\n    loiter_turn_fraction: 0.5\n",
            &[],
        )
        .unwrap();
        let e = p
            .positive_at_most("control_period_s", 3.0, 60.0)
            .unwrap_err();
        assert!(
            e.to_string().contains("(0, 60]") && e.to_string().contains("1000000000"),
            "{e}"
        );
        let e = p.in_range("startup_wait_s", 5.0, 0.0, 600.0).unwrap_err();
        assert!(
            e.to_string().contains("[0, 600]") && e.to_string().contains("601"),
            "{e}"
        );
        assert_eq!(
            p.positive_at_most("loiter_turn_fraction", 0.5, 1.0)
                .unwrap(),
            0.5
        );
        // Absent keys take their defaults.
        assert_eq!(
            p.in_range("replan_deviation_m", 1000.0, 0.0, 1e6).unwrap(),
            1000.0
        );
    }

    #[test]
    fn errors_name_key_and_value() {
        let text =
            "mpc_node:\n  ros__parameters:\n    control_period_s: -1\n    contrl_period_s: 3\n";
        let mut p = set(text, &[]).unwrap();
        let e = p.positive("control_period_s", 3.0).unwrap_err();
        assert!(
            e.to_string().contains("control_period_s") && e.to_string().contains("-1"),
            "{e}"
        );
        let e = p.finish().unwrap_err();
        assert!(e.to_string().contains("contrl_period_s"), "{e}");
        // A key for another node under /** is ignored, not an error.
        let p = set("/**:\n  ros__parameters:\n    replan_deviation_m: 5\n", &[]).unwrap();
        assert_eq!(p.finish().unwrap(), vec!["replan_deviation_m".to_string()]);
        let e = set("mpc_node:\n  parameters:\n    a: 1\n", &[]).unwrap_err();
        assert!(e.to_string().contains("mpc_node.parameters"), "{e}");
        let mut p = set("mpc_node:\n  ros__parameters:\n    use_sim_time: 1\n", &[]).unwrap();
        let e = CommonParams::read(&mut p).unwrap_err();
        assert!(e.to_string().contains("use_sim_time"), "{e}");
        let mut p = set(
            "mpc_node:\n  ros__parameters:\n    state_timeout_s: .nan\n",
            &[],
        )
        .unwrap();
        assert!(p.f64("state_timeout_s", 1.0).is_err());
    }

    #[test]
    fn model_overrides_are_validated_by_the_scenario_rules() {
        let text = "mpc_node:\n  ros__parameters:\n    mpc:\n      dt_s: 2.0\n    uav:\n      speed_kmh: 400.0\n";
        let mut p = set(text, &[]).unwrap();
        let c = CommonParams::read(&mut p).unwrap();
        let sc = c.load_model(p.take_tree(MODEL_SECTIONS)).unwrap();
        assert_eq!(sc.mpc.dt_s, 2.0);
        assert!((sc.limits.speed_mps - 400.0 / 3.6).abs() < 1e-12);
        let mut p = set(
            "mpc_node:\n  ros__parameters:\n    mpc:\n      dt_z: 2.0\n",
            &[],
        )
        .unwrap();
        let c = CommonParams::read(&mut p).unwrap();
        let e = c.load_model(p.take_tree(MODEL_SECTIONS)).unwrap_err();
        assert!(e.to_string().contains("dt_z"), "{e}");
        let mut p = set(
            "mpc_node:\n  ros__parameters:\n    uav:\n      speed_kmh: -5\n",
            &[],
        )
        .unwrap();
        let c = CommonParams::read(&mut p).unwrap();
        let e = c.load_model(p.take_tree(MODEL_SECTIONS)).unwrap_err();
        assert!(
            e.to_string().contains("uav.speed_kmh") && e.to_string().contains("-5"),
            "{e}"
        );
    }
}
