//! The ROS 2 command line: `--ros-args` with `-r`, `-p`, `--params-file`, `--log-level` and the
//! rcl logging flags, parsed as rcl does.

use std::path::PathBuf;

/// One parameter source, in command-line order (later sources win).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSource {
    /// `--params-file FILE`.
    File(PathBuf),
    /// `-p [node:]name:=value` (value as YAML text).
    Assignment {
        /// Node the assignment is restricted to, if any.
        node: Option<String>,
        /// Parameter name (dotted for nested parameters).
        name: String,
        /// Value as written (parsed as YAML).
        value: String,
    },
}

/// A topic remapping rule `-r [node:]from:=to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Remap {
    /// Node the rule is restricted to, if any.
    pub node: Option<String>,
    /// Name as the node uses it (relative, absolute or `~/` private).
    pub from: String,
    /// Replacement name.
    pub to: String,
}

/// What a [`NameRule`] sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameTarget {
    /// `__node` (or `__name`): the node's name.
    Name,
    /// `__ns`: the node's namespace.
    Namespace,
}

/// A node name or namespace rule, `-r [node:]__node:=NAME` or `-r [node:]__ns:=/NS`.
#[derive(Debug, Clone, PartialEq)]
pub struct NameRule {
    /// Node the rule is restricted to, if any (as rcl: a `__node` rule is matched against the
    /// node's name in its code, a `__ns` rule against its name after the `__node` rules).
    pub node: Option<String>,
    /// What it sets.
    pub target: NameTarget,
    /// The name (checked), or the namespace (checked and normalised: `/a/b`).
    pub value: String,
}

/// Everything the ROS command line says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r [node:]__node:=NAME` (or `__name`) and `-r [node:]__ns:=/NS`, in order: see
    /// [`RosArgs::node_name`] and [`RosArgs::namespace`].
    pub name_rules: Vec<NameRule>,
    /// Topic remaps in order.
    pub remaps: Vec<Remap>,
    /// Parameter sources in order.
    pub params: Vec<ParamSource>,
    /// `--log-level LEVEL` (lower case).
    pub log_level: Option<String>,
    /// `--log-level NAME:=LEVEL`, in order: the level of one logger (lower case).
    pub logger_levels: Vec<(String, String)>,
    /// `--disable-rosout-logs` given.
    pub disable_rosout: bool,
    /// `--disable-stdout-logs` given.
    pub disable_stdout: bool,
    /// `-h` / `--help` given before `--ros-args`.
    pub help: bool,
}

/// A malformed command line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgsError {
    /// An argument outside `--ros-args` that the node does not take.
    #[error("unexpected argument '{0}' (ROS arguments go after --ros-args; see --help)")]
    Unexpected(String),
    /// An option without its value.
    #[error("'{0}' needs a value")]
    MissingValue(String),
    /// A `-r`/`-p` value without `:=`.
    #[error("'{flag} {value}' is not of the form name:=value")]
    NoAssignment {
        /// The flag.
        flag: String,
        /// Its value.
        value: String,
    },
    /// An unknown `--ros-args` flag.
    #[error("unknown ROS argument '{0}'")]
    UnknownRosFlag(String),
    /// An invalid log level.
    #[error("invalid log level '{0}' (debug, info, warn, error, fatal, unset, or LOGGER:=LEVEL)")]
    BadLogLevel(String),
    /// A node name or namespace that ROS does not allow.
    #[error("invalid {what} '{value}': {why}")]
    BadName {
        /// "node name" or "namespace".
        what: &'static str,
        /// The value.
        value: String,
        /// The rule it breaks.
        why: &'static str,
    },
    /// A flag that is recognised but not supported by this suite.
    #[error("'{0}' is not supported by fts_sensing nodes")]
    Unsupported(String),
}

fn split_assignment(
    flag: &str,
    value: &str,
) -> Result<(Option<String>, String, String), ArgsError> {
    let Some((lhs, rhs)) = value.split_once(":=") else {
        return Err(ArgsError::NoAssignment {
            flag: flag.into(),
            value: value.into(),
        });
    };
    // `node:name:=value` restricts the rule to one node.
    let (node, name) = match lhs.split_once(':') {
        Some((n, rest)) if !n.is_empty() && !n.contains('/') => {
            (Some(n.to_string()), rest.to_string())
        }
        _ => (None, lhs.to_string()),
    };
    if name.is_empty() {
        return Err(ArgsError::NoAssignment {
            flag: flag.into(),
            value: value.into(),
        });
    }
    Ok((node, name, rhs.to_string()))
}

/// Checks a ROS node base name.
pub fn check_node_name(name: &str) -> Result<(), ArgsError> {
    let bad = |why| ArgsError::BadName {
        what: "node name",
        value: name.into(),
        why,
    };
    if name.is_empty() {
        return Err(bad("must not be empty"));
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(bad("only letters, digits and '_' are allowed"));
    }
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(bad("must not start with a digit"));
    }
    Ok(())
}

/// Checks a topic name as ROS writes it: absolute (`/a/b`), relative (`a/b`) or private
/// (`~/a`); tokens of letters, digits and `_`, not starting with a digit, no `//`, no trailing
/// `/`.
pub fn check_topic_name(name: &str) -> Result<(), ArgsError> {
    let bad = |why| ArgsError::BadName {
        what: "topic name",
        value: name.into(),
        why,
    };
    let body = name
        .strip_prefix("~/")
        .or_else(|| name.strip_prefix('/'))
        .unwrap_or(name);
    if body.is_empty() {
        return Err(bad("must not be empty"));
    }
    check_tokens(body, bad)
}

/// Checks the `/`-separated tokens of a name's body (after its leading `/` or `~/`): letters,
/// digits and `_`, not starting with a digit, none empty.
fn check_tokens(body: &str, bad: impl Fn(&'static str) -> ArgsError) -> Result<(), ArgsError> {
    for tok in body.split('/') {
        if tok.is_empty() {
            return Err(bad("must not contain '//' or end with '/'"));
        }
        if !tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad("only letters, digits, '_' and '/' are allowed"));
        }
        if tok.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(bad("a token must not start with a digit"));
        }
    }
    Ok(())
}

/// Checks and normalises a namespace (leading `/`, no trailing `/`).
pub fn normalise_namespace(ns: &str) -> Result<String, ArgsError> {
    let bad = |why| ArgsError::BadName {
        what: "namespace",
        value: ns.into(),
        why,
    };
    // As rcl: `__ns` remaps to a fully qualified namespace.
    let Some(body) = ns
        .trim_end_matches('/')
        .strip_prefix('/')
        .or((ns == "/").then_some(""))
    else {
        return Err(bad("must be absolute (start with '/')"));
    };
    if body.is_empty() {
        return Ok("/".into());
    }
    check_tokens(body, bad)?;
    Ok(format!("/{body}"))
}

impl RosArgs {
    /// The level of the node's own logger: the last `--log-level NAME:=LEVEL` for its logger
    /// name (`name`, or rcl's `ns.name` with dots, e.g. `fts.segmentation`), else the last
    /// `--log-level LEVEL`.
    pub fn node_log_level(&self, name: &str, namespace: &str) -> Option<&str> {
        let dotted = format!("{}.{name}", namespace.trim_matches('/').replace('/', "."));
        self.logger_levels
            .iter()
            .rev()
            .find(|(l, _)| l == name || *l == dotted)
            .map(|(_, level)| level.as_str())
            .or(self.log_level.as_deref())
    }

    /// The node's name: the last `__node` rule for every node or for `default_name` (a rule
    /// for another node, `-r other:__node:=x`, is not this node's), else `default_name`.
    pub fn node_name(&self, default_name: &str) -> String {
        self.last_rule(NameTarget::Name, default_name)
            .unwrap_or(default_name)
            .to_string()
    }

    /// The node's namespace: the last `__ns` rule for every node or for the node's name (after
    /// its `__node` rules), else `default_namespace`.
    pub fn namespace(&self, default_name: &str, default_namespace: &str) -> String {
        let name = self.node_name(default_name);
        self.last_rule(NameTarget::Namespace, &name)
            .unwrap_or(default_namespace)
            .to_string()
    }

    fn last_rule(&self, target: NameTarget, node: &str) -> Option<&str> {
        self.name_rules
            .iter()
            .rev()
            .find(|r| r.target == target && r.node.as_deref().is_none_or(|n| n == node))
            .map(|r| r.value.as_str())
    }
}

/// Parses the arguments after the program name.
pub fn parse_ros_args<I, S>(args: I) -> Result<RosArgs, ArgsError>
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let args: Vec<String> = args.into_iter().map(Into::into).collect();
    let mut out = RosArgs::default();
    let mut i = 0;
    let mut in_ros = false;
    while i < args.len() {
        let a = args[i].as_str();
        i += 1;
        if !in_ros {
            match a {
                "--ros-args" => in_ros = true,
                "-h" | "--help" => out.help = true,
                _ => return Err(ArgsError::Unexpected(a.into())),
            }
            continue;
        }
        let mut value = |flag: &str| -> Result<String, ArgsError> {
            let v = args
                .get(i)
                .cloned()
                .ok_or_else(|| ArgsError::MissingValue(flag.into()))?;
            i += 1;
            Ok(v)
        };
        match a {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-r" | "--remap" => {
                let v = value(a)?;
                let (node, from, to) = split_assignment(a, &v)?;
                match from.as_str() {
                    "__node" | "__name" => {
                        check_node_name(&to)?;
                        out.name_rules.push(NameRule {
                            node,
                            target: NameTarget::Name,
                            value: to,
                        });
                    }
                    "__ns" => out.name_rules.push(NameRule {
                        node,
                        target: NameTarget::Namespace,
                        value: normalise_namespace(&to)?,
                    }),
                    _ => {
                        // As rcl: a remap rule's names are checked when it is parsed.
                        check_topic_name(&from)?;
                        check_topic_name(&to)?;
                        out.remaps.push(Remap { node, from, to })
                    }
                }
            }
            "-p" | "--param" => {
                let v = value(a)?;
                let (node, name, value) = split_assignment(a, &v)?;
                out.params
                    .push(ParamSource::Assignment { node, name, value });
            }
            "--params-file" => out.params.push(ParamSource::File(PathBuf::from(value(a)?))),
            "--log-level" => {
                let v = value(a)?;
                let (logger, level) = match v.split_once(":=") {
                    Some((name, level)) => (Some(name.to_string()), level.to_ascii_lowercase()),
                    None => (None, v.to_ascii_lowercase()),
                };
                if !matches!(
                    level.as_str(),
                    "debug" | "info" | "warn" | "error" | "fatal" | "unset"
                ) || logger.as_deref() == Some("")
                {
                    return Err(ArgsError::BadLogLevel(v));
                }
                match logger {
                    // As rcl: NAME:=LEVEL sets that logger only.
                    Some(name) => out.logger_levels.push((name, level)),
                    None => out.log_level = Some(level),
                }
            }
            "--disable-rosout-logs" => out.disable_rosout = true,
            "--enable-rosout-logs" => out.disable_rosout = false,
            "--disable-stdout-logs" => out.disable_stdout = true,
            "--enable-stdout-logs" => out.disable_stdout = false,
            "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
            "--log-file-name" | "--log-config-file" => {
                value(a)?;
            }
            "-e" | "--enclave" => return Err(ArgsError::Unsupported(a.into())),
            _ => return Err(ArgsError::UnknownRosFlag(a.into())),
        }
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn full_command_line() {
        let a = parse_ros_args([
            "--ros-args",
            "-r",
            "__node:=scan2",
            "-r",
            "__ns:=/robot1/",
            "-r",
            "scanner/range:=/r",
            "-p",
            "frame_rate_hz:=20.0",
            "--params-file",
            "p.yaml",
            "-p",
            "scan2:gain:=3",
            "--log-level",
            "DEBUG",
        ])
        .unwrap();
        assert_eq!(a.node_name("scanner_driver"), "scan2");
        assert_eq!(a.namespace("scanner_driver", "/fts"), "/robot1");
        assert_eq!(
            a.remaps,
            vec![Remap {
                node: None,
                from: "scanner/range".into(),
                to: "/r".into()
            }]
        );
        assert_eq!(a.params.len(), 3);
        assert_eq!(
            a.params[2],
            ParamSource::Assignment {
                node: Some("scan2".into()),
                name: "gain".into(),
                value: "3".into()
            }
        );
        assert_eq!(a.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn errors_are_specific() {
        assert_eq!(
            parse_ros_args(["foo"]).unwrap_err(),
            ArgsError::Unexpected("foo".into())
        );
        assert_eq!(
            parse_ros_args(["--ros-args", "-p"]).unwrap_err(),
            ArgsError::MissingValue("-p".into())
        );
        assert!(matches!(
            parse_ros_args(["--ros-args", "-p", "x=1"]),
            Err(ArgsError::NoAssignment { .. })
        ));
        assert!(matches!(
            parse_ros_args(["--ros-args", "--bogus"]),
            Err(ArgsError::UnknownRosFlag(_))
        ));
        assert!(matches!(
            parse_ros_args(["--ros-args", "--log-level", "loud"]),
            Err(ArgsError::BadLogLevel(_))
        ));
        assert!(matches!(
            parse_ros_args(["--ros-args", "-r", "__node:=9x"]),
            Err(ArgsError::BadName { .. })
        ));
        assert!(matches!(
            parse_ros_args(["--ros-args", "-r", "__ns:=/a//b"]),
            Err(ArgsError::BadName { .. })
        ));
        assert!(matches!(
            parse_ros_args(["--ros-args", "-r", "__ns:=relative"]),
            Err(ArgsError::BadName {
                why: "must be absolute (start with '/')",
                ..
            })
        ));
        assert!(parse_ros_args(["--ros-args", "-r", "__ns:=/"]).is_ok());
        for bad in [
            "scanner/range:=bad name",
            "scanner/range:=a//b",
            "x y:=/ok",
            "a:=/1b",
        ] {
            assert!(
                matches!(
                    parse_ros_args(["--ros-args", "-r", bad]),
                    Err(ArgsError::BadName {
                        what: "topic name",
                        ..
                    })
                ),
                "{bad}"
            );
        }
        assert!(parse_ros_args(["--ros-args", "-r", "~/out:=/abs/in_1"]).is_ok());
    }

    #[test]
    fn name_rules_for_another_node_are_not_applied() {
        let a = parse_ros_args([
            "--ros-args",
            "-r",
            "scanner_driver:__node:=scanner",
            "-r",
            "scanner_driver:__ns:=/elsewhere",
            "-r",
            "scanner:__ns:=/renamed_ns",
        ])
        .unwrap();
        // Another node: neither its name rule nor its namespace rules.
        assert_eq!(a.node_name("segmentation"), "segmentation");
        assert_eq!(a.namespace("segmentation", "/fts"), "/fts");
        // The named node: its name, then the namespace rule for that new name (as rcl matches
        // a `__ns` rule against the name after the `__node` rules).
        assert_eq!(a.node_name("scanner_driver"), "scanner");
        assert_eq!(a.namespace("scanner_driver", "/fts"), "/renamed_ns");
        // Rules for every node apply to all; the last rule wins.
        let b = parse_ros_args([
            "--ros-args",
            "-r",
            "__ns:=/a",
            "-r",
            "segmentation:__node:=seg",
            "-r",
            "__ns:=/b",
        ])
        .unwrap();
        assert_eq!(b.node_name("segmentation"), "seg");
        assert_eq!(b.namespace("segmentation", "/fts"), "/b");
        assert_eq!(b.node_name("pose_kalman"), "pose_kalman");
        assert_eq!(b.namespace("pose_kalman", "/fts"), "/b");
    }

    #[test]
    fn logger_levels_apply_to_their_logger() {
        let a = parse_ros_args([
            "--ros-args",
            "--log-level",
            "warn",
            "--log-level",
            "rustdds:=debug",
            "--log-level",
            "fts.segmentation:=ERROR",
        ])
        .unwrap();
        assert_eq!(a.node_log_level("segmentation", "/fts"), Some("error"));
        assert_eq!(a.node_log_level("pose_kalman", "/fts"), Some("warn"));
        assert_eq!(
            a.logger_levels[0],
            ("rustdds".to_string(), "debug".to_string())
        );
        let b = parse_ros_args(["--ros-args", "--log-level", "segmentation:=debug"]).unwrap();
        assert_eq!(b.node_log_level("segmentation", "/fts"), Some("debug"));
        assert_eq!(b.node_log_level("scanner_driver", "/fts"), None);
        assert!(matches!(
            parse_ros_args(["--ros-args", "--log-level", ":=debug"]),
            Err(ArgsError::BadLogLevel(_))
        ));
    }

    #[test]
    fn double_dash_ends_ros_args() {
        assert!(matches!(
            parse_ros_args(["--ros-args", "--", "x"]),
            Err(ArgsError::Unexpected(_))
        ));
        assert!(parse_ros_args(["--ros-args", "--"]).is_ok());
    }
}
