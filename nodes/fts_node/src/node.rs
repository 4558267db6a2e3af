//! The node runtime: creation from the command line, topics, parameters and shutdown.

use crate::args::{ParamSource, RosArgs, parse_ros_args};
use crate::diagnostics::Diagnostics;
use crate::param_service::{ParamState, Shared};
use crate::params::{self, NodeParams, ParamError, ParamMap, coerce, type_name};
use crate::qos::{self, Endpoint, Qos};
use anyhow::Context as _;
use fts_msgs::RosMessage;
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::diagnostic_msgs::DiagnosticArray;
use fts_msgs::std_msgs::Header;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, ParameterValue,
};
use std::collections::BTreeMap;
use std::future::Future;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use tokio::sync::watch;

/// Time a body that asked for [`FtsNode::graceful_shutdown`] gets after SIGINT/SIGTERM.
pub const GRACEFUL_SHUTDOWN: std::time::Duration = std::time::Duration::from_secs(10);

/// Default namespace of every fts_sensing node.
pub const DEFAULT_NAMESPACE: &str = "/fts";

/// A publisher of message type `M`.
pub struct Publisher<M: RosMessage> {
    inner: ros2_client::Publisher<M>,
    topic: String,
    diagnostics: Diagnostics,
}

impl<M: RosMessage> Publisher<M> {
    /// Publishes one message. A message that DDS could not take (a reliable reader's window
    /// full past the preset's wait) is counted in `/diagnostics` as `dropped.publish.<topic>` and
    /// returned as an error.
    pub fn publish(&self, message: M) -> anyhow::Result<()> {
        self.inner.publish(message).map_err(|e| {
            self.diagnostics
                .count(&format!("dropped.publish.{}", self.topic));
            anyhow::anyhow!("publishing on {}: {e:?}", self.topic)
        })
    }

    /// The resolved topic name (namespace and remappings applied).
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A subscription to message type `M`.
pub struct Subscription<M: RosMessage> {
    inner: ros2_client::Subscription<M>,
    topic: String,
    diagnostics: Diagnostics,
}

impl<M: RosMessage> Subscription<M> {
    /// Waits for the next message. Samples that fail to deserialise (malformed CDR) are counted
    /// in `/diagnostics` as `rejected.malformed.<topic>` and skipped.
    pub async fn recv(&self) -> M {
        loop {
            match self.inner.async_take().await {
                Ok((m, _info)) => return m,
                Err(e) => {
                    self.diagnostics.warn(
                        &format!("rejected.malformed.{}", self.topic),
                        format!("{e:?}"),
                    );
                }
            }
        }
    }

    /// Takes a waiting message without blocking, skipping (and counting) malformed ones.
    pub fn try_recv(&self) -> Option<M> {
        loop {
            match self.inner.take() {
                Ok(Some((m, _))) => return Some(m),
                Ok(None) => return None,
                Err(e) => self.diagnostics.warn(
                    &format!("rejected.malformed.{}", self.topic),
                    format!("{e:?}"),
                ),
            }
        }
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// Resolves a topic name as rcl does: absolute names stay, `~/x` is under the node's name,
/// relative names are under the namespace.
pub fn resolve_topic(name: &str, namespace: &str, node_name: &str) -> String {
    let ns = if namespace == "/" { "" } else { namespace };
    if name.starts_with('/') {
        name.to_string()
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node_name}/{rest}")
    } else if name == "~" {
        format!("{ns}/{node_name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// A running fts_sensing node: the ros2-client node plus typed parameters, remaps and
/// diagnostics.
pub struct FtsNode<P: NodeParams> {
    node: ros2_client::Node,
    name: String,
    namespace: String,
    args: RosArgs,
    shared: Arc<Mutex<Shared<P>>>,
    updates: watch::Receiver<P>,
    qos_overrides: BTreeMap<String, ParameterValue>,
    diagnostics: Diagnostics,
    shutdown: watch::Receiver<bool>,
    graceful: Arc<std::sync::atomic::AtomicBool>,
    /// Latest `/clock` [ns], or -1 before the first.
    sim_time_ns: Arc<std::sync::atomic::AtomicI64>,
}

impl<P: NodeParams> FtsNode<P> {
    /// Opts in to a graceful shutdown: on SIGINT/SIGTERM the returned receiver turns `true` and
    /// the node's body gets up to [`GRACEFUL_SHUTDOWN`] to finish (write a report, flush
    /// files) before it is dropped. Without this call the body is dropped at once.
    pub fn graceful_shutdown(&self) -> watch::Receiver<bool> {
        self.graceful
            .store(true, std::sync::atomic::Ordering::SeqCst);
        self.shutdown.clone()
    }

    /// The node's base name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The node's namespace.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// `/namespace/name`.
    pub fn fully_qualified_name(&self) -> String {
        resolve_topic(&self.name, &self.namespace, &self.name)
    }

    /// The current (validated) parameters.
    pub fn params(&self) -> P {
        self.shared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .typed
            .clone()
    }

    /// A receiver that changes whenever a dynamic parameter is set (`ros2 param set`).
    pub fn param_updates(&self) -> watch::Receiver<P> {
        self.updates.clone()
    }

    /// The node's diagnostics (published on `/diagnostics` once a second).
    pub fn diagnostics(&self) -> Diagnostics {
        self.diagnostics.clone()
    }

    /// Whether the `use_sim_time` parameter is true. It is fixed at start-up (the `/clock`
    /// subscription is made then): a run-time set is refused as read-only.
    pub fn use_sim_time(&self) -> bool {
        let s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        matches!(
            s.map.get("use_sim_time"),
            Some(ParameterValue::Boolean(true))
        )
    }

    /// Current ROS time: the latest `/clock` when `use_sim_time` is true (zero before the first
    /// clock message, as rclcpp), else the system clock.
    pub fn now(&self) -> Time {
        if self.use_sim_time() {
            Time::from_nanos(
                self.sim_time_ns
                    .load(std::sync::atomic::Ordering::SeqCst)
                    .max(0),
            )
        } else {
            Time::from_nanos(self.node.time_now_not_simulated().to_nanos())
        }
    }

    /// A header stamped now.
    pub fn header(&self, frame_id: &str) -> Header {
        Header::new(self.now(), frame_id)
    }

    /// The subscriptions discovered on `publisher`'s topic in the other participants of the
    /// domain (by topic name: one whose QoS does not match is counted too). For outputs
    /// that are only worth building while someone takes them (display clouds): a subscriber
    /// gets them from the first message published after its discovery, as it would from a
    /// publisher that always publishes.
    pub fn subscription_count<M: RosMessage>(&self, publisher: &Publisher<M>) -> usize {
        self.node.subscription_count(&publisher.topic)
    }

    /// Whether `publisher`'s topic has a subscription ([`Self::subscription_count`]), for an
    /// output built only while someone takes it. When it has none, the frame is counted in
    /// `/diagnostics` as `unsubscribed.<topic>` (as a refused message is as
    /// `dropped.publish.<topic>`).
    pub fn has_subscribers<M: RosMessage>(&self, publisher: &Publisher<M>) -> bool {
        let wanted = self.subscription_count(publisher) > 0;
        if !wanted {
            self.diagnostics
                .count(&format!("unsubscribed.{}", publisher.topic));
        }
        wanted
    }

    /// The underlying ros2-client node, for what this crate does not wrap.
    pub fn ros_node(&mut self) -> &mut ros2_client::Node {
        &mut self.node
    }

    /// Resolves a name and applies the `-r` remaps.
    pub fn resolve(&self, name: &str) -> String {
        let resolved = resolve_topic(name, &self.namespace, &self.name);
        for r in &self.args.remaps {
            if r.node.as_deref().is_some_and(|n| n != self.name) {
                continue;
            }
            if resolve_topic(&r.from, &self.namespace, &self.name) == resolved {
                return resolve_topic(&r.to, &self.namespace, &self.name);
            }
        }
        resolved
    }

    /// Resolves `name`, applies the QoS overrides for `endpoint` and creates the DDS topic.
    fn topic<M: RosMessage>(
        &mut self,
        name: &str,
        preset: Qos,
        endpoint: Endpoint,
    ) -> anyhow::Result<(
        ros2_client::dds::rustdds::Topic,
        ros2_client::QosProfile,
        String,
    )> {
        let resolved = self.resolve(name);
        let profile = qos::apply_overrides(
            preset.profile_for(endpoint),
            &resolved,
            endpoint,
            &self.qos_overrides,
        );
        let ros_name = Name::parse(&resolved)
            .map_err(|e| anyhow::anyhow!("invalid topic name '{resolved}': {e:?}"))?;
        let topic = self
            .node
            .create_topic(
                &ros_name,
                MessageTypeName::new(M::PACKAGE, M::NAME),
                &profile,
            )
            .with_context(|| format!("creating topic {resolved}"))?;
        Ok((topic, profile, resolved))
    }

    /// Creates a publisher on `name` (resolved and remapped) with a QoS preset, overridable by
    /// `qos_overrides.<topic>.publisher.*`.
    pub fn publisher<M: RosMessage>(
        &mut self,
        name: &str,
        preset: Qos,
    ) -> anyhow::Result<Publisher<M>> {
        let (topic, profile, resolved) = self.topic::<M>(name, preset, Endpoint::Publisher)?;
        let inner = self
            .node
            .create_publisher::<M>(&topic, Some(profile))
            .with_context(|| format!("creating publisher on {resolved}"))?;
        Ok(Publisher {
            inner,
            topic: resolved,
            diagnostics: self.diagnostics.clone(),
        })
    }

    /// Creates a subscription on `name` (resolved and remapped) with a QoS preset, overridable
    /// by `qos_overrides.<topic>.subscription.*`.
    pub fn subscription<M: RosMessage>(
        &mut self,
        name: &str,
        preset: Qos,
    ) -> anyhow::Result<Subscription<M>> {
        let (topic, profile, resolved) = self.topic::<M>(name, preset, Endpoint::Subscription)?;
        let inner = self
            .node
            .create_subscription::<M>(&topic, Some(profile))
            .with_context(|| format!("creating subscription on {resolved}"))?;
        Ok(Subscription {
            inner,
            topic: resolved,
            diagnostics: self.diagnostics.clone(),
        })
    }

    /// Publisher for `/tf` (reliable, keep last 100, as tf2's broadcaster).
    pub fn tf_publisher(&mut self) -> anyhow::Result<Publisher<fts_msgs::tf2_msgs::TFMessage>> {
        let key = "qos_overrides./tf.publisher.depth".to_string();
        self.qos_overrides
            .entry(key)
            .or_insert(ParameterValue::Integer(100));
        self.publisher("/tf", Qos::State)
    }

    /// Publisher for `/tf_static` (reliable, transient local, depth 1).
    pub fn tf_static_publisher(
        &mut self,
    ) -> anyhow::Result<Publisher<fts_msgs::tf2_msgs::TFMessage>> {
        self.publisher("/tf_static", Qos::Latched)
    }
}

/// Layers defaults, params files and `-p` assignments (in command-line order) into the
/// parameters of node `name` in `namespace`. Returns the flattened map (including
/// `use_sim_time` and `qos_overrides.*`) and the typed struct.
pub fn load_params<P: NodeParams>(
    args: &RosArgs,
    name: &str,
    namespace: &str,
) -> Result<(ParamMap, P), ParamError> {
    let mut map = params::flatten(&P::default())?;
    let mut extra = ParamMap::new();
    let mut apply = |pname: String,
                     value: ParameterValue,
                     wildcard: bool,
                     source: String|
     -> Result<(), ParamError> {
        if pname == "use_sim_time" {
            return match value {
                ParameterValue::Boolean(_) => {
                    extra.insert(pname, value);
                    Ok(())
                }
                other => Err(ParamError::WrongType {
                    name: pname,
                    value: format!("{other:?}"),
                    expected: "a bool".into(),
                    source_desc: source,
                }),
            };
        }
        if pname.starts_with("qos_overrides.") {
            qos::check_override(&pname, &value).map_err(ParamError::Invalid)?;
            extra.insert(pname, value);
            return Ok(());
        }
        match map.get(&pname) {
            None if wildcard => Ok(()),
            None => Err(ParamError::Unknown {
                name: pname,
                node: name.into(),
                source_desc: source,
            }),
            Some(declared) => match coerce(declared, &value) {
                Some(v) => {
                    map.insert(pname, v);
                    Ok(())
                }
                None => Err(ParamError::WrongType {
                    expected: type_name(declared).into(),
                    value: params::display_value(&value),
                    name: pname,
                    source_desc: source,
                }),
            },
        }
    };
    for src in &args.params {
        match src {
            ParamSource::File(path) => {
                for (pname, value, wildcard) in params::read_params_file(path, name, namespace)? {
                    apply(pname, value, wildcard, path.display().to_string())?;
                }
            }
            ParamSource::Assignment {
                node,
                name: pname,
                value,
            } => {
                if node.as_deref().is_some_and(|n| n != name) {
                    continue;
                }
                let yaml: serde_yaml_ng::Value = serde_yaml_ng::from_str(value)
                    .unwrap_or_else(|_| serde_yaml_ng::Value::String(value.clone()));
                let v = params::yaml_to_param(&yaml).ok_or_else(|| ParamError::WrongType {
                    name: pname.clone(),
                    value: value.clone(),
                    expected: "a scalar or an array of scalars".into(),
                    source_desc: "-p".into(),
                })?;
                apply(pname.clone(), v, false, "-p".into())?;
            }
        }
    }
    let typed = params::unflatten::<P>(&map)?;
    // Every ROS node has use_sim_time (false unless given).
    map.insert("use_sim_time".into(), ParameterValue::Boolean(false));
    map.extend(extra);
    Ok((map, typed))
}

fn domain_id() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => anyhow::bail!("ROS_DOMAIN_ID='{s}' is not a domain id (0..=232)"),
        },
    }
}

fn localhost_only() -> bool {
    let on = |k: &str, v: &str| std::env::var(k).is_ok_and(|x| x.eq_ignore_ascii_case(v));
    on("FTS_DDS_LOCALHOST_ONLY", "1")
        || on("ROS_LOCALHOST_ONLY", "1")
        || on("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
}

fn make_context() -> anyhow::Result<Context> {
    let domain = domain_id()?;
    if localhost_only() {
        use ros2_client::dds::rustdds::DomainParticipantBuilder;
        let dp = DomainParticipantBuilder::new(domain)
            .with_only_networks([std::net::IpAddr::from([127, 0, 0, 1])])
            .build()
            .context("creating the DDS participant on 127.0.0.1")?;
        Ok(Context::from_domain_participant(dp)?)
    } else {
        Ok(
            Context::with_options(ContextOptions::new().domain_id(domain))
                .context("creating the DDS participant")?,
        )
    }
}

fn usage(default_name: &str) -> String {
    format!(
        "usage: {default_name} [--ros-args [-r __node:=NAME] [-r __ns:=/NS] [-r FROM:=TO]... \
         [-p NAME:=VALUE]... [--params-file FILE]... [--log-level LEVEL]]\n\
         A node of the fts_sensing suite; default node name '{default_name}', namespace '{DEFAULT_NAMESPACE}'.\n\
         Parameters: see config/{default_name}.yaml. Environment: ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY, RUST_LOG."
    )
}

fn build_node<P: NodeParams>(
    context: &Context,
    default_name: &str,
    args: RosArgs,
    shutdown: watch::Receiver<bool>,
) -> anyhow::Result<FtsNode<P>> {
    let name = args.node_name(default_name);
    let namespace = args.namespace(default_name, DEFAULT_NAMESPACE);
    let (map, typed) =
        load_params::<P>(&args, &name, &namespace).map_err(|e| anyhow::anyhow!("{e}"))?;
    let shared = Arc::new(Mutex::new(Shared {
        map: map.clone(),
        typed: typed.clone(),
    }));
    let (tx, updates) = watch::channel(typed);
    let qos_overrides: BTreeMap<String, ParameterValue> = map
        .iter()
        .filter(|(k, _)| k.starts_with("qos_overrides."))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();

    // The parameter services are ours (`param_service`): ros2-client's store would give every
    // parameter a default descriptor, apply an atomic set value by value and list no prefixes.
    // Its store holds the start-up values only.
    let mut options = NodeOptions::new()
        .enable_rosout(!args.disable_rosout)
        .start_parameter_services(false)
        .allow_undeclared_parameters(true);
    for (k, v) in &map {
        options = options.declare_parameter(k, v.clone());
    }
    let node_name = NodeName::new(&namespace, &name)
        .map_err(|e| anyhow::anyhow!("invalid node name {namespace}/{name}: {e:?}"))?;
    let mut node = context
        .new_node(node_name, options)
        .context("creating the ROS node")?;
    let fqn = resolve_topic(&name, &namespace, &name);
    crate::param_service::start(
        context,
        &mut node,
        &fqn,
        Arc::new(ParamState::new(Arc::clone(&shared), tx)),
    )?;
    let diagnostics = Diagnostics::new(fqn.clone());
    Ok(FtsNode {
        node,
        name,
        namespace,
        args,
        shared,
        updates,
        qos_overrides,
        diagnostics,
        shutdown,
        graceful: Arc::new(std::sync::atomic::AtomicBool::new(false)),
        sim_time_ns: Arc::new(std::sync::atomic::AtomicI64::new(-1)),
    })
}

/// Runs a node: parses the command line, loads and validates parameters, creates the node and
/// runs `body` until it returns or SIGINT/SIGTERM arrives. Any command-line or parameter
/// problem is one line on stderr and exit code 2; a failing body exits 1.
pub fn main<P, F, Fut>(default_name: &str, body: F) -> ExitCode
where
    P: NodeParams,
    F: FnOnce(FtsNode<P>) -> Fut,
    Fut: Future<Output = anyhow::Result<()>>,
{
    let args = match parse_ros_args(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{default_name}: error: {e}");
            return ExitCode::from(2);
        }
    };
    if args.help {
        println!("{}", usage(default_name));
        return ExitCode::SUCCESS;
    }
    let name = args.node_name(default_name);
    let namespace = args.namespace(default_name, DEFAULT_NAMESPACE);
    crate::logging::init(
        args.node_log_level(&name, &namespace),
        &args.logger_levels,
        !args.disable_stdout,
    );
    // Parameter problems are found before any DDS traffic.
    match load_params::<P>(&args, &name, &namespace) {
        Err(e) => {
            eprintln!("{name}: error: {e}");
            return ExitCode::from(2);
        }
        Ok((_, typed)) => {
            if let Err(e) = typed.check_resources() {
                eprintln!("{name}: error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{name}: error: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let context = match make_context() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let result = runtime.block_on(async {
        let (shutdown_tx, shutdown_rx) = watch::channel(false);
        let mut node = build_node::<P>(&context, default_name, args, shutdown_rx)?;
        let graceful = Arc::clone(&node.graceful);
        crate::logging::attach_rosout(node.node.logging_handle(), &node.name);
        let spinner = node.node.spinner().context("starting the node spinner")?;
        tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::error!("node spinner stopped: {e:?}");
            }
        });
        // ros2-client's own /clock reader uses the type builtin_interfaces/Time, which does not
        // match rosgraph_msgs/Clock publishers: keep our own simulated clock. Only with
        // use_sim_time (fixed at start-up): the two readers' types conflict in the participant
        // (RustDDS logs an inconsistent topic), which a node on the system clock need not show.
        if node.use_sim_time() {
            let clock =
                node.subscription::<fts_msgs::rosgraph_msgs::Clock>("/clock", Qos::Sensor)?;
            let sim_time = Arc::clone(&node.sim_time_ns);
            tokio::spawn(async move {
                loop {
                    let c = clock.recv().await;
                    sim_time.store(c.clock.as_nanos(), std::sync::atomic::Ordering::SeqCst);
                }
            });
        }
        let diag_pub = node.publisher::<DiagnosticArray>("/diagnostics", Qos::State)?;
        let diagnostics = node.diagnostics();
        let fqn = node.fully_qualified_name();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
            loop {
                tick.tick().await;
                let stamp = Time::try_from_system_now();
                let _ = diag_pub.publish(diagnostics.to_message(Header::new(stamp, ""), &fqn));
            }
        });
        tracing::info!(
            "node {} up on ROS domain {}",
            node.fully_qualified_name(),
            context.domain_id()
        );
        // A body busy in a long computation (a frame of a huge raster, a matcher at its
        // iteration limit) is not polled, so the select below cannot see the signal. A worker
        // thread watches for it too and ends the process if the node has not stopped in time.
        tokio::spawn(async {
            let s = shutdown_signal().await;
            let limit = GRACEFUL_SHUTDOWN + std::time::Duration::from_secs(3);
            std::thread::spawn(move || {
                std::thread::sleep(limit);
                eprintln!("did not stop within {limit:?} of {s} (busy in a computation): exiting");
                std::process::exit(1);
            });
        });
        let body = body(node);
        tokio::pin!(body);
        tokio::select! {
            r = &mut body => r,
            s = shutdown_signal() => {
                tracing::info!("{s}: shutting down");
                if graceful.load(std::sync::atomic::Ordering::SeqCst) {
                    let _ = shutdown_tx.send(true);
                    match tokio::time::timeout(GRACEFUL_SHUTDOWN, &mut body).await {
                        Ok(r) => r,
                        Err(_) => {
                            tracing::warn!("did not finish within {GRACEFUL_SHUTDOWN:?} of {s}");
                            Ok(())
                        }
                    }
                } else {
                    Ok(())
                }
            }
        }
    });
    // Dropping the runtime ends the spinner and every task; then the participant goes, and
    // RustDDS announces to its peers that this node has left.
    runtime.shutdown_timeout(std::time::Duration::from_millis(500));
    crate::logging::detach_rosout();
    // The node is gone: ros2-client has published the participant's node list without it (and
    // RustDDS its endpoint disposals). Give the event loop a moment to put them on the wire before
    // the participant stops, so peers see the node leave now rather than at lease expiry.
    std::thread::sleep(std::time::Duration::from_millis(300));
    drop(context);
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn shutdown_signal() -> &'static str {
    use tokio::signal::unix::{SignalKind, signal};
    let (Ok(mut int), Ok(mut term)) = (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) else {
        // Without signal handlers, Ctrl-C still ends the process (without the DDS goodbye).
        return std::future::pending().await;
    };
    tokio::select! {
        _ = int.recv() => "SIGINT",
        _ = term.recv() => "SIGTERM",
    }
}

trait SystemNow {
    fn try_from_system_now() -> Time;
}

impl SystemNow for Time {
    fn try_from_system_now() -> Time {
        let ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i64)
            .unwrap_or(0);
        Time::from_nanos(ns)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::args::parse_ros_args;
    use serde::{Deserialize, Serialize};

    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(default, deny_unknown_fields)]
    struct P {
        rate_hz: f64,
        label: String,
    }
    impl Default for P {
        fn default() -> Self {
            P {
                rate_hz: 10.0,
                label: "a".into(),
            }
        }
    }
    impl NodeParams for P {
        fn validate(&self) -> Result<(), String> {
            if self.rate_hz <= 0.0 {
                return Err(format!("rate_hz = {}: must be > 0", self.rate_hz));
            }
            Ok(())
        }
    }

    #[test]
    fn topic_resolution() {
        assert_eq!(
            resolve_topic("scanner/range", "/fts", "n"),
            "/fts/scanner/range"
        );
        assert_eq!(resolve_topic("/joint_states", "/fts", "n"), "/joint_states");
        assert_eq!(resolve_topic("~/debug", "/fts", "n"), "/fts/n/debug");
        assert_eq!(resolve_topic("x", "/", "n"), "/x");
    }

    #[test]
    fn layering_in_command_line_order() {
        let a = parse_ros_args([
            "--ros-args",
            "-p",
            "rate_hz:=5",
            "-p",
            "label:=b",
            "-p",
            "use_sim_time:=true",
        ])
        .unwrap();
        let (map, p) = load_params::<P>(&a, "n", "/fts").unwrap();
        assert_eq!(
            p,
            P {
                rate_hz: 5.0,
                label: "b".into()
            }
        );
        assert_eq!(map["use_sim_time"], ParameterValue::Boolean(true));
        let a = parse_ros_args(["--ros-args", "-p", "other:rate_hz:=5"]).unwrap();
        assert_eq!(load_params::<P>(&a, "n", "/fts").unwrap().1, P::default());
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = |argv: &[&str]| {
            let a = parse_ros_args(argv.iter().copied()).unwrap();
            load_params::<P>(&a, "n", "/fts").unwrap_err().to_string()
        };
        assert_eq!(
            e(&["--ros-args", "-p", "rate_hz:=-1.0"]),
            "invalid parameter rate_hz = -1: must be > 0"
        );
        assert!(
            e(&["--ros-args", "-p", "nope:=1"]).starts_with("unknown parameter 'nope' for node n")
        );
        assert!(e(&["--ros-args", "-p", "rate_hz:=fast"]).contains("expected a double"));
        assert!(
            e(&[
                "--ros-args",
                "-p",
                "qos_overrides./fts/x.publisher.reliability:=maybe"
            ])
            .contains("must be one of")
        );
    }
}
