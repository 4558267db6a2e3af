//! Typed node parameters backed by ROS 2 parameters.
//!
//! A node's parameters are one serde struct ([`NodeParams`]). Its default value is flattened
//! into ROS parameters (nested structs become dotted names, `a.b`), overridden by
//! `--params-file` YAML (`node_name: ros__parameters:`, fully-qualified names and the `/**` and
//! `/*` wildcards) and `-p name:=value` in command-line order, deserialised back into the
//! struct (unknown names and wrong types are errors) and validated. The same names are
//! declared to ros2-client's parameter services, so `ros2 param list/get/set` shows exactly the
//! struct.
//!
//! Parameters may be scalars, arrays of scalars or nested structs; a struct field of another
//! shape is a programming error reported at start-up.

use ros2_client::ParameterValue;
use serde::{Serialize, de::DeserializeOwned};
use serde_json::Value as Json;
use std::collections::BTreeMap;
use std::path::Path;

/// A node's typed parameters.
///
/// The struct's JSON schema (`#[derive(schemars::JsonSchema)]`) gives `ros2 param describe` each
/// parameter's description: the doc comment of its field.
pub trait NodeParams:
    Serialize + DeserializeOwned + schemars::JsonSchema + Default + Clone + Send + Sync + 'static
{
    /// Checks ranges and consistency. The error names the parameter, its value and the allowed
    /// range, e.g. `"frame_rate_hz = -1: must be in (0, 1000]"`.
    fn validate(&self) -> Result<(), String>;

    /// Checks what the parameters name outside the node (the files it loads at start-up: a
    /// scenario, a URDF, a model library), before the node joins the ROS graph: an error is one
    /// line on stderr and exit status 2, as for a bad parameter value. Default: nothing to check.
    fn check_resources(&self) -> Result<(), String> {
        Ok(())
    }

    /// Names of the parameters the node can change while running (`ros2 param set`). All others
    /// are refused with a reason.
    fn dynamic_parameters() -> &'static [&'static str] {
        &[]
    }
}

/// A problem with the parameters given on the command line or in a file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The parameters file could not be read.
    #[error("cannot read parameters file {path}: {reason}")]
    FileRead {
        /// File.
        path: String,
        /// OS error.
        reason: String,
    },
    /// The parameters file is not valid YAML of the ROS shape.
    #[error("parameters file {path}: {reason}")]
    FileFormat {
        /// File.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter the node does not have.
    #[error("unknown parameter '{name}' for node {node} (from {source_desc})")]
    Unknown {
        /// Name.
        name: String,
        /// Node.
        node: String,
        /// Where it came from.
        source_desc: String,
    },
    /// A value of the wrong type.
    #[error("parameter '{name}' = {value}: expected {expected} (from {source_desc})")]
    WrongType {
        /// Name.
        name: String,
        /// The value as given.
        value: String,
        /// The type the parameter has.
        expected: String,
        /// Where it came from.
        source_desc: String,
    },
    /// The struct's own validation failed.
    #[error("invalid parameter {0}")]
    Invalid(String),
    /// The struct cannot be represented as ROS parameters (a programming error).
    #[error("parameter struct cannot be expressed as ROS parameters: {0}")]
    Unrepresentable(String),
}

/// Flattened parameters, sorted by name.
pub type ParamMap = BTreeMap<String, ParameterValue>;

fn json_to_param(name: &str, v: &Json) -> Result<ParameterValue, ParamError> {
    let unrep = |why: &str| ParamError::Unrepresentable(format!("'{name}': {why}"));
    Ok(match v {
        Json::Bool(b) => ParameterValue::Boolean(*b),
        Json::Number(n) => match n.as_i64() {
            Some(i) if !n.is_f64() => ParameterValue::Integer(i),
            _ => ParameterValue::Double(n.as_f64().ok_or_else(|| unrep("number out of range"))?),
        },
        Json::String(s) => ParameterValue::String(s.clone()),
        Json::Array(items) => {
            if items.iter().all(Json::is_boolean) && !items.is_empty() {
                ParameterValue::BooleanArray(items.iter().filter_map(Json::as_bool).collect())
            } else if items.iter().all(|x| x.is_i64() || x.is_u64()) && !items.is_empty() {
                ParameterValue::IntegerArray(items.iter().filter_map(Json::as_i64).collect())
            } else if items.iter().all(Json::is_number) && !items.is_empty() {
                ParameterValue::DoubleArray(items.iter().filter_map(Json::as_f64).collect())
            } else if items.iter().all(Json::is_string) {
                // Also the (untyped) empty array.
                ParameterValue::StringArray(
                    items
                        .iter()
                        .filter_map(|s| s.as_str().map(String::from))
                        .collect(),
                )
            } else {
                return Err(unrep("arrays must hold scalars of one type"));
            }
        }
        Json::Null => return Err(unrep("optional (null) values are not ROS parameters")),
        Json::Object(_) => return Err(unrep("nested object in an array")),
    })
}

fn flatten_json(prefix: &str, v: &Json, out: &mut ParamMap) -> Result<(), ParamError> {
    match v {
        Json::Object(map) => {
            for (k, child) in map {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_json(&name, child, out)?;
            }
            Ok(())
        }
        _ => {
            out.insert(prefix.to_string(), json_to_param(prefix, v)?);
            Ok(())
        }
    }
}

/// Flattens a parameter struct into ROS parameters.
pub fn flatten<P: Serialize>(params: &P) -> Result<ParamMap, ParamError> {
    let json =
        serde_json::to_value(params).map_err(|e| ParamError::Unrepresentable(e.to_string()))?;
    if !json.is_object() {
        return Err(ParamError::Unrepresentable(
            "the parameters must be a struct".into(),
        ));
    }
    let mut out = ParamMap::new();
    flatten_json("", &json, &mut out)?;
    Ok(out)
}

fn param_to_json(v: &ParameterValue) -> Json {
    match v {
        ParameterValue::NotSet => Json::Null,
        ParameterValue::Boolean(b) => Json::Bool(*b),
        ParameterValue::Integer(i) => Json::from(*i),
        ParameterValue::Double(d) => serde_json::Number::from_f64(*d)
            .map(Json::Number)
            .unwrap_or(Json::Null),
        ParameterValue::String(s) => Json::String(s.clone()),
        ParameterValue::ByteArray(b) => Json::Array(b.iter().map(|x| Json::from(*x)).collect()),
        ParameterValue::BooleanArray(b) => Json::Array(b.iter().map(|x| Json::Bool(*x)).collect()),
        ParameterValue::IntegerArray(a) => Json::Array(a.iter().map(|x| Json::from(*x)).collect()),
        ParameterValue::DoubleArray(a) => Json::Array(
            a.iter()
                .map(|x| {
                    serde_json::Number::from_f64(*x)
                        .map(Json::Number)
                        .unwrap_or(Json::Null)
                })
                .collect(),
        ),
        ParameterValue::StringArray(a) => {
            Json::Array(a.iter().map(|x| Json::String(x.clone())).collect())
        }
    }
}

/// Rebuilds the typed struct from flattened parameters and validates it. An error names the
/// parameter: a non-finite double (which the struct's JSON form cannot hold), or the first
/// parameter that the struct refuses on its own (the others at their defaults), e.g. `-1` for
/// an unsigned integer.
pub fn unflatten<P: NodeParams>(map: &ParamMap) -> Result<P, ParamError> {
    for (name, v) in map {
        let finite = match v {
            ParameterValue::Double(d) => d.is_finite(),
            ParameterValue::DoubleArray(a) => a.iter().all(|d| d.is_finite()),
            _ => true,
        };
        if !finite {
            return Err(ParamError::Invalid(format!(
                "{name} = {}: must be finite",
                display_value(v)
            )));
        }
    }
    build::<P>(map)
        .map_err(|e| {
            // Which parameter: the first one that fails alone.
            let culprit = flatten(&P::default()).ok().and_then(|defaults| {
                map.iter().find(|(name, v)| {
                    let mut alone = defaults.clone();
                    alone.insert((*name).clone(), (*v).clone());
                    build::<P>(&alone).is_err()
                })
            });
            match culprit {
                Some((name, v)) => {
                    ParamError::Invalid(format!("{name} = {}: {e}", display_value(v)))
                }
                None => ParamError::Invalid(e.to_string()),
            }
        })
        .and_then(|p| {
            p.validate().map_err(ParamError::Invalid)?;
            Ok(p)
        })
}

/// A parameter value as a user writes it (`1.5`, `abc`, `[1, 2]`, `NaN`).
pub fn display_value(v: &ParameterValue) -> String {
    fn list<T: std::fmt::Display>(a: &[T]) -> String {
        let items: Vec<String> = a.iter().map(ToString::to_string).collect();
        format!("[{}]", items.join(", "))
    }
    match v {
        ParameterValue::NotSet => "(not set)".into(),
        ParameterValue::Boolean(b) => b.to_string(),
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Double(d) => format!("{d:?}"),
        ParameterValue::String(s) => format!("'{s}'"),
        ParameterValue::ByteArray(a) => list(a),
        ParameterValue::BooleanArray(a) => list(a),
        ParameterValue::IntegerArray(a) => list(a),
        ParameterValue::DoubleArray(a) => list(a),
        ParameterValue::StringArray(a) => {
            let items: Vec<String> = a.iter().map(|s| format!("'{s}'")).collect();
            format!("[{}]", items.join(", "))
        }
    }
}

/// The struct of the flattened parameters (no validation).
fn build<P: NodeParams>(map: &ParamMap) -> Result<P, ParamError> {
    let mut root = serde_json::Map::new();
    for (name, v) in map {
        let mut node = &mut root;
        let parts: Vec<&str> = name.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            let entry = node
                .entry(part.to_string())
                .or_insert_with(|| Json::Object(serde_json::Map::new()));
            node = match entry {
                Json::Object(m) => m,
                _ => {
                    return Err(ParamError::Unrepresentable(format!(
                        "'{name}' nests under a scalar"
                    )));
                }
            };
        }
        node.insert(parts[parts.len() - 1].to_string(), param_to_json(v));
    }
    serde_json::from_value(Json::Object(root)).map_err(|e| ParamError::Invalid(e.to_string()))
}

/// Human name of a parameter type.
pub fn type_name(v: &ParameterValue) -> &'static str {
    match v {
        ParameterValue::NotSet => "not set",
        ParameterValue::Boolean(_) => "a bool",
        ParameterValue::Integer(_) => "an integer",
        ParameterValue::Double(_) => "a double",
        ParameterValue::String(_) => "a string",
        ParameterValue::ByteArray(_) => "a byte array",
        ParameterValue::BooleanArray(_) => "a bool array",
        ParameterValue::IntegerArray(_) => "an integer array",
        ParameterValue::DoubleArray(_) => "a double array",
        ParameterValue::StringArray(_) => "a string array",
    }
}

/// Brings `given` to the type of `declared`, allowing integer → double (and integer arrays →
/// double arrays) and any array type for an empty declared array. `None` if incompatible.
pub fn coerce(declared: &ParameterValue, given: &ParameterValue) -> Option<ParameterValue> {
    use ParameterValue as V;
    Some(match (declared, given) {
        (V::Double(_), V::Integer(i)) => V::Double(*i as f64),
        // rcl's YAML reads these as booleans (YAML 1.1), serde_yaml as strings (YAML 1.2).
        (V::Boolean(_), V::String(s)) => V::Boolean(rcl_bool(s)?),
        (V::BooleanArray(_), V::StringArray(a)) => {
            V::BooleanArray(a.iter().map(|s| rcl_bool(s)).collect::<Option<_>>()?)
        }
        (V::DoubleArray(_), V::IntegerArray(a)) => {
            V::DoubleArray(a.iter().map(|x| *x as f64).collect())
        }
        (V::StringArray(d), g) if d.is_empty() => match g {
            V::BooleanArray(_) | V::IntegerArray(_) | V::DoubleArray(_) | V::StringArray(_) => {
                g.clone()
            }
            _ => return None,
        },
        (d, g) if std::mem::discriminant(d) == std::mem::discriminant(g) => g.clone(),
        _ => return None,
    })
}

/// The booleans of rcl's parameter YAML beyond `true`/`false`: `yes`/`on` and `no`/`off` in
/// the three spellings rcl takes (`yes`, `Yes`, `YES`).
fn rcl_bool(s: &str) -> Option<bool> {
    match s {
        "yes" | "Yes" | "YES" | "on" | "On" | "ON" | "true" | "True" | "TRUE" => Some(true),
        "no" | "No" | "NO" | "off" | "Off" | "OFF" | "false" | "False" | "FALSE" => Some(false),
        _ => None,
    }
}

/// Parses a YAML scalar or sequence into a parameter value (as rcl parses `-p` values).
pub fn yaml_to_param(v: &serde_yaml_ng::Value) -> Option<ParameterValue> {
    use serde_yaml_ng::Value as Y;
    Some(match v {
        Y::Bool(b) => ParameterValue::Boolean(*b),
        Y::Number(n) => match n.as_i64() {
            Some(i) if !n.is_f64() => ParameterValue::Integer(i),
            _ => ParameterValue::Double(n.as_f64()?),
        },
        Y::String(s) => ParameterValue::String(s.clone()),
        Y::Sequence(items) => {
            let js: Vec<Json> = items
                .iter()
                .map(|i| match yaml_to_param(i)? {
                    ParameterValue::Boolean(b) => Some(Json::Bool(b)),
                    ParameterValue::Integer(x) => Some(Json::from(x)),
                    ParameterValue::Double(x) => serde_json::Number::from_f64(x).map(Json::Number),
                    ParameterValue::String(s) => Some(Json::String(s)),
                    _ => None,
                })
                .collect::<Option<_>>()?;
            json_to_param("", &Json::Array(js)).ok()?
        }
        _ => return None,
    })
}

/// Whether a params-file node key (`/**`, `/*/name`, `/ns/name`, `name`) selects this node.
pub fn node_key_matches(key: &str, node_name: &str, namespace: &str) -> bool {
    if key == node_name {
        return true; // bare name: any namespace
    }
    let fqn = if namespace == "/" {
        format!("/{node_name}")
    } else {
        format!("{namespace}/{node_name}")
    };
    let key = if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{key}")
    };
    glob_tokens(
        &key.split('/').filter(|t| !t.is_empty()).collect::<Vec<_>>(),
        &fqn.split('/').filter(|t| !t.is_empty()).collect::<Vec<_>>(),
    )
}

fn glob_tokens(pattern: &[&str], name: &[&str]) -> bool {
    match pattern.split_first() {
        None => name.is_empty(),
        Some((&"**", rest)) => (0..=name.len()).any(|k| glob_tokens(rest, &name[k..])),
        Some((p, rest)) => match name.split_first() {
            Some((n, nrest)) => (*p == "*" || p == n) && glob_tokens(rest, nrest),
            None => false,
        },
    }
}

/// Reads the parameters a params file gives this node, in file order, each with whether it came
/// from a wildcard section (whose unknown names are ignored, as they may be meant for other
/// nodes).
pub fn read_params_file(
    path: &Path,
    node_name: &str,
    namespace: &str,
) -> Result<Vec<(String, ParameterValue, bool)>, ParamError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ParamError::FileRead {
        path: shown.clone(),
        reason: e.to_string(),
    })?;
    let fmt = |reason: String| ParamError::FileFormat {
        path: shown.clone(),
        reason,
    };
    let doc: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&text).map_err(|e| fmt(e.to_string()))?;
    let top = doc
        .as_mapping()
        .ok_or_else(|| fmt("the top level must map node names to 'ros__parameters'".into()))?;
    let mut out = Vec::new();
    for (key, section) in top {
        let key = key
            .as_str()
            .ok_or_else(|| fmt("node names must be strings".into()))?;
        if !node_key_matches(key, node_name, namespace) {
            continue;
        }
        let wildcard = key.contains('*');
        let params = section
            .as_mapping()
            .and_then(|m| m.get("ros__parameters"))
            .ok_or_else(|| fmt(format!("'{key}' has no 'ros__parameters' mapping")))?;
        flatten_yaml(key, "", params, wildcard, &mut out).map_err(fmt)?;
    }
    Ok(out)
}

fn flatten_yaml(
    key: &str,
    prefix: &str,
    v: &serde_yaml_ng::Value,
    wildcard: bool,
    out: &mut Vec<(String, ParameterValue, bool)>,
) -> Result<(), String> {
    match v {
        serde_yaml_ng::Value::Mapping(m) => {
            for (k, child) in m {
                let k = match k {
                    serde_yaml_ng::Value::String(s) => s.clone(),
                    other => serde_yaml_ng::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                };
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_yaml(key, &name, child, wildcard, out)?;
            }
            Ok(())
        }
        other => {
            let value = yaml_to_param(other).ok_or_else(|| {
                format!("'{key}': parameter '{prefix}' has a value ROS cannot represent")
            })?;
            out.push((prefix.to_string(), value, wildcard));
            Ok(())
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct Inner {
        gain: f64,
        modes: Vec<String>,
    }
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct P {
        rate_hz: f64,
        count: i64,
        frame_id: String,
        enabled: bool,
        weights: Vec<f64>,
        inner: Inner,
        slots: u32,
    }
    impl Default for P {
        fn default() -> Self {
            P {
                rate_hz: 10.0,
                count: 3,
                slots: 4,
                frame_id: "scanner_optical_frame".into(),
                enabled: true,
                weights: vec![1.0, 2.0],
                inner: Inner {
                    gain: 0.5,
                    modes: vec![],
                },
            }
        }
    }
    impl NodeParams for P {
        fn validate(&self) -> Result<(), String> {
            if !(self.rate_hz > 0.0 && self.rate_hz <= 100.0) {
                return Err(format!("rate_hz = {}: must be in (0, 100]", self.rate_hz));
            }
            Ok(())
        }
    }

    #[test]
    fn unflatten_errors_name_the_parameter() {
        let defaults = flatten(&P::default()).unwrap();
        let with = |name: &str, v: ParameterValue| {
            let mut m = defaults.clone();
            m.insert(name.into(), v);
            unflatten::<P>(&m).unwrap_err().to_string()
        };
        // Non-finite doubles (no JSON form).
        assert_eq!(
            with("rate_hz", ParameterValue::Double(f64::NAN)),
            "invalid parameter rate_hz = NaN: must be finite"
        );
        assert_eq!(
            with(
                "weights",
                ParameterValue::DoubleArray(vec![1.0, f64::INFINITY])
            ),
            "invalid parameter weights = [1, inf]: must be finite"
        );
        // A value the field's type refuses (an unsigned integer given -1).
        let e = with("slots", ParameterValue::Integer(-1));
        assert!(e.starts_with("invalid parameter slots = -1: "), "{e}");
        assert!(e.contains("u32"), "{e}");
        let e = with("inner.gain", ParameterValue::String("abc".into()));
        assert!(
            e.starts_with("invalid parameter inner.gain = 'abc': "),
            "{e}"
        );
        // The struct's own validation keeps its message.
        assert_eq!(
            with("rate_hz", ParameterValue::Double(500.0)),
            "invalid parameter rate_hz = 500: must be in (0, 100]"
        );
    }

    #[test]
    fn flatten_unflatten_round_trip() {
        let map = flatten(&P::default()).unwrap();
        assert_eq!(map["inner.gain"], ParameterValue::Double(0.5));
        assert_eq!(map["count"], ParameterValue::Integer(3));
        assert_eq!(map["weights"], ParameterValue::DoubleArray(vec![1.0, 2.0]));
        assert_eq!(unflatten::<P>(&map).unwrap(), P::default());
    }

    #[test]
    fn coercion_rules() {
        use ParameterValue as V;
        assert_eq!(
            coerce(&V::Double(1.0), &V::Integer(2)),
            Some(V::Double(2.0))
        );
        assert_eq!(coerce(&V::Integer(1), &V::Double(2.0)), None);
        assert_eq!(
            coerce(&V::StringArray(vec![]), &V::DoubleArray(vec![1.0])),
            Some(V::DoubleArray(vec![1.0]))
        );
        assert_eq!(coerce(&V::String("a".into()), &V::Boolean(true)), None);
        // rcl's YAML booleans, for boolean parameters only.
        for (s, b) in [
            ("yes", true),
            ("On", true),
            ("TRUE", true),
            ("no", false),
            ("OFF", false),
        ] {
            assert_eq!(
                coerce(&V::Boolean(!b), &V::String(s.into())),
                Some(V::Boolean(b))
            );
        }
        assert_eq!(coerce(&V::Boolean(true), &V::String("maybe".into())), None);
        assert_eq!(coerce(&V::Boolean(true), &V::String("y".into())), None);
        assert_eq!(
            coerce(&V::String("x".into()), &V::String("yes".into())),
            Some(V::String("yes".into()))
        );
        assert_eq!(
            coerce(
                &V::BooleanArray(vec![]),
                &V::StringArray(vec!["on".into(), "no".into()])
            ),
            Some(V::BooleanArray(vec![true, false]))
        );
    }

    #[test]
    fn validation_error_names_parameter() {
        let mut map = flatten(&P::default()).unwrap();
        map.insert("rate_hz".into(), ParameterValue::Double(-1.0));
        assert_eq!(
            unflatten::<P>(&map).unwrap_err().to_string(),
            "invalid parameter rate_hz = -1: must be in (0, 100]"
        );
    }

    #[test]
    fn node_keys() {
        assert!(node_key_matches("/**", "scanner_driver", "/fts"));
        assert!(node_key_matches("scanner_driver", "scanner_driver", "/fts"));
        assert!(node_key_matches(
            "/fts/scanner_driver",
            "scanner_driver",
            "/fts"
        ));
        assert!(node_key_matches(
            "fts/scanner_driver",
            "scanner_driver",
            "/fts"
        ));
        assert!(node_key_matches(
            "/*/scanner_driver",
            "scanner_driver",
            "/fts"
        ));
        assert!(node_key_matches(
            "/**/scanner_driver",
            "scanner_driver",
            "/a/b"
        ));
        assert!(!node_key_matches(
            "/other/scanner_driver",
            "scanner_driver",
            "/fts"
        ));
        assert!(!node_key_matches("segmentation", "scanner_driver", "/fts"));
    }

    #[test]
    fn params_file_sections() {
        let dir = std::env::temp_dir().join(format!("fts_params_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    use_sim_time: true\nscanner_driver:\n  ros__parameters:\n    rate_hz: 20\n    inner:\n      gain: 2.5\n    weights: [1, 2, 3]\nother:\n  ros__parameters:\n    x: 1\n",
        )
        .unwrap();
        let got = read_params_file(&f, "scanner_driver", "/fts").unwrap();
        assert_eq!(got.len(), 4);
        assert_eq!(
            got[0],
            ("use_sim_time".into(), ParameterValue::Boolean(true), true)
        );
        assert_eq!(
            got[1],
            ("rate_hz".into(), ParameterValue::Integer(20), false)
        );
        assert_eq!(
            got[2],
            ("inner.gain".into(), ParameterValue::Double(2.5), false)
        );
        assert_eq!(
            got[3],
            (
                "weights".into(),
                ParameterValue::IntegerArray(vec![1, 2, 3]),
                false
            )
        );

        std::fs::write(&f, "scanner_driver:\n  rate_hz: 3\n").unwrap();
        let e = read_params_file(&f, "scanner_driver", "/fts")
            .unwrap_err()
            .to_string();
        assert!(e.contains("has no 'ros__parameters'"), "{e}");
        std::fs::write(&f, "scanner_driver: [\n").unwrap();
        assert!(matches!(
            read_params_file(&f, "scanner_driver", "/fts"),
            Err(ParamError::FileFormat { .. })
        ));
        assert!(matches!(
            read_params_file(&dir.join("missing.yaml"), "n", "/"),
            Err(ParamError::FileRead { .. })
        ));
    }
}
