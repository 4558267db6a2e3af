//! Which frame is due when: the node's frame schedule on its frame clock (the wall clock, or
//! `/clock` under `use_sim_time`), as a pure state machine.
//!
//! Frame k's scan starts at `k / frame_rate_hz` seconds after the clock's start and the frame is
//! due when its scan has ended, at `k / frame_rate_hz + scan_duration_s`. When the node falls
//! behind, the frames whose ends have passed are skipped (counted), not published late. A clock
//! that goes back (a simulation reset, a looping bag's `/clock`) is reported, so that the node
//! restarts its schedule from the clock's new time instead of waiting for the old one.

/// A clock that goes back by more than this many seconds behind the last frame's scan end is a
/// jump back (a simulation reset or a looping bag); less is taken as the jitter of two `/clock`
/// sources and waited out.
pub const CLOCK_JUMP_BACK_S: f64 = 1.0;

/// What [`FramePacer::due`] finds at a clock reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Due {
    /// No frame is due yet; the next one is due at this clock time \[s\].
    Wait {
        /// Clock time of the next frame's scan end \[s since the schedule's start\].
        until_s: f64,
    },
    /// Frame `k` is due (its scan has ended); `skipped` frames before it were not published.
    Frame {
        /// Frame index since the schedule's start.
        k: u64,
        /// Frames whose scan ends passed since the last frame, not published (node overrun).
        skipped: u64,
    },
    /// The clock is `by_s` seconds behind the last frame's scan end: the schedule must restart.
    JumpedBack {
        /// How far the clock is behind the last frame's scan end \[s\].
        by_s: f64,
    },
}

/// The frame schedule: frame k's scan is `[k / rate, k / rate + scan_duration]` on the clock.
#[derive(Clone, Debug)]
pub struct FramePacer {
    rate_hz: f64,
    scan_duration_s: f64,
    last_k: Option<u64>,
}

impl FramePacer {
    /// A schedule at `rate_hz` (> 0) of scans lasting `scan_duration_s` (≥ 0), no frame yet.
    pub fn new(rate_hz: f64, scan_duration_s: f64) -> Self {
        Self {
            rate_hz,
            scan_duration_s,
            last_k: None,
        }
    }

    /// Scan start of frame `k` \[s since the schedule's start\].
    pub fn start_s(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz
    }

    /// Scan end of frame `k` \[s since the schedule's start\].
    pub fn end_s(&self, k: u64) -> f64 {
        self.start_s(k) + self.scan_duration_s
    }

    /// Scan end of the next frame to publish \[s\].
    pub fn next_end_s(&self) -> f64 {
        self.end_s(self.last_k.map_or(0, |k| k + 1))
    }

    /// A clock reading below this is a jump back ([`Due::JumpedBack`]) \[s\]; −∞ before the
    /// first frame.
    pub fn jump_floor_s(&self) -> f64 {
        self.last_k
            .map_or(f64::NEG_INFINITY, |k| self.end_s(k) - CLOCK_JUMP_BACK_S)
    }

    /// The frame due at clock time `now_s`, if any. A due frame is taken: the next call waits for
    /// a later one.
    pub fn due(&mut self, now_s: f64) -> Due {
        if now_s < self.jump_floor_s() {
            return Due::JumpedBack {
                by_s: self.jump_floor_s() + CLOCK_JUMP_BACK_S - now_s,
            };
        }
        let next_end = self.next_end_s();
        if now_s < next_end {
            return Due::Wait { until_s: next_end };
        }
        // The latest frame whose scan has ended (at least the next one: now ≥ its end). The
        // product can round below an integer that the end test above passed: clamp.
        let latest = ((now_s - self.scan_duration_s) * self.rate_hz)
            .floor()
            .max(0.0) as u64;
        let first = self.last_k.map_or(0, |k| k + 1);
        let k = latest.max(first);
        self.last_k = Some(k);
        Due::Frame {
            k,
            skipped: k - first,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_due_at_their_scan_ends_in_order() {
        let mut p = FramePacer::new(10.0, 0.05);
        assert_eq!(p.due(0.0), Due::Wait { until_s: 0.05 });
        assert_eq!(p.due(0.0499), Due::Wait { until_s: 0.05 });
        assert_eq!(p.due(0.05), Due::Frame { k: 0, skipped: 0 });
        // Taken: the next is frame 1 at 0.15 s.
        assert_eq!(
            p.due(0.06),
            Due::Wait {
                until_s: p.end_s(1)
            }
        );
        for k in 1..1000u64 {
            let end = p.end_s(k);
            assert_eq!(p.next_end_s(), end);
            assert_eq!(
                p.due(end),
                Due::Frame { k, skipped: 0 },
                "frame {k} at {end} s"
            );
        }
    }

    #[test]
    fn an_overrun_skips_the_frames_whose_scans_ended_meanwhile() {
        let mut p = FramePacer::new(10.0, 0.05);
        assert_eq!(p.due(0.05), Due::Frame { k: 0, skipped: 0 });
        // Woken at 0.47 s: frames 1..=4 have ended (0.15 .. 0.45 s); 4 is published, 1..3 skipped.
        assert_eq!(p.due(0.47), Due::Frame { k: 4, skipped: 3 });
        assert_eq!(p.next_end_s(), p.end_s(5));
    }

    #[test]
    fn a_clock_that_goes_back_is_a_jump_beyond_the_tolerance_only() {
        let mut p = FramePacer::new(10.0, 0.05);
        assert!(matches!(p.due(100.05), Due::Frame { .. }));
        let last_end = p.end_s(1000);
        // Jitter of less than the tolerance is waited out.
        assert_eq!(
            p.due(last_end - 0.5 * CLOCK_JUMP_BACK_S),
            Due::Wait {
                until_s: p.end_s(1001)
            }
        );
        match p.due(2.0) {
            Due::JumpedBack { by_s } => assert!((by_s - (last_end - 2.0)).abs() < 1e-9),
            d => panic!("expected a jump back, got {d:?}"),
        }
        // A new schedule from the new time starts at frame 0.
        let mut q = FramePacer::new(10.0, 0.05);
        assert_eq!(q.due(0.05), Due::Frame { k: 0, skipped: 0 });
    }

    #[test]
    fn slow_rates_and_long_scans() {
        // A 0.001 Hz schedule (the lowest frame rate) with a 900 s scan.
        let mut p = FramePacer::new(0.001, 900.0);
        assert_eq!(p.due(899.0), Due::Wait { until_s: 900.0 });
        assert_eq!(p.due(900.0), Due::Frame { k: 0, skipped: 0 });
        assert_eq!(p.due(1899.0), Due::Wait { until_s: 1900.0 });
        assert_eq!(p.due(1900.0), Due::Frame { k: 1, skipped: 0 });
    }
}
