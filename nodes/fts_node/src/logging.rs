//! Logging: `tracing` to stderr with an env filter, the `log` output of ros2-client and RustDDS
//! bridged into it, and node logs forwarded to `/rosout`.

use ros2_client::{NodeLoggingHandle, RosoutRaw, ros2::LogLevel};
use std::sync::Mutex;
use tracing::{Event, Level, Subscriber};
use tracing_log::NormalizeEvent;
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

/// Where `/rosout` records go while the node exists. Cleared by [`detach_rosout`] before the DDS
/// participant is dropped: the handle holds a publisher, and a participant with a live publisher
/// is never dropped, so it would never announce that it leaves.
static ROSOUT: Mutex<Option<(NodeLoggingHandle, String)>> = Mutex::new(None);

struct RosoutLayer;

struct MessageVisitor(String);

impl tracing::field::Visit for MessageVisitor {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write as _;
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        // Records bridged from the `log` crate carry their real target in the normalized metadata.
        let normalized = event.normalized_metadata();
        let meta = normalized.as_ref().unwrap_or_else(|| event.metadata());
        // Only our own crates' records: RustDDS's internals stay on stderr.
        if meta.target().starts_with("rustdds") || meta.target().starts_with("ros2_client") {
            return;
        }
        // try_lock: publishing to /rosout may itself log; never re-enter.
        let Ok(guard) = ROSOUT.try_lock() else { return };
        let Some((handle, name)) = guard.as_ref() else {
            return;
        };
        let level = match *meta.level() {
            Level::ERROR => LogLevel::Error,
            Level::WARN => LogLevel::Warn,
            Level::INFO => LogLevel::Info,
            _ => LogLevel::Debug,
        };
        let mut v = MessageVisitor(String::new());
        event.record(&mut v);
        let Ok(now) = ros2_client::builtin_interfaces::Time::try_from(std::time::SystemTime::now())
        else {
            return;
        };
        handle.rosout_raw(
            now,
            level,
            name,
            &v.0,
            meta.file().unwrap_or(""),
            meta.module_path().unwrap_or(""),
            meta.line().unwrap_or(0),
        );
    }
}

/// Installs the subscriber. `level` is the `--log-level` value; `RUST_LOG` refines it.
pub fn init(level: Option<&str>, logger_levels: &[(String, String)], stdout: bool) {
    let to_filter = |level: &str| match level {
        "debug" => "debug",
        "warn" => "warn",
        "error" | "fatal" => "error",
        _ => "info",
    };
    let base = to_filter(level.unwrap_or("info"));
    // RustDDS is chatty (it warns about every fragmented sample): errors only unless RUST_LOG or
    // `--log-level rustdds:=LEVEL` asks.
    let level_of = |logger: &str, default: &str| {
        logger_levels
            .iter()
            .rev()
            .find(|(l, _)| l == logger)
            .map_or(default.to_string(), |(_, v)| to_filter(v).to_string())
    };
    let default = format!(
        "{base},rustdds={},ros2_client={}",
        level_of("rustdds", "error"),
        level_of("ros2_client", "warn")
    );
    // ros2-client repeats every /rosout record as a tracing event of its own (target
    // ros2_client::rosout): each line would be printed twice.
    const NO_ECHO: &str = "ros2_client::rosout=off";
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|s| EnvFilter::try_new(format!("{s},{NO_ECHO}")).ok())
        .unwrap_or_else(|| EnvFilter::new(format!("{default},{NO_ECHO}")));
    let fmt = stdout.then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .with_target(false)
    });
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(fmt)
        .with(RosoutLayer)
        .try_init();
}

/// Starts forwarding records to `/rosout` for node `name`.
pub fn attach_rosout(handle: NodeLoggingHandle, name: &str) {
    *ROSOUT.lock().unwrap_or_else(|e| e.into_inner()) = Some((handle, name.to_string()));
}

/// Stops forwarding to `/rosout` and releases the publisher.
pub fn detach_rosout() {
    *ROSOUT.lock().unwrap_or_else(|e| e.into_inner()) = None;
}
