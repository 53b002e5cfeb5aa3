//! A node's ROS 2 parameters as `ros2 param list / get / describe / set` see them, without a ROS
//! client library: every parameter the node reads is declared with its effective value (the
//! default when no file gave one), its constraint and whether it may change at run time.
//! [`ParamTable`] answers `rcl_interfaces`' six parameter services with rclcpp's semantics; the
//! binaries serve it (`~/list_parameters`, …) and publish `/parameter_events`.
//!
//! Run-time changes: a set is refused for an undeclared name, a read-only parameter, a value of
//! another type (an integer is accepted for a floating-point parameter, as a user typing
//! `ros2 param set … 5` expects) or `NOT_SET`; a value that passes is then checked by the node's
//! own rules (the same as at start-up, e.g. [`crate::ros::planner_core::PlannerNodeParams::apply_changes`])
//! before anything changes.

use std::collections::BTreeMap;

use serde_norway::Value;

/// A parameter value (`rcl_interfaces/msg/ParameterValue`; byte arrays are not used).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `PARAMETER_NOT_SET` (a model key whose value is `null`, e.g. an absent option).
    NotSet,
    /// `PARAMETER_BOOL`.
    Bool(bool),
    /// `PARAMETER_INTEGER`.
    Integer(i64),
    /// `PARAMETER_DOUBLE`.
    Double(f64),
    /// `PARAMETER_STRING`.
    String(String),
    /// `PARAMETER_BOOL_ARRAY`.
    BoolArray(Vec<bool>),
    /// `PARAMETER_INTEGER_ARRAY`.
    IntegerArray(Vec<i64>),
    /// `PARAMETER_DOUBLE_ARRAY`.
    DoubleArray(Vec<f64>),
    /// `PARAMETER_STRING_ARRAY`.
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The `rcl_interfaces/msg/ParameterType` code.
    pub fn type_code(&self) -> u8 {
        match self {
            ParamValue::NotSet => 0,
            ParamValue::Bool(_) => 1,
            ParamValue::Integer(_) => 2,
            ParamValue::Double(_) => 3,
            ParamValue::String(_) => 4,
            ParamValue::BoolArray(_) => 6,
            ParamValue::IntegerArray(_) => 7,
            ParamValue::DoubleArray(_) => 8,
            ParamValue::StringArray(_) => 9,
        }
    }

    /// The type's name as `ros2 param describe` prints it.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::NotSet => "not set",
            ParamValue::Bool(_) => "boolean",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "boolean array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    /// A YAML value read from a params or scenario file: scalars as themselves, sequences of
    /// one scalar type as arrays, anything else (maps in lists, mixed lists, tagged enums) as
    /// its YAML text.
    pub fn from_yaml(v: &Value) -> ParamValue {
        fn text(v: &Value) -> ParamValue {
            ParamValue::String(
                serde_norway::to_string(v)
                    .map(|s| s.trim().to_string())
                    .unwrap_or_default(),
            )
        }
        match v {
            Value::Null => ParamValue::NotSet,
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Number(n) => match n.as_i64() {
                Some(i) if !n.is_f64() => ParamValue::Integer(i),
                _ => ParamValue::Double(n.as_f64().unwrap_or(f64::NAN)),
            },
            Value::String(s) => ParamValue::String(s.clone()),
            Value::Sequence(items) => {
                if items.iter().all(Value::is_bool) && !items.is_empty() {
                    ParamValue::BoolArray(items.iter().filter_map(Value::as_bool).collect())
                } else if items.iter().all(|i| i.is_i64() && !i.is_f64()) && !items.is_empty() {
                    ParamValue::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
                } else if items.iter().all(Value::is_number) && !items.is_empty() {
                    ParamValue::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
                } else if items.iter().all(Value::is_string) {
                    ParamValue::StringArray(
                        items
                            .iter()
                            .filter_map(|i| i.as_str().map(str::to_string))
                            .collect(),
                    )
                } else {
                    text(v)
                }
            }
            other => text(other),
        }
    }

    /// The value as YAML (a `-p name:=VALUE` override reads it back unchanged).
    pub fn to_yaml(&self) -> String {
        let v = match self {
            ParamValue::NotSet => Value::Null,
            ParamValue::Bool(b) => Value::Bool(*b),
            ParamValue::Integer(i) => Value::from(*i),
            ParamValue::Double(x) => Value::from(*x),
            ParamValue::String(s) => Value::String(s.clone()),
            ParamValue::BoolArray(a) => {
                Value::Sequence(a.iter().map(|b| Value::Bool(*b)).collect())
            }
            ParamValue::IntegerArray(a) => {
                Value::Sequence(a.iter().map(|i| Value::from(*i)).collect())
            }
            ParamValue::DoubleArray(a) => {
                Value::Sequence(a.iter().map(|x| Value::from(*x)).collect())
            }
            ParamValue::StringArray(a) => {
                Value::Sequence(a.iter().map(|s| Value::String(s.clone())).collect())
            }
        };
        serde_norway::to_string(&v)
            .map(|s| s.trim().to_string())
            .unwrap_or_default()
    }
}

/// One declared parameter (`rcl_interfaces/msg/ParameterDescriptor` plus its value).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDecl {
    /// Dotted name (`mpc.weights.risk`).
    pub name: String,
    /// Current value.
    pub value: ParamValue,
    /// What it is (from `config/params.yaml`'s comments for node keys).
    pub description: String,
    /// The rule a value must satisfy, in words (`must be in (0, 60]`).
    pub constraints: String,
    /// Fixed after start-up.
    pub read_only: bool,
    /// Closed range `[from, to]` of a numeric parameter, when the rule is one.
    pub range: Option<(f64, f64)>,
}

impl ParamDecl {
    /// A read-only declaration with no description or constraint.
    pub fn new(name: &str, value: ParamValue) -> Self {
        ParamDecl {
            name: name.to_string(),
            value,
            description: String::new(),
            constraints: String::new(),
            read_only: true,
            range: None,
        }
    }
}

/// The parameters of one node.
#[derive(Debug, Clone, Default)]
pub struct ParamTable {
    decls: BTreeMap<String, ParamDecl>,
    model: std::collections::BTreeSet<String>,
}

/// Node-level descriptions: the comments of the shipped `config/params.yaml`, the one place
/// they are written.
const PARAMS_YAML: &str = include_str!("../../config/params.yaml");

fn description_of(name: &str) -> Option<String> {
    PARAMS_YAML.lines().find_map(|l| {
        let t = l.trim_start();
        let (key, rest) = t.split_once(':')?;
        if key != name || l.len() == t.len() {
            return None;
        }
        let (_, comment) = rest.split_once(" # ")?;
        Some(comment.trim().to_string())
    })
}

impl ParamTable {
    /// A table of the node-level `decls` (descriptions filled in from `config/params.yaml`).
    pub fn new(decls: Vec<ParamDecl>) -> Self {
        let mut t = ParamTable::default();
        for mut d in decls {
            if d.description.is_empty() {
                d.description = description_of(&d.name).unwrap_or_default();
            }
            t.decls.insert(d.name.clone(), d);
        }
        t
    }

    /// Declares the model keys of `tree` (the effective `uav`, `radar`, … sections, see
    /// [`crate::sim::Scenario::effective_model_sections`]), read-only.
    pub fn declare_model(&mut self, tree: &Value) {
        fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, ParamValue)>) {
            match v {
                Value::Mapping(m) if !m.is_empty() => {
                    for (k, val) in m {
                        let k = k.as_str().map(str::to_string).unwrap_or_else(|| {
                            serde_norway::to_string(k)
                                .unwrap_or_default()
                                .trim()
                                .to_string()
                        });
                        let name = if prefix.is_empty() {
                            k
                        } else {
                            format!("{prefix}.{k}")
                        };
                        walk(&name, val, out);
                    }
                }
                other => out.push((prefix.to_string(), ParamValue::from_yaml(other))),
            }
        }
        let mut leaves = Vec::new();
        walk("", tree, &mut leaves);
        for (name, value) in leaves {
            let mut d = ParamDecl::new(&name, value);
            d.description = format!("model parameter: scenario key `{name}` (docs/MODEL.md)");
            self.model.insert(name.clone());
            self.decls.insert(name, d);
        }
    }

    /// Marks `names` (exact, or `prefix.*` for every key under a prefix) as settable at run
    /// time. Every pattern must match a declared parameter.
    pub fn make_dynamic(&mut self, names: &[&str]) {
        for pat in names {
            let mut hit = false;
            for (n, d) in self.decls.iter_mut() {
                let m = match pat.strip_suffix(".*") {
                    Some(p) => n.starts_with(&format!("{p}.")),
                    None => n == pat,
                };
                if m {
                    d.read_only = false;
                    hit = true;
                }
            }
            debug_assert!(hit, "dynamic parameter {pat} is not declared");
        }
    }

    /// Replaces a declaration's value (and constraint text) after the node adjusted it.
    pub fn override_value(&mut self, name: &str, value: ParamValue, note: &str) {
        if let Some(d) = self.decls.get_mut(name) {
            d.value = value;
            if !note.is_empty() {
                d.constraints = note.to_string();
            }
        }
    }

    /// The declaration of `name`.
    pub fn get(&self, name: &str) -> Option<&ParamDecl> {
        self.decls.get(name)
    }

    /// `ListParameters` with rclcpp's semantics: with no `prefixes`, names with fewer than
    /// `depth` dots (`depth` 0 = all); otherwise names equal to a prefix or under `prefix.`
    /// within `depth` further levels. Returns `(names, prefixes)`, the prefixes being the
    /// distinct namespaces of the listed names.
    pub fn list(&self, prefixes: &[String], depth: u64) -> (Vec<String>, Vec<String>) {
        let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
        let mut names = Vec::new();
        let mut spaces: Vec<String> = Vec::new();
        for name in self.decls.keys() {
            let all = prefixes.is_empty() && within(name);
            let under = prefixes.iter().any(|p| {
                name == p
                    || name
                        .strip_prefix(p.as_str())
                        .and_then(|r| r.strip_prefix('.'))
                        .is_some_and(|r| within(&format!(".{r}")))
            });
            if all || under {
                names.push(name.clone());
                if let Some((ns, _)) = name.rsplit_once('.')
                    && !spaces.iter().any(|s| s == ns)
                {
                    spaces.push(ns.to_string());
                }
            }
        }
        (names, spaces)
    }

    /// The generic rules of a set (undeclared, read-only, type, `NOT_SET`); the value to
    /// store (an integer for a double parameter becomes a double) or the reason.
    pub fn check(&self, name: &str, value: &ParamValue) -> Result<ParamValue, String> {
        let Some(d) = self.decls.get(name) else {
            return Err(format!("parameter '{name}' is not declared by this node"));
        };
        if d.read_only {
            return Err(format!(
                "parameter '{name}' is read-only (fixed at start-up; set it in the params file)"
            ));
        }
        let v = match (&d.value, value) {
            (ParamValue::Double(_), ParamValue::Integer(i)) => ParamValue::Double(*i as f64),
            (_, ParamValue::NotSet) => {
                return Err(format!("parameter '{name}' cannot be undeclared"));
            }
            (a, b) if a.type_code() == b.type_code() => b.clone(),
            (a, b) => {
                return Err(format!(
                    "parameter '{name}' is of type {}, not {} ({})",
                    a.type_name(),
                    b.type_name(),
                    b.to_yaml()
                ));
            }
        };
        if let ParamValue::Double(x) = &v {
            if !x.is_finite() {
                return Err(format!("parameter '{name}' = {x}: must be finite"));
            }
            if let Some((lo, hi)) = d.range
                && !(*x >= lo && *x <= hi)
            {
                return Err(format!("parameter '{name}' = {x}: must be in [{lo}, {hi}]"));
            }
        }
        Ok(v)
    }

    /// Stores checked values.
    pub fn commit(&mut self, changes: &[(String, ParamValue)]) {
        for (n, v) in changes {
            if let Some(d) = self.decls.get_mut(n) {
                d.value = v.clone();
            }
        }
    }

    /// The node-level (not model) parameters as `name:=value` overrides, with `changes`
    /// applied: read back by the node's reader they re-validate a change by the start-up
    /// rules.
    pub fn node_overrides(&self, changes: &[(String, ParamValue)]) -> Vec<(String, String)> {
        self.decls
            .values()
            .filter(|d| !self.model.contains(&d.name) && d.value != ParamValue::NotSet)
            .map(|d| {
                let v = changes
                    .iter()
                    .rev()
                    .find(|(n, _)| *n == d.name)
                    .map(|(_, v)| v)
                    .unwrap_or(&d.value);
                (d.name.clone(), v.to_yaml())
            })
            .collect()
    }
}

/// Re-reads the node-level parameters of `table` with `changes` applied, by the node's own
/// start-up reader `read`: a change is validated by exactly the rules a params file is.
pub fn reread<T>(
    table: &ParamTable,
    changes: &[(String, ParamValue)],
    read: impl FnOnce(&mut super::params::ParamSet) -> Result<T, super::params::ParamError>,
) -> Result<T, String> {
    let over = table.node_overrides(changes);
    let mut p =
        super::params::ParamSet::from_texts("node", "/", &[], &over).map_err(|e| e.to_string())?;
    read(&mut p).map_err(|e| e.to_string())
}

/// `SetParameters`: each change on its own — checked by the table's rules, then by `apply`
/// (the node's; it changes the node only on `Ok`), then stored. One result per change.
pub fn set_each(
    table: &mut ParamTable,
    changes: &[(String, ParamValue)],
    mut apply: impl FnMut(&ParamTable, &[(String, ParamValue)]) -> Result<(), String>,
) -> Vec<Result<(), String>> {
    changes
        .iter()
        .map(|(n, v)| {
            let one = vec![(n.clone(), table.check(n, v)?)];
            apply(table, &one)?;
            table.commit(&one);
            Ok(())
        })
        .collect()
}

/// `SetParametersAtomically`: every change checked, then applied together or not at all.
pub fn set_atomically(
    table: &mut ParamTable,
    changes: &[(String, ParamValue)],
    apply: impl FnOnce(&ParamTable, &[(String, ParamValue)]) -> Result<(), String>,
) -> Result<(), String> {
    let checked = changes
        .iter()
        .map(|(n, v)| Ok((n.clone(), table.check(n, v)?)))
        .collect::<Result<Vec<_>, String>>()?;
    apply(table, &checked)?;
    table.commit(&checked);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> ParamTable {
        let mut a = ParamDecl::new("state_timeout_s", ParamValue::Double(1.0));
        a.range = Some((0.0, 10.0));
        let b = ParamDecl::new("frame_id", ParamValue::String("map".into()));
        let mut t = ParamTable::new(vec![a, b]);
        t.declare_model(
            &serde_norway::from_str::<Value>(
                "mpc:\n  weights:\n    risk: 1.0\n  n1: 3\n  lst: [1, 2]\nrcs:\n  x: null\n",
            )
            .unwrap(),
        );
        t.make_dynamic(&["state_timeout_s", "mpc.weights.*"]);
        t
    }

    #[test]
    fn lists_like_rclcpp() {
        let t = table();
        let (names, prefixes) = t.list(&[], 0);
        assert_eq!(
            names,
            vec![
                "frame_id",
                "mpc.lst",
                "mpc.n1",
                "mpc.weights.risk",
                "rcs.x",
                "state_timeout_s"
            ]
        );
        assert_eq!(prefixes, vec!["mpc", "mpc.weights", "rcs"]);
        let (names, _) = t.list(&[], 1);
        assert_eq!(names, vec!["frame_id", "state_timeout_s"]);
        // rclcpp counts the separator after the prefix: depth 2 = one level under `mpc`.
        let (names, _) = t.list(&["mpc".into()], 2);
        assert_eq!(names, vec!["mpc.lst", "mpc.n1"]);
        assert!(t.list(&["mpc".into()], 1).0.is_empty());
        assert_eq!(
            t.get("mpc.lst").unwrap().value,
            ParamValue::IntegerArray(vec![1, 2])
        );
        assert_eq!(t.get("rcs.x").unwrap().value, ParamValue::NotSet);
        // Descriptions of node keys come from config/params.yaml.
        assert!(
            t.get("frame_id").unwrap().description.contains("frame"),
            "{:?}",
            t.get("frame_id")
        );
    }

    #[test]
    fn set_rules() {
        let t = table();
        assert_eq!(
            t.check("state_timeout_s", &ParamValue::Integer(2)),
            Ok(ParamValue::Double(2.0))
        );
        let e = t
            .check("state_timeout_s", &ParamValue::Double(11.0))
            .unwrap_err();
        assert!(e.contains("[0, 10]") && e.contains("11"), "{e}");
        let e = t
            .check("state_timeout_s", &ParamValue::String("x".into()))
            .unwrap_err();
        assert!(e.contains("double") && e.contains("string"), "{e}");
        let e = t
            .check("frame_id", &ParamValue::String("odom".into()))
            .unwrap_err();
        assert!(e.contains("read-only"), "{e}");
        let e = t.check("nope", &ParamValue::Bool(true)).unwrap_err();
        assert!(e.contains("not declared"), "{e}");
        assert!(
            t.check("mpc.weights.risk", &ParamValue::Double(2.0))
                .is_ok()
        );
        assert!(t.check("mpc.n1", &ParamValue::Integer(2)).is_err());
        let e = t
            .check("mpc.weights.risk", &ParamValue::NotSet)
            .unwrap_err();
        assert!(e.contains("undeclared"), "{e}");
    }

    #[test]
    fn overrides_round_trip() {
        let mut t = table();
        let over = t.node_overrides(&[("state_timeout_s".into(), ParamValue::Double(2.5))]);
        assert_eq!(
            over,
            vec![
                ("frame_id".to_string(), "map".to_string()),
                ("state_timeout_s".to_string(), "2.5".to_string())
            ]
        );
        t.commit(&[("state_timeout_s".into(), ParamValue::Double(2.5))]);
        assert_eq!(
            t.get("state_timeout_s").unwrap().value,
            ParamValue::Double(2.5)
        );
        for v in [
            ParamValue::Double(1e-5),
            ParamValue::Integer(-3),
            ParamValue::String("1.0".into()),
            ParamValue::Bool(false),
            ParamValue::DoubleArray(vec![0.5, 2.0]),
        ] {
            let back: Value = serde_norway::from_str(&v.to_yaml()).unwrap();
            assert_eq!(ParamValue::from_yaml(&back), v, "{}", v.to_yaml());
        }
    }
}
