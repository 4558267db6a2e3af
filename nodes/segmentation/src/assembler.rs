//! Matching the four scanner topics of one frame by stamp (for the node): a bounded buffer of
//! incomplete frames; every message that cannot become part of a frame is counted.

use fts_msgs::builtin_interfaces::Time;
use fts_msgs::msg::ScanInfo;
use fts_msgs::sensor_msgs::Image;
use std::collections::BTreeMap;

/// The four messages of one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameMessages {
    /// `scanner/range`.
    pub range: Option<Image>,
    /// `scanner/range_sigma`.
    pub range_sigma: Option<Image>,
    /// `scanner/reflectance`.
    pub reflectance: Option<Image>,
    /// `scanner/scan_info`.
    pub scan_info: Option<ScanInfo>,
}

impl FrameMessages {
    fn complete(&self) -> bool {
        self.range.is_some()
            && self.range_sigma.is_some()
            && self.reflectance.is_some()
            && self.scan_info.is_some()
    }
}

/// Counters of the assembler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssemblerCounters {
    /// Incomplete frames evicted because the buffer was full.
    pub dropped_incomplete: u64,
    /// Messages older than the last completed frame (arrived too late).
    pub dropped_late: u64,
    /// Messages for a stamp that already had that topic (the earlier one is replaced).
    pub duplicates: u64,
    /// Frames completed.
    pub completed: u64,
    /// Incomplete frames dropped since the last completed one (0 after each completion): a run
    /// of them means the parts of a frame never match (stamps that differ, a topic missing).
    pub dropped_since_completed: u64,
    /// Stamps that jumped back by more than [`FrameAssembler::STAMP_JUMP_S`] from the last
    /// completed frame (a clock reset, a rosbag loop, a publisher restarted, or one frame
    /// stamped in the future before): matching restarted from that message.
    pub stamp_jumps: u64,
}

/// Which topic a message came from.
#[derive(Clone, Debug)]
pub enum TopicMessage {
    /// Range image.
    Range(Image),
    /// Range sigma image.
    RangeSigma(Image),
    /// Reflectance image.
    Reflectance(Image),
    /// Scan info (boxed: it is much larger than an image header).
    ScanInfo(Box<ScanInfo>),
}

/// Bounded stamp-matching buffer.
#[derive(Clone, Debug)]
pub struct FrameAssembler {
    max_pending: usize,
    pending: BTreeMap<(i32, u32), FrameMessages>,
    last_completed: Option<(i32, u32)>,
    /// Counters for diagnostics.
    pub counters: AssemblerCounters,
}

impl FrameAssembler {
    /// A message older than the last completed frame by more than this \[s\] is not a late
    /// part of an earlier frame (a keep-last stream delivers those within a few frames) but a
    /// jump of the publisher's clock: the assembler starts over from it instead of dropping
    /// every frame from then on.
    pub const STAMP_JUMP_S: f64 = 5.0;

    /// An assembler holding at most `max_pending` incomplete frames (at least 1).
    pub fn new(max_pending: usize) -> Self {
        Self {
            max_pending: max_pending.max(1),
            pending: BTreeMap::new(),
            last_completed: None,
            counters: AssemblerCounters::default(),
        }
    }

    /// Adds one message; returns the frame it completes, if any. Incomplete frames older than a
    /// completed one are dropped (and counted): their missing messages will not come any more on
    /// a keep-last best-effort stream.
    pub fn push(&mut self, msg: TopicMessage) -> Option<FrameMessages> {
        let t: Time = match &msg {
            TopicMessage::Range(m) | TopicMessage::RangeSigma(m) | TopicMessage::Reflectance(m) => {
                m.header.stamp
            }
            TopicMessage::ScanInfo(m) => m.header.stamp,
        };
        let key = (t.sec, t.nanosec);
        if let Some(l) = self.last_completed.filter(|&l| key <= l) {
            let back_s =
                (f64::from(l.0) - f64::from(key.0)) + (f64::from(l.1) - f64::from(key.1)) * 1e-9;
            if back_s <= Self::STAMP_JUMP_S {
                self.counters.dropped_late += 1;
                return None;
            }
            // The clock jumped back: what is pending belongs to the old time line.
            self.counters.stamp_jumps += 1;
            self.counters.dropped_incomplete += self.pending.len() as u64;
            self.counters.dropped_since_completed += self.pending.len() as u64;
            self.pending.clear();
            self.last_completed = None;
        }
        let entry = self.pending.entry(key).or_default();
        let dup = match msg {
            TopicMessage::Range(m) => entry.range.replace(m).is_some(),
            TopicMessage::RangeSigma(m) => entry.range_sigma.replace(m).is_some(),
            TopicMessage::Reflectance(m) => entry.reflectance.replace(m).is_some(),
            TopicMessage::ScanInfo(m) => entry.scan_info.replace(*m).is_some(),
        };
        if dup {
            self.counters.duplicates += 1;
        }
        if entry.complete() {
            let frame = self.pending.remove(&key);
            // Older incomplete frames can no longer complete.
            let older: Vec<_> = self.pending.range(..key).map(|(k, _)| *k).collect();
            for k in older {
                self.pending.remove(&k);
                self.counters.dropped_incomplete += 1;
            }
            self.last_completed = Some(key);
            self.counters.completed += 1;
            self.counters.dropped_since_completed = 0;
            return frame;
        }
        while self.pending.len() > self.max_pending {
            if let Some((&k, _)) = self.pending.iter().next() {
                self.pending.remove(&k);
                self.counters.dropped_incomplete += 1;
                self.counters.dropped_since_completed += 1;
            }
        }
        None
    }

    /// Incomplete frames held.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn img(sec: i32) -> Image {
        let mut i = Image::default();
        i.header.stamp.sec = sec;
        i
    }
    fn info(sec: i32) -> ScanInfo {
        let mut i = ScanInfo::default();
        i.header.stamp.sec = sec;
        i
    }

    #[test]
    fn completes_in_any_order_and_counts_drops() {
        let mut a = FrameAssembler::new(2);
        assert!(a.push(TopicMessage::ScanInfo(Box::new(info(1)))).is_none());
        assert!(a.push(TopicMessage::Range(img(2))).is_none());
        assert!(a.push(TopicMessage::Range(img(1))).is_none());
        assert!(a.push(TopicMessage::Reflectance(img(1))).is_none());
        let f = a.push(TopicMessage::RangeSigma(img(1))).unwrap();
        assert_eq!(f.scan_info.unwrap().header.stamp.sec, 1);
        assert_eq!(a.counters.completed, 1);
        // Late message for a completed stamp.
        assert!(a.push(TopicMessage::Range(img(1))).is_none());
        assert_eq!(a.counters.dropped_late, 1);
        // Buffer bound: stamps 2, 3, 4 pending with capacity 2 -> stamp 2 evicted.
        a.push(TopicMessage::Range(img(3)));
        a.push(TopicMessage::Range(img(4)));
        assert_eq!(a.pending(), 2);
        assert_eq!(a.counters.dropped_incomplete, 1);
        // Completing 4 drops the older incomplete 3.
        a.push(TopicMessage::RangeSigma(img(4)));
        a.push(TopicMessage::Reflectance(img(4)));
        a.push(TopicMessage::Range(img(4)));
        assert_eq!(a.counters.duplicates, 1);
        assert!(a.push(TopicMessage::ScanInfo(Box::new(info(4)))).is_some());
        assert_eq!(a.counters.dropped_incomplete, 2);
        assert_eq!(a.pending(), 0);
        // Evictions without a completion in between run up; a completion resets the run.
        assert_eq!(a.counters.dropped_since_completed, 0);
        for sec in 10..14 {
            a.push(TopicMessage::Range(img(sec)));
        }
        assert_eq!(a.counters.dropped_since_completed, 2);
        assert!(frame(&mut a, 14).is_some());
        assert_eq!(a.counters.dropped_since_completed, 0);
    }

    fn frame(a: &mut FrameAssembler, sec: i32) -> Option<FrameMessages> {
        a.push(TopicMessage::Range(img(sec)));
        a.push(TopicMessage::RangeSigma(img(sec)));
        a.push(TopicMessage::Reflectance(img(sec)));
        a.push(TopicMessage::ScanInfo(Box::new(info(sec))))
    }

    #[test]
    fn a_clock_that_jumps_back_restarts_matching() {
        let mut a = FrameAssembler::new(4);
        assert!(frame(&mut a, 100).is_some());
        // Late by up to STAMP_JUMP_S: a late part of an earlier frame, dropped.
        assert!(frame(&mut a, 96).is_none());
        assert_eq!(a.counters.dropped_late, 4);
        assert_eq!(a.counters.stamp_jumps, 0);
        // A bag loop back to t = 1 s: frames are matched again (not dropped for ever).
        a.push(TopicMessage::Range(img(101))); // pending, of the old time line
        assert!(frame(&mut a, 1).is_some());
        assert!(frame(&mut a, 2).is_some());
        assert_eq!(a.counters.stamp_jumps, 1);
        assert_eq!(a.counters.dropped_incomplete, 1);
        // One frame stamped far in the future, then the real clock again.
        assert!(frame(&mut a, i32::MAX).is_some());
        assert!(frame(&mut a, 3).is_some());
        assert!(frame(&mut a, 4).is_some());
        assert_eq!(a.counters.stamp_jumps, 2);
        assert_eq!(a.counters.completed, 6);
    }
}
