//! Bring-up of the fts_sensing suite: the paper's Table 1 ([`table1`]), the demo's report
//! folder ([`report`]) and the in-process evaluation pipeline ([`pipeline`]): scanner simulation →
//! segmentation → model matching → pose filter (→ obstacle avoidance), deterministic, without
//! DDS, with per-stage latency.

#![warn(missing_docs)]

pub mod monitor;
pub mod node_params;
pub mod obstacle_eval;
pub mod pipeline;
pub mod report;
pub mod table1;
