//! A node's `/diagnostics` status: counters of dropped and rejected inputs, rates and problems.
//!
//! [`Diagnostics`] is a cheap, cloneable handle. The node runtime publishes its state once a
//! second as one `diagnostic_msgs/DiagnosticStatus` named after the node.

use fts_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use fts_msgs::std_msgs::Header;
use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How long a reported problem keeps the status at WARN or ERROR.
const PROBLEM_HOLD: Duration = Duration::from_secs(5);
/// Window over which rates are measured.
const RATE_WINDOW: Duration = Duration::from_secs(5);

#[derive(Default)]
struct State {
    counters: BTreeMap<String, u64>,
    values: BTreeMap<String, String>,
    rates: BTreeMap<String, VecDeque<Instant>>,
    problem: Option<(u8, String, Instant)>,
}

/// Shared diagnostics of one node.
#[derive(Clone, Default)]
pub struct Diagnostics {
    name: Arc<String>,
    state: Arc<Mutex<State>>,
}

impl Diagnostics {
    /// Diagnostics reported under `name` (the node's fully-qualified name).
    pub fn new(name: impl Into<String>) -> Diagnostics {
        Diagnostics {
            name: Arc::new(name.into()),
            state: Arc::default(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock cannot leave the counters inconsistent: recover.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds one to counter `key`.
    pub fn count(&self, key: &str) {
        self.add(key, 1);
    }

    /// Adds `n` to counter `key`.
    pub fn add(&self, key: &str, n: u64) {
        *self.lock().counters.entry(key.to_string()).or_default() += n;
    }

    /// The value of counter `key` (0 if never counted).
    pub fn counter(&self, key: &str) -> u64 {
        self.lock().counters.get(key).copied().unwrap_or(0)
    }

    /// Sets a reported value.
    pub fn set(&self, key: &str, value: impl ToString) {
        self.lock()
            .values
            .insert(key.to_string(), value.to_string());
    }

    /// Records one event of a rate (reported as `<key>_rate_hz`).
    pub fn tick(&self, key: &str) {
        let now = Instant::now();
        let mut s = self.lock();
        let q = s.rates.entry(key.to_string()).or_default();
        q.push_back(now);
        while q
            .front()
            .is_some_and(|t| now.duration_since(*t) > RATE_WINDOW)
        {
            q.pop_front();
        }
    }

    /// Counts `key` and raises the status to WARN with `message` for a few seconds. Logged at
    /// most once a second per key by the caller's tracing, so per-frame problems do not flood.
    pub fn warn(&self, key: &str, message: impl Into<String>) {
        self.problem(DiagnosticStatus::WARN, key, message.into());
    }

    /// Like [`Self::warn`] at ERROR level.
    pub fn error(&self, key: &str, message: impl Into<String>) {
        self.problem(DiagnosticStatus::ERROR, key, message.into());
    }

    fn problem(&self, level: u8, key: &str, message: String) {
        let now = Instant::now();
        let mut s = self.lock();
        *s.counters.entry(key.to_string()).or_default() += 1;
        let replace = match &s.problem {
            Some((l, _, t)) => level >= *l || now.duration_since(*t) > PROBLEM_HOLD,
            None => true,
        };
        if replace {
            s.problem = Some((level, format!("{key}: {message}"), now));
        }
    }

    /// The status as a message, with `hardware_id` and a header stamp.
    pub fn to_message(&self, header: Header, hardware_id: &str) -> DiagnosticArray {
        let now = Instant::now();
        let mut s = self.lock();
        let mut values: Vec<KeyValue> = s
            .counters
            .iter()
            .map(|(k, v)| KeyValue {
                key: k.clone(),
                value: v.to_string(),
            })
            .collect();
        values.extend(s.values.iter().map(|(k, v)| KeyValue {
            key: k.clone(),
            value: v.clone(),
        }));
        for (k, q) in s.rates.iter_mut() {
            while q
                .front()
                .is_some_and(|t| now.duration_since(*t) > RATE_WINDOW)
            {
                q.pop_front();
            }
            let hz = match (q.front(), q.back()) {
                (Some(a), Some(b)) if q.len() > 1 && b > a => {
                    (q.len() - 1) as f64 / b.duration_since(*a).as_secs_f64()
                }
                _ => 0.0,
            };
            values.push(KeyValue {
                key: format!("{k}_rate_hz"),
                value: format!("{hz:.2}"),
            });
        }
        let (level, message) = match &s.problem {
            Some((l, m, t)) if now.duration_since(*t) <= PROBLEM_HOLD => (*l, m.clone()),
            _ => (DiagnosticStatus::OK, "ok".to_string()),
        };
        DiagnosticArray {
            header,
            status: vec![DiagnosticStatus {
                level,
                name: self.name.to_string(),
                message,
                hardware_id: hardware_id.to_string(),
                values,
            }],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_values_and_levels() {
        let d = Diagnostics::new("/fts/test");
        d.count("dropped.bad_encoding");
        d.add("dropped.bad_encoding", 2);
        d.set("frames", 7);
        let m = d.to_message(Header::default(), "sim");
        let st = &m.status[0];
        assert_eq!(st.level, DiagnosticStatus::OK);
        assert!(
            st.values
                .iter()
                .any(|kv| kv.key == "dropped.bad_encoding" && kv.value == "3")
        );
        d.warn("rejected.nan", "range image has NaN stamps");
        let st = d.to_message(Header::default(), "sim").status.remove(0);
        assert_eq!(st.level, DiagnosticStatus::WARN);
        assert!(st.message.contains("rejected.nan"));
        assert_eq!(d.counter("rejected.nan"), 1);
    }
}
