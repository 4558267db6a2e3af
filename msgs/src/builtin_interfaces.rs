//! `builtin_interfaces`: time stamps and durations.

use serde::{Deserialize, Serialize};

/// [builtin_interfaces/Time](https://github.com/ros2/rcl_interfaces/blob/rolling/builtin_interfaces/msg/Time.msg).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    /// Seconds since the epoch (or since simulation start).
    pub sec: i32,
    /// Nanoseconds within the second, `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Time {
    /// Time from seconds (rounded to the nanosecond). Negative or non-finite input gives zero.
    pub fn from_secs_f64(secs: f64) -> Time {
        if !secs.is_finite() || secs <= 0.0 {
            return Time::default();
        }
        let total_ns = (secs * 1e9).round() as i128;
        Time {
            sec: (total_ns / 1_000_000_000).min(i32::MAX as i128) as i32,
            nanosec: (total_ns % 1_000_000_000) as u32,
        }
    }

    /// Time from nanoseconds since the epoch.
    pub fn from_nanos(ns: i64) -> Time {
        Time {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Seconds as `f64`.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// Whether `nanosec` is within the second (`< 1e9`), as builtin_interfaces requires; a
    /// message can carry any value.
    pub fn is_normalised(&self) -> bool {
        self.nanosec < 1_000_000_000
    }
}

/// [builtin_interfaces/Duration](https://github.com/ros2/rcl_interfaces/blob/rolling/builtin_interfaces/msg/Duration.msg).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    /// Whole seconds (may be negative).
    pub sec: i32,
    /// Nanoseconds added to `sec`, `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Duration {
    /// Duration from seconds (may be negative), rounded to the nanosecond.
    pub fn from_secs_f64(secs: f64) -> Duration {
        let ns = if secs.is_finite() {
            (secs * 1e9).round() as i64
        } else {
            0
        };
        Duration {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Seconds as `f64`.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

crate::ros_message!("builtin_interfaces", Time, Duration);
