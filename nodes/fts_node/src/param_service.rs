//! The node's six parameter services (`ros2 param list / get / set / describe / dump / load`,
//! rclpy's parameter clients), answered from the node's own parameter map and typed struct:
//!
//! - **describe** gives each parameter its type, its description (the doc comment of its field
//!   in the node's parameter struct, with unit, meaning and range) and whether it is read-only
//!   (every parameter but the node's [`NodeParams::dynamic_parameters`]: `use_sim_time` and the
//!   `qos_overrides.*` are read-only, as in rclcpp);
//! - **set** validates each value with the whole struct ([`NodeParams::validate`]) before it
//!   applies it; **set atomically** applies all its values or none;
//! - **list** follows rcl's rules for prefixes and depth (the names, and the prefixes of the
//!   names it lists);
//! - every applied change is published on `/parameter_events`.
//!
//! ros2-client's own services are not started (its store does not validate a set atomically,
//! gives every parameter a default descriptor, and lists no prefixes).

use crate::params::{self, NodeParams, ParamMap};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{Message, ParameterValue};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use tokio::sync::watch;

/// The node's parameters: the flat map `ros2 param` shows and the typed struct built from it.
pub(crate) struct Shared<P> {
    pub(crate) map: ParamMap,
    pub(crate) typed: P,
}

/// What the parameter services answer from, and change.
pub(crate) struct ParamState<P> {
    shared: Arc<Mutex<Shared<P>>>,
    updates: watch::Sender<P>,
    dynamic: &'static [&'static str],
    descriptions: BTreeMap<String, String>,
}

/// Parameters that changed, with their new values (for a `ParameterEvent`).
type Changes = Vec<(String, ParameterValue)>;

/// `ParameterType.msg`'s code of a value (0 = not set).
fn type_code(v: &ParameterValue) -> u8 {
    raw::ParameterValue::from(v.clone()).ptype
}

/// The map without the parameters that are not fields of the struct.
fn struct_part(map: &ParamMap) -> ParamMap {
    let mut m = map.clone();
    m.retain(|k, _| k != "use_sim_time" && !k.starts_with("qos_overrides."));
    m
}

impl<P: NodeParams> ParamState<P> {
    pub(crate) fn new(shared: Arc<Mutex<Shared<P>>>, updates: watch::Sender<P>) -> Self {
        Self {
            shared,
            updates,
            dynamic: P::dynamic_parameters(),
            descriptions: descriptions::<P>(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Shared<P>> {
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// GetParameters: the values, "not set" for a name the node does not have (as rclpy).
    pub(crate) fn get(&self, names: &[String]) -> Vec<ParameterValue> {
        let s = self.lock();
        names
            .iter()
            .map(|n| s.map.get(n).cloned().unwrap_or(ParameterValue::NotSet))
            .collect()
    }

    /// GetParameterTypes: `ParameterType.msg` codes, 0 for a name the node does not have.
    pub(crate) fn types(&self, names: &[String]) -> Vec<u8> {
        let s = self.lock();
        names
            .iter()
            .map(|n| s.map.get(n).map_or(0, type_code))
            .collect()
    }

    /// ListParameters with rcl's rules: with no prefixes, the names with fewer than `depth`
    /// dots (all for depth 0, `DEPTH_RECURSIVE`); with prefixes, each name equal to a prefix or
    /// under it (`prefix.`) with fewer than `depth` dots after it. The result's prefixes are
    /// those of the listed names (up to their last dot) that were not asked for.
    pub(crate) fn list(&self, prefixes: &[String], depth: u64) -> rcl::ListParametersResult {
        let within = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let s = self.lock();
        let mut names = Vec::new();
        let mut found: Vec<String> = Vec::new();
        for name in s.map.keys() {
            let listed = if prefixes.is_empty() {
                within(name)
            } else {
                prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|r| r.strip_prefix('.'))
                            .is_some_and(within)
                })
            };
            if !listed {
                continue;
            }
            names.push(name.clone());
            if let Some((prefix, _)) = name.rsplit_once('.')
                && !prefixes.iter().any(|p| p == prefix)
                && !found.iter().any(|p| p == prefix)
            {
                found.push(prefix.to_string());
            }
        }
        rcl::ListParametersResult {
            names,
            prefixes: found,
        }
    }

    /// DescribeParameters: one descriptor per name; none at all if a name is not the node's
    /// (as rclpy, whose service answers an undeclared name with an empty list).
    pub(crate) fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        let s = self.lock();
        let mut out = Vec::with_capacity(names.len());
        for name in names {
            let Some(v) = s.map.get(name) else {
                return Vec::new();
            };
            out.push(raw::ParameterDescriptor {
                name: name.clone(),
                r#type: type_code(v),
                description: self.description(name),
                additional_constraints: String::new(),
                read_only: !self.dynamic.contains(&name.as_str()),
                dynamic_typing: false,
                floating_point_range: Vec::new(),
                integer_range: Vec::new(),
            });
        }
        out
    }

    fn description(&self, name: &str) -> String {
        if let Some(d) = self.descriptions.get(name) {
            return d.clone();
        }
        if name == "use_sim_time" {
            return "Take the node's time from /clock (rosgraph_msgs/Clock) instead of the \
                    system clock. Chosen at start-up."
                .into();
        }
        if let Some(rest) = name.strip_prefix("qos_overrides.") {
            return format!(
                "QoS override ({rest}): applied when the endpoint is created, at start-up."
            );
        }
        String::new()
    }

    /// Whether `value` may replace `name`'s value in `map` (declared, dynamic, same type); the
    /// struct's own checks come after.
    fn admissible(&self, map: &ParamMap, name: &str, value: &ParameterValue) -> Result<(), String> {
        let Some(current) = map.get(name) else {
            return Err(format!("parameter '{name}' is not declared by this node"));
        };
        if current == value {
            return Ok(());
        }
        if matches!(value, ParameterValue::NotSet) {
            return Err(format!("parameter '{name}' cannot be undeclared"));
        }
        if !self.dynamic.contains(&name) {
            return Err(format!(
                "parameter '{name}' is read-only while the node runs; restart with -p {name}:=VALUE"
            ));
        }
        if std::mem::discriminant(current) != std::mem::discriminant(value) {
            return Err(format!(
                "parameter '{name}' is {}, got {}",
                params::type_name(current),
                params::type_name(value)
            ));
        }
        Ok(())
    }

    /// Applies `candidate` if the struct accepts it; the values that changed, for the event.
    fn commit(&self, s: &mut Shared<P>, candidate: ParamMap) -> Result<Changes, String> {
        let typed = params::unflatten::<P>(&struct_part(&candidate)).map_err(|e| e.to_string())?;
        let changed: Changes = candidate
            .iter()
            .filter(|(k, v)| s.map.get(*k) != Some(*v))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if changed.is_empty() {
            return Ok(changed);
        }
        s.map = candidate;
        s.typed = typed.clone();
        let _ = self.updates.send(typed);
        for (k, v) in &changed {
            tracing::info!("parameter {k} set to {}", params::display_value(v));
        }
        Ok(changed)
    }

    /// SetParameters: each value on its own, in order, checked with the struct as the values
    /// before it left it. The results, and the values that changed.
    pub(crate) fn set(
        &self,
        values: &[(String, ParameterValue)],
    ) -> (Vec<Result<(), String>>, Changes) {
        let mut s = self.lock();
        let mut changed = Vec::new();
        let results = values
            .iter()
            .map(|(name, value)| {
                self.admissible(&s.map, name, value)?;
                let mut candidate = s.map.clone();
                candidate.insert(name.clone(), value.clone());
                changed.extend(self.commit(&mut s, candidate)?);
                Ok(())
            })
            .collect();
        (results, changed)
    }

    /// SetParametersAtomically: all the values, or none (the first refusal is the reason).
    pub(crate) fn set_atomically(
        &self,
        values: &[(String, ParameterValue)],
    ) -> Result<Changes, String> {
        let mut s = self.lock();
        let mut candidate = s.map.clone();
        for (name, value) in values {
            self.admissible(&candidate, name, value)?;
            candidate.insert(name.clone(), value.clone());
        }
        self.commit(&mut s, candidate)
    }
}

/// Each field's description, by its flattened parameter name (`radiometry.laser_power_w`):
/// the field's doc comment in `P`'s JSON schema (title and description).
pub(crate) fn descriptions<P: schemars::JsonSchema>() -> BTreeMap<String, String> {
    let schema = schemars::schema_for!(P);
    let root = schema.as_value();
    let mut out = BTreeMap::new();
    collect(root, root, "", &mut out);
    out
}

/// The schema `v` refers to (`$ref: #/$defs/Name`, also inside a one-element `allOf`).
fn resolve<'a>(root: &'a serde_json::Value, v: &'a serde_json::Value) -> &'a serde_json::Value {
    let target = v.get("$ref").or_else(|| {
        v.get("allOf")
            .and_then(|a| a.as_array())
            .filter(|a| a.len() == 1)
            .and_then(|a| a[0].get("$ref"))
    });
    match target
        .and_then(|r| r.as_str())
        .and_then(|r| r.strip_prefix("#/"))
        .and_then(|path| path.split('/').try_fold(root, |node, key| node.get(key)))
    {
        Some(def) => resolve(root, def),
        None => v,
    }
}

/// A doc comment's text as `ros2 param describe` shows it: on one line, markdown's backslash
/// escapes (`\[m\]`, the units' brackets) taken out.
fn plain(markdown: &str) -> String {
    let mut out = String::with_capacity(markdown.len());
    let mut chars = markdown.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\\'
            && let Some(&next) = chars.peek()
            && next.is_ascii_punctuation()
        {
            continue;
        }
        out.push(c);
    }
    out.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn text_of(v: &serde_json::Value) -> String {
    let part = |k: &str| v.get(k).and_then(|t| t.as_str()).unwrap_or("").trim();
    plain(&match (part("title"), part("description")) {
        ("", d) => d.to_string(),
        (t, "") => t.to_string(),
        (t, d) => format!("{t} {d}"),
    })
}

fn collect(
    root: &serde_json::Value,
    schema: &serde_json::Value,
    prefix: &str,
    out: &mut BTreeMap<String, String>,
) {
    let Some(props) = resolve(root, schema)
        .get("properties")
        .and_then(|p| p.as_object())
    else {
        return;
    };
    for (key, field) in props {
        let name = format!("{prefix}{key}");
        let target = resolve(root, field);
        if target.get("properties").is_some() {
            collect(root, target, &format!("{name}."), out);
        } else {
            // The field's own doc comment (on the property), else its type's.
            let text = match text_of(field) {
                t if t.is_empty() => text_of(target),
                t => t,
            };
            out.insert(name, text);
        }
    }
}

/// The six services' QoS: reliable, volatile, keep last 10 (rmw's services default).
fn service_qos() -> ros2_client::QosProfile {
    ros2_client::QosProfile::publisher_default()
        .history(ros2_client::qos::History::KeepLast { depth: 10 })
}

/// Creates the six parameter services of `fqn` (`/ns/name`) and the `/parameter_events`
/// writer, and serves them on the async runtime for the life of the process.
pub(crate) fn start<P: NodeParams>(
    context: &ros2_client::Context,
    node: &mut ros2_client::Node,
    fqn: &str,
    state: Arc<ParamState<P>>,
) -> anyhow::Result<()> {
    use ros2_client::{Name, ServiceMapping, ServiceTypeName};
    let events: Arc<ros2_client::Publisher<raw::ParameterEvent>> = Arc::new(
        node.create_publisher(&context.get_parameter_events_topic(), None)
            .map_err(|e| anyhow::anyhow!("creating the /parameter_events writer: {e:?}"))?,
    );
    let fqn_owned = fqn.to_string();
    let publish = move |changed: Changes| {
        if changed.is_empty() {
            return;
        }
        let event = raw::ParameterEvent {
            stamp: ros2_client::builtin_interfaces::Time::now(),
            node: fqn_owned.clone(),
            new_parameters: Vec::new(),
            changed_parameters: changed
                .into_iter()
                .map(|(name, value)| raw::Parameter {
                    name,
                    value: value.into(),
                })
                .collect(),
            deleted_parameters: Vec::new(),
        };
        if let Err(e) = events.publish(event) {
            tracing::warn!("publishing a ParameterEvent: {e:?}");
        }
    };
    macro_rules! server {
        ($service:literal, $kind:literal) => {
            node.create_server(
                ServiceMapping::Enhanced,
                &Name::new(fqn, $service)
                    .map_err(|e| anyhow::anyhow!("service name {fqn}/{}: {e:?}", $service))?,
                &ServiceTypeName::new("rcl_interfaces", $kind),
                service_qos(),
                service_qos(),
            )
            .map_err(|e| anyhow::anyhow!("creating service {fqn}/{}: {e:?}", $service))?
        };
    }
    let s = Arc::clone(&state);
    serve(
        server!("get_parameters", "GetParameters"),
        move |r: rcl::GetParametersRequest| rcl::GetParametersResponse {
            values: s.get(&r.names).into_iter().map(Into::into).collect(),
        },
    );
    let s = Arc::clone(&state);
    serve(
        server!("get_parameter_types", "GetParameterTypes"),
        move |r: rcl::GetParameterTypesRequest| rcl::GetParameterTypesResponse {
            values: s.types(&r.names),
        },
    );
    let s = Arc::clone(&state);
    serve(
        server!("list_parameters", "ListParameters"),
        move |r: rcl::ListParametersRequest| rcl::ListParametersResponse {
            result: s.list(&r.prefixes, r.depth),
        },
    );
    let s = Arc::clone(&state);
    serve(
        server!("describe_parameters", "DescribeParameters"),
        move |r: rcl::DescribeParametersRequest| rcl::DescribeParametersResponse {
            values: s.describe(&r.names),
        },
    );
    let publish = Arc::new(publish);
    let (s, p) = (Arc::clone(&state), Arc::clone(&publish));
    serve(
        server!("set_parameters", "SetParameters"),
        move |r: rcl::SetParametersRequest| {
            let (results, changed) = s.set(&values_of(r.parameter));
            p(changed);
            rcl::SetParametersResponse {
                results: results.into_iter().map(result_of).collect(),
            }
        },
    );
    let (s, p) = (Arc::clone(&state), publish);
    serve(
        server!("set_parameters_atomically", "SetParametersAtomically"),
        move |r: rcl::SetParametersRequest| {
            let result = s
                .set_atomically(&values_of(r.parameter))
                .map(|changed| p(changed));
            rcl::SetParametersAtomicallyResponse {
                result: result_of(result),
            }
        },
    );
    Ok(())
}

fn values_of(params: Vec<raw::Parameter>) -> Vec<(String, ParameterValue)> {
    params
        .into_iter()
        .map(|p| {
            let p = ros2_client::Parameter::from(p);
            (p.name, p.value)
        })
        .collect()
}

fn result_of(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        },
        Err(reason) => {
            tracing::warn!("parameter set refused: {reason}");
            raw::SetParametersResult {
                successful: false,
                reason,
            }
        }
    }
}

/// Answers `server`'s requests with `answer` until the process ends.
fn serve<Req, Resp>(
    server: ros2_client::Server<Req, Resp>,
    answer: impl Fn(Req) -> Resp + Send + 'static,
) where
    Req: Message + Clone + Send + Sync + 'static,
    Resp: Message + Send + Sync + 'static,
    ros2_client::Server<Req, Resp>: Send,
{
    tokio::spawn(async move {
        loop {
            match server.async_receive_request().await {
                Ok((id, request)) => {
                    if let Err(e) = server.async_send_response(id, answer(request)).await {
                        tracing::warn!("parameter service response: {e:?}");
                    }
                }
                Err(e) => tracing::warn!("parameter service request: {e:?}"),
            }
        }
    });
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    /// Parameters of the tests.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct P {
        /// Lower bound \[m\]. Below `hi_m`.
        lo_m: f64,
        /// Upper bound \[m\].
        ///
        /// Above `lo_m`.
        hi_m: f64,
        /// A group.
        inner: Inner,
        /// A name, fixed at start-up.
        label: String,
    }

    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct Inner {
        /// Loop gain \[1\], in (0, 10].
        gain: f64,
        /// Deeper still.
        deeper: Deeper,
    }

    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct Deeper {
        /// Depth count.
        n: i64,
    }

    impl Default for Inner {
        fn default() -> Self {
            Self {
                gain: 1.0,
                deeper: Deeper::default(),
            }
        }
    }

    impl Default for P {
        fn default() -> Self {
            Self {
                lo_m: 0.0,
                hi_m: 1.0,
                inner: Inner::default(),
                label: "a".into(),
            }
        }
    }

    impl NodeParams for P {
        fn validate(&self) -> Result<(), String> {
            if self.lo_m >= self.hi_m {
                return Err(format!(
                    "lo_m = {} must be below hi_m = {}",
                    self.lo_m, self.hi_m
                ));
            }
            if !(self.inner.gain > 0.0 && self.inner.gain <= 10.0) {
                return Err(format!(
                    "inner.gain = {}: must be in (0, 10]",
                    self.inner.gain
                ));
            }
            Ok(())
        }
        fn dynamic_parameters() -> &'static [&'static str] {
            &["lo_m", "hi_m", "inner.gain"]
        }
    }

    fn state() -> (ParamState<P>, watch::Receiver<P>) {
        let mut map = params::flatten(&P::default()).unwrap();
        map.insert("use_sim_time".into(), ParameterValue::Boolean(false));
        map.insert(
            "qos_overrides./x.publisher.depth".into(),
            ParameterValue::Integer(5),
        );
        let shared = Arc::new(Mutex::new(Shared {
            map,
            typed: P::default(),
        }));
        let (tx, rx) = watch::channel(P::default());
        (ParamState::new(shared, tx), rx)
    }

    fn d(v: f64) -> ParameterValue {
        ParameterValue::Double(v)
    }

    fn set1(s: &ParamState<P>, name: &str, v: ParameterValue) -> Result<(), String> {
        let (mut r, _) = s.set(&[(name.into(), v)]);
        r.remove(0)
    }

    #[test]
    fn descriptions_are_the_fields_doc_comments_by_flattened_name() {
        let d = descriptions::<P>();
        assert_eq!(d["lo_m"], "Lower bound [m]. Below `hi_m`.");
        // Paragraphs on one line.
        assert_eq!(d["hi_m"], "Upper bound [m]. Above `lo_m`.");
        assert_eq!(d["inner.gain"], "Loop gain [1], in (0, 10].");
        assert_eq!(d["inner.deeper.n"], "Depth count.");
        assert_eq!(d["label"], "A name, fixed at start-up.");
        // Groups are no parameters.
        assert!(!d.contains_key("inner") && !d.contains_key("inner.deeper"));
        assert_eq!(d.len(), 5);
    }

    #[test]
    fn descriptors_give_type_description_and_read_only() {
        let (s, _) = state();
        let names: Vec<String> = ["lo_m", "label", "inner.deeper.n", "use_sim_time"]
            .map(String::from)
            .into();
        let ds = s.describe(&names);
        let by = |i: usize| (&ds[i].name, ds[i].r#type, ds[i].read_only);
        assert_eq!(by(0), (&names[0], 3, false));
        assert_eq!(by(1), (&names[1], 4, true));
        assert_eq!(by(2), (&names[2], 2, true));
        assert_eq!(by(3), (&names[3], 1, true));
        assert_eq!(ds[0].description, "Lower bound [m]. Below `hi_m`.");
        assert!(ds[3].description.contains("/clock"));
        let q = s.describe(&["qos_overrides./x.publisher.depth".into()]);
        assert!(
            q[0].read_only
                && q[0]
                    .description
                    .starts_with("QoS override (/x.publisher.depth)")
        );
        // An unknown name: no descriptors at all (rclpy's answer).
        assert!(s.describe(&["lo_m".into(), "nope".into()]).is_empty());
        assert_eq!(s.types(&["hi_m".into(), "nope".into()]), vec![3, 0]);
        assert_eq!(
            s.get(&["label".into(), "nope".into()]),
            vec![ParameterValue::String("a".into()), ParameterValue::NotSet]
        );
    }

    #[test]
    fn list_follows_rcl_prefix_and_depth_rules() {
        let (s, _) = state();
        let list = |prefixes: &[&str], depth| {
            let p: Vec<String> = prefixes.iter().map(|p| p.to_string()).collect();
            let r = s.list(&p, depth);
            (r.names, r.prefixes)
        };
        let all = list(&[], 0);
        assert_eq!(all.0.len(), 7, "{all:?}");
        // In the order of the names that give them (as rclcpp).
        assert_eq!(
            all.1,
            vec!["inner.deeper", "inner", "qos_overrides./x.publisher"]
        );
        // Depth 1: the names without a dot.
        assert_eq!(
            list(&[], 1).0,
            vec!["hi_m", "label", "lo_m", "use_sim_time"]
        );
        // Depth 2: one dot at most.
        assert_eq!(
            list(&[], 2).0,
            vec!["hi_m", "inner.gain", "label", "lo_m", "use_sim_time"]
        );
        // Under a prefix: all of it, or one level of it.
        assert_eq!(
            list(&["inner"], 0),
            (
                vec!["inner.deeper.n".to_string(), "inner.gain".to_string()],
                vec!["inner.deeper".to_string()]
            )
        );
        assert_eq!(
            list(&["inner"], 1),
            (vec!["inner.gain".to_string()], vec![])
        );
        // A prefix is a whole name component: "in" lists nothing.
        assert!(list(&["in"], 0).0.is_empty());
    }

    #[test]
    fn a_set_is_checked_with_the_whole_struct_and_refusals_change_nothing() {
        let (s, mut rx) = state();
        assert_eq!(set1(&s, "lo_m", d(0.5)), Ok(()));
        assert!(rx.has_changed().unwrap());
        assert_eq!(rx.borrow_and_update().lo_m, 0.5);
        // Refused by validate (lo above hi), by type, as read-only, as unknown, as NotSet.
        let e = set1(&s, "lo_m", d(2.0)).unwrap_err();
        assert!(e.contains("must be below hi_m"), "{e}");
        let e = set1(&s, "lo_m", ParameterValue::Integer(0)).unwrap_err();
        assert_eq!(e, "parameter 'lo_m' is a double, got an integer");
        let e = set1(&s, "label", ParameterValue::String("b".into())).unwrap_err();
        assert!(e.contains("read-only while the node runs"), "{e}");
        let e = set1(&s, "use_sim_time", ParameterValue::Boolean(true)).unwrap_err();
        assert!(e.contains("'use_sim_time' is read-only"), "{e}");
        let e = set1(&s, "nope", d(1.0)).unwrap_err();
        assert_eq!(e, "parameter 'nope' is not declared by this node");
        let e = set1(&s, "hi_m", ParameterValue::NotSet).unwrap_err();
        assert!(e.contains("cannot be undeclared"), "{e}");
        let e = set1(&s, "inner.gain", d(f64::NAN)).unwrap_err();
        assert!(e.contains("must be finite"), "{e}");
        assert!(!rx.has_changed().unwrap());
        assert_eq!(s.get(&["lo_m".into()]), vec![d(0.5)]);
        // The same value again: accepted, no change.
        let (r, changed) = s.set(&[("lo_m".into(), d(0.5))]);
        assert_eq!((r, changed.len()), (vec![Ok(())], 0));
    }

    #[test]
    fn set_parameters_takes_each_value_on_its_own() {
        let (s, _) = state();
        // hi_m = 0.2 is refused (below lo_m = 0.5 ... after the first); the third goes on.
        let (r, changed) = s.set(&[
            ("lo_m".into(), d(0.5)),
            ("hi_m".into(), d(0.2)),
            ("inner.gain".into(), d(2.0)),
        ]);
        assert!(r[0].is_ok() && r[1].is_err() && r[2].is_ok(), "{r:?}");
        assert_eq!(
            changed,
            vec![
                ("lo_m".to_string(), d(0.5)),
                ("inner.gain".to_string(), d(2.0))
            ]
        );
    }

    #[test]
    fn an_atomic_set_applies_all_or_nothing() {
        let (s, mut rx) = state();
        // Each alone is refused (lo 5 >= hi 1; hi 0.5... then lo 5), together they hold.
        let pair = [("lo_m".to_string(), d(5.0)), ("hi_m".to_string(), d(10.0))];
        assert!(set1(&s, "lo_m", d(5.0)).is_err());
        let changed = s.set_atomically(&pair).unwrap();
        assert_eq!(changed.len(), 2);
        let now = rx.borrow_and_update().clone();
        assert_eq!((now.lo_m, now.hi_m), (5.0, 10.0));
        // A pair whose first value is fine alone but whose whole is refused: nothing applies.
        let e = s
            .set_atomically(&[("inner.gain".into(), d(3.0)), ("hi_m".into(), d(1.0))])
            .unwrap_err();
        assert!(e.contains("must be below hi_m"), "{e}");
        let e = s
            .set_atomically(&[
                ("inner.gain".into(), d(3.0)),
                ("label".into(), ParameterValue::String("x".into())),
            ])
            .unwrap_err();
        assert!(e.contains("read-only"), "{e}");
        assert_eq!(
            s.get(&["inner.gain".into(), "hi_m".into()]),
            vec![d(1.0), d(10.0)]
        );
        assert!(!rx.has_changed().unwrap());
    }
}
