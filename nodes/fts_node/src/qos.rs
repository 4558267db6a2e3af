//! QoS presets of the suite and their per-topic overrides.
//!
//! Overrides use the ROS 2 convention of rclcpp's `QosOverridingOptions`: read-only parameters
//! `qos_overrides./fts/scanner/range.publisher.reliability` (`reliable` | `best_effort`),
//! `...durability` (`volatile` | `transient_local`), `...history` (`keep_last` | `keep_all`) and
//! `...depth` (integer > 0), with `subscription` in place of `publisher` for subscriptions.

use ros2_client::ParameterValue;
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use std::collections::BTreeMap;
use std::time::Duration;

/// The suite's QoS presets (REP-2003 for sensor data).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// Sensor data (images, point clouds, scan metadata), as REP-2003 asks of drivers and their
    /// consumers: published reliable (so that a default reliable subscriber, RViz or `ros2
    /// topic echo`, receives it, and a best-effort one too), subscribed best effort (the
    /// latest frame matters, not every one); volatile, keep last 5 either way.
    Sensor,
    /// Reliable, volatile, keep last 10: estimates, reports, feature maps.
    State,
    /// Reliable, transient local, depth 1: small latched data (`/tf_static`, stop flags).
    Latched,
}

impl Qos {
    /// The profile of the preset for a publisher or a subscription (they differ for
    /// [`Qos::Sensor`] only).
    pub fn profile_for(self, endpoint: Endpoint) -> QosProfile {
        match (self, endpoint) {
            (Qos::Sensor, Endpoint::Publisher) => {
                Qos::State.profile().history(History::KeepLast { depth: 5 })
            }
            _ => self.profile(),
        }
    }

    /// The profile of the preset (a subscription's; see [`Qos::profile_for`]).
    pub fn profile(self) -> QosProfile {
        let reliable = Reliability::Reliable {
            // A slow reliable reader must not stall a pipeline stage for long.
            when_full: WhenFull::Wait(Duration::from_millis(5)),
        };
        match self {
            Qos::Sensor => QosProfile::subscription_default()
                .reliability(Reliability::BestEffort)
                .history(History::KeepLast { depth: 5 }),
            Qos::State => QosProfile::subscription_default()
                .reliability(reliable)
                .history(History::KeepLast { depth: 10 }),
            Qos::Latched => QosProfile::subscription_default()
                .reliability(reliable)
                .durability(Durability::TransientLocal)
                .history(History::KeepLast { depth: 1 }),
        }
    }
}

/// Whether an endpoint publishes or subscribes (the override key's middle part).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// A publisher.
    Publisher,
    /// A subscription.
    Subscription,
}

impl Endpoint {
    fn key(self) -> &'static str {
        match self {
            Endpoint::Publisher => "publisher",
            Endpoint::Subscription => "subscription",
        }
    }
}

/// Checks one `qos_overrides.*` parameter; the error names it and the allowed values.
pub fn check_override(name: &str, value: &ParameterValue) -> Result<(), String> {
    let Some(rest) = name.strip_prefix("qos_overrides.") else {
        return Err(format!("'{name}' is not a QoS override"));
    };
    let policy = rest.rsplit('.').next().unwrap_or("");
    let endpoint = rest.rsplit('.').nth(1).unwrap_or("");
    if !matches!(endpoint, "publisher" | "subscription") {
        return Err(format!(
            "QoS override '{name}': expected qos_overrides.<topic>.<publisher|subscription>.<policy>"
        ));
    }
    let s = match value {
        ParameterValue::String(s) => s.as_str(),
        ParameterValue::Integer(d) if policy == "depth" => {
            return if *d > 0 {
                Ok(())
            } else {
                Err(format!("QoS override '{name}' = {d}: depth must be > 0"))
            };
        }
        other => return Err(format!("QoS override '{name}' = {other:?}: wrong type")),
    };
    let allowed: &[&str] = match policy {
        "reliability" => &["reliable", "best_effort"],
        "durability" => &["volatile", "transient_local"],
        "history" => &["keep_last", "keep_all"],
        _ => {
            return Err(format!(
                "QoS override '{name}': unknown policy '{policy}' (reliability, durability, history, depth)"
            ));
        }
    };
    if allowed.contains(&s) {
        Ok(())
    } else {
        Err(format!(
            "QoS override '{name}' = '{s}': must be one of {}",
            allowed.join(", ")
        ))
    }
}

/// Applies the overrides for `topic` (fully resolved) to `profile`.
pub fn apply_overrides(
    mut profile: QosProfile,
    topic: &str,
    endpoint: Endpoint,
    overrides: &BTreeMap<String, ParameterValue>,
) -> QosProfile {
    let key = |policy: &str| format!("qos_overrides.{topic}.{}.{policy}", endpoint.key());
    let reliable = Reliability::Reliable {
        when_full: WhenFull::Wait(Duration::from_millis(5)),
    };
    if let Some(ParameterValue::String(s)) = overrides.get(&key("reliability")) {
        profile = profile.reliability(if s == "best_effort" {
            Reliability::BestEffort
        } else {
            reliable
        });
    }
    if let Some(ParameterValue::String(s)) = overrides.get(&key("durability")) {
        profile = profile.durability(if s == "transient_local" {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        });
    }
    let depth = match overrides.get(&key("depth")) {
        Some(ParameterValue::Integer(d)) if *d > 0 => Some(*d as usize),
        _ => None,
    };
    match overrides.get(&key("history")) {
        Some(ParameterValue::String(s)) if s == "keep_all" => {
            profile = profile.history(History::KeepAll)
        }
        _ => {
            if let Some(depth) = depth {
                profile = profile.history(History::KeepLast { depth });
            }
        }
    }
    profile
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets() {
        assert_eq!(Qos::Sensor.profile().reliability, Reliability::BestEffort);
        // REP-2003: sensor data is published reliable, read best effort.
        let sensor_pub = Qos::Sensor.profile_for(Endpoint::Publisher);
        assert!(matches!(
            sensor_pub.reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(sensor_pub.history, History::KeepLast { depth: 5 });
        assert_eq!(sensor_pub.durability, Durability::Volatile);
        assert_eq!(
            Qos::Sensor.profile_for(Endpoint::Subscription),
            Qos::Sensor.profile()
        );
        assert_eq!(
            Qos::State.profile_for(Endpoint::Publisher),
            Qos::State.profile()
        );
        assert_eq!(
            Qos::Sensor.profile().history,
            History::KeepLast { depth: 5 }
        );
        assert!(matches!(
            Qos::State.profile().reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(
            Qos::Latched.profile().durability,
            Durability::TransientLocal
        );
        assert_eq!(
            Qos::Latched.profile().history,
            History::KeepLast { depth: 1 }
        );
    }

    #[test]
    fn overrides_apply_and_check() {
        let mut o = BTreeMap::new();
        o.insert(
            "qos_overrides./fts/a.publisher.reliability".to_string(),
            ParameterValue::String("reliable".into()),
        );
        o.insert(
            "qos_overrides./fts/a.publisher.depth".to_string(),
            ParameterValue::Integer(3),
        );
        let p = apply_overrides(Qos::Sensor.profile(), "/fts/a", Endpoint::Publisher, &o);
        assert!(matches!(p.reliability, Reliability::Reliable { .. }));
        assert_eq!(p.history, History::KeepLast { depth: 3 });
        let untouched =
            apply_overrides(Qos::Sensor.profile(), "/fts/a", Endpoint::Subscription, &o);
        assert_eq!(untouched, Qos::Sensor.profile());
        assert!(
            check_override(
                "qos_overrides./x.publisher.reliability",
                &ParameterValue::String("sometimes".into())
            )
            .is_err()
        );
        assert!(
            check_override(
                "qos_overrides./x.reader.reliability",
                &ParameterValue::String("reliable".into())
            )
            .is_err()
        );
        assert!(
            check_override(
                "qos_overrides./x.publisher.depth",
                &ParameterValue::Integer(0)
            )
            .is_err()
        );
        assert!(
            check_override(
                "qos_overrides./x.subscription.history",
                &ParameterValue::String("keep_all".into())
            )
            .is_ok()
        );
    }
}
