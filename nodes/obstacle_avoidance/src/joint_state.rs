//! Joint positions from `sensor_msgs/JointState`-like updates: by name, partial messages merged into
//! the last known state, unknown names and invalid values counted (never silently dropped).

use std::collections::BTreeSet;

use crate::error::{Error, Result};
use crate::robot::{JointPositions, RobotModel};

/// Counters over all updates, for `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct JointStateStats {
    /// Messages applied.
    pub messages: u64,
    /// Messages rejected as a whole (array length mismatch).
    pub rejected_messages: u64,
    /// Names not in the model (summed over messages).
    pub unknown_names: u64,
    /// Positions that were NaN or infinite (ignored, the previous value kept).
    pub non_finite: u64,
    /// Names of fixed or mimic joints (ignored: fixed have no position, mimics follow their source).
    pub dependent_names: u64,
    /// Positions outside the joint's limits (applied as given: FK of what the robot reports).
    pub out_of_limits: u64,
}

/// What one update did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UpdateSummary {
    /// Joints set.
    pub applied: usize,
    /// Unknown names in this message.
    pub unknown: usize,
    /// Non-finite positions in this message.
    pub non_finite: usize,
    /// Names of fixed or mimic joints in this message (ignored).
    pub dependent: usize,
}

/// The merged joint state of one robot.
#[derive(Debug, Clone)]
pub struct JointStateTracker {
    positions: JointPositions,
    received: Vec<bool>,
    stats: JointStateStats,
    unknown_seen: BTreeSet<String>,
    dependent_seen: BTreeSet<String>,
}

/// How many distinct unknown names are remembered for reporting.
const MAX_REMEMBERED_UNKNOWN: usize = 32;

impl JointStateTracker {
    /// Starts from the model's default positions.
    pub fn new(model: &RobotModel) -> Self {
        Self {
            positions: model.default_positions(),
            received: vec![false; model.joints().len()],
            stats: JointStateStats::default(),
            unknown_seen: BTreeSet::new(),
            dependent_seen: BTreeSet::new(),
        }
    }

    /// Merges one message: `names[k]` gets `positions[k]`.
    ///
    /// # Errors
    /// `names` and `positions` of different lengths (the message is rejected and counted).
    pub fn update(
        &mut self,
        model: &RobotModel,
        names: &[String],
        positions: &[f64],
    ) -> Result<UpdateSummary> {
        if names.len() != positions.len() {
            self.stats.rejected_messages += 1;
            return Err(Error::InvalidJointState(format!(
                "{} names but {} positions",
                names.len(),
                positions.len()
            )));
        }
        let mut s = UpdateSummary::default();
        for (n, &q) in names.iter().zip(positions) {
            let Some(ji) = model.joint_index(n) else {
                s.unknown += 1;
                if self.unknown_seen.len() < MAX_REMEMBERED_UNKNOWN {
                    self.unknown_seen.insert(n.clone());
                }
                continue;
            };
            let j = &model.joints()[ji];
            if !j.is_independent() {
                s.dependent += 1;
                // Bounded by the model's joints: only model names get here.
                if !self.dependent_seen.contains(n) {
                    self.dependent_seen.insert(n.clone());
                }
                continue;
            }
            if !q.is_finite() {
                s.non_finite += 1;
                continue;
            }
            if let Some((lo, hi)) = j.limits
                && (q < lo - 1e-6 || q > hi + 1e-6)
            {
                self.stats.out_of_limits += 1;
            }
            self.positions.0[ji] = q;
            self.received[ji] = true;
            s.applied += 1;
        }
        model.resolve_mimics(&mut self.positions);
        self.stats.messages += 1;
        self.stats.unknown_names += s.unknown as u64;
        self.stats.non_finite += s.non_finite as u64;
        self.stats.dependent_names += s.dependent as u64;
        Ok(s)
    }

    /// Current positions (defaults for joints never received).
    pub fn positions(&self) -> &JointPositions {
        &self.positions
    }
    /// Counters.
    pub fn stats(&self) -> &JointStateStats {
        &self.stats
    }
    /// Up to 32 distinct unknown names seen.
    pub fn unknown_names(&self) -> impl Iterator<Item = &str> {
        self.unknown_seen.iter().map(String::as_str)
    }
    /// The distinct fixed or mimic joint names received (ignored), in name order.
    pub fn dependent_names(&self) -> impl Iterator<Item = &str> {
        self.dependent_seen.iter().map(String::as_str)
    }
    /// How many distinct fixed or mimic joint names were received.
    pub fn dependent_names_seen(&self) -> usize {
        self.dependent_seen.len()
    }
    /// Independent joints never received (still at their defaults).
    pub fn missing<'a>(&'a self, model: &'a RobotModel) -> impl Iterator<Item = &'a str> + 'a {
        model
            .joints()
            .iter()
            .enumerate()
            .filter(|(i, j)| j.is_independent() && !self.received[*i])
            .map(|(_, j)| j.name.as_str())
    }
}
