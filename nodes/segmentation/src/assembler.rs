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
        if self.last_completed.is_some_and(|l| key <= l) {
            self.counters.dropped_late += 1;
            return None;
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
            return frame;
        }
        while self.pending.len() > self.max_pending {
            if let Some((&k, _)) = self.pending.iter().next() {
                self.pending.remove(&k);
                self.counters.dropped_incomplete += 1;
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
    }
}
