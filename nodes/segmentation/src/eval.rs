//! Segmentation quality against ground truth: the metrics of Hoover et al., "An experimental
//! comparison of range image segmentation algorithms", IEEE PAMI 18(7), 1996.
//!
//! With overlap O(m, s) between ground-truth region m and machine region s, and tolerance T
//! (0.5 < T <= 1): m and s are a **correct detection** when O is at least T|m| and T|s|; m is
//! **over-segmented** into s_1..s_k (k of at least 2) when each O(m, s_i) is at least T|s_i|
//! and their sum at least T|m|; s is an **under-segmentation** of m_1..m_k when each O(m_i, s)
//! is at least T|m_i| and their sum at least T|s|; remaining ground-truth regions are
//! **missed**, remaining machine regions **noise**. Each region takes part in at most one
//! classification, in that order.

use nalgebra::Vector3;
use std::collections::BTreeMap;

/// Counts of the Hoover classification.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HooverCounts {
    /// Ground-truth regions considered.
    pub ground_truth_regions: u32,
    /// Machine regions considered.
    pub machine_regions: u32,
    /// Correct detections.
    pub correct: u32,
    /// Ground-truth regions over-segmented.
    pub over_segmented: u32,
    /// Machine regions that under-segment several ground-truth regions.
    pub under_segmented: u32,
    /// Ground-truth regions missed.
    pub missed: u32,
    /// Machine regions that are noise.
    pub noise: u32,
}

use serde::Serialize;

/// Result of [`hoover_metrics`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HooverReport {
    /// Tolerance T.
    pub tolerance: f64,
    /// All regions.
    pub all: HooverCounts,
    /// Only ground-truth regions larger than `min_region_fraction` of the image.
    pub large: HooverCounts,
    /// Size threshold of `large` [px].
    pub large_min_pixels: u32,
    /// `large.correct / large.ground_truth_regions` (1 when there are none).
    pub large_correct_fraction: f64,
    /// Mean angle between machine and ground-truth normals over correct detections having both
    /// [rad] (NaN when none).
    pub mean_normal_error_rad: f64,
    /// Largest such angle [rad] (NaN when none).
    pub max_normal_error_rad: f64,
    /// Correct detections that entered the normal statistics.
    pub normal_pairs: u32,
    /// Ground-truth id -> machine id of every correct detection.
    pub correct_pairs: Vec<(u16, u16)>,
}

fn classify(
    overlap: &BTreeMap<(u16, u16), u32>,
    gt_size: &BTreeMap<u16, u32>,
    seg_size: &BTreeMap<u16, u32>,
    t: f64,
    gt_keep: &dyn Fn(u16) -> bool,
) -> (HooverCounts, Vec<(u16, u16)>) {
    let mut counts = HooverCounts::default();
    let gts: Vec<u16> = gt_size.keys().copied().filter(|&m| gt_keep(m)).collect();
    counts.ground_truth_regions = gts.len() as u32;
    counts.machine_regions = seg_size.len() as u32;
    let mut gt_done: BTreeMap<u16, bool> = gts.iter().map(|&m| (m, false)).collect();
    let mut seg_done: BTreeMap<u16, bool> = seg_size.keys().map(|&s| (s, false)).collect();
    let o = |m: u16, s: u16| *overlap.get(&(m, s)).unwrap_or(&0) as f64;
    let mut pairs = Vec::new();
    for &m in &gts {
        let sm = gt_size[&m] as f64;
        for (&s, &ss) in seg_size {
            let ov = o(m, s);
            if ov >= t * sm && ov >= t * ss as f64 && !seg_done[&s] {
                counts.correct += 1;
                gt_done.insert(m, true);
                seg_done.insert(s, true);
                pairs.push((m, s));
                break;
            }
        }
    }
    for &m in &gts {
        if gt_done[&m] {
            continue;
        }
        let sm = gt_size[&m] as f64;
        let parts: Vec<u16> = seg_size
            .iter()
            .filter(|(s, ss)| !seg_done[s] && o(m, **s) >= t * **ss as f64 && o(m, **s) > 0.0)
            .map(|(s, _)| *s)
            .collect();
        let sum: f64 = parts.iter().map(|&s| o(m, s)).sum();
        if parts.len() >= 2 && sum >= t * sm {
            counts.over_segmented += 1;
            gt_done.insert(m, true);
            for s in parts {
                seg_done.insert(s, true);
            }
        }
    }
    for (&s, &ss) in seg_size {
        if seg_done[&s] {
            continue;
        }
        let parts: Vec<u16> = gts
            .iter()
            .copied()
            .filter(|m| !gt_done[m] && o(*m, s) >= t * gt_size[m] as f64 && o(*m, s) > 0.0)
            .collect();
        let sum: f64 = parts.iter().map(|&m| o(m, s)).sum();
        if parts.len() >= 2 && sum >= t * ss as f64 {
            counts.under_segmented += 1;
            seg_done.insert(s, true);
            for m in parts {
                gt_done.insert(m, true);
            }
        }
    }
    counts.missed = gt_done.values().filter(|d| !**d).count() as u32;
    counts.noise = seg_done.values().filter(|d| !**d).count() as u32;
    (counts, pairs)
}

/// Hoover et al. metrics of the machine label image `seg` (0 = none) against ground truth `gt`
/// (0 = background), both row-major with the same size.
///
/// `gt_normals` and `seg_normals` (unit vectors by region id) feed the normal-angle error of
/// correct detections; regions missing from either map are skipped. `min_region_fraction`
/// selects the "large" ground-truth regions (e.g. 0.01 for faces above 1% of the image).
///
/// # Panics
/// Never; mismatched lengths are scored over the common prefix.
pub fn hoover_metrics(
    seg: &[u16],
    gt: &[u16],
    tolerance: f64,
    min_region_fraction: f64,
    gt_normals: &BTreeMap<u16, Vector3<f64>>,
    seg_normals: &BTreeMap<u16, Vector3<f64>>,
) -> HooverReport {
    let n = seg.len().min(gt.len());
    let mut overlap: BTreeMap<(u16, u16), u32> = BTreeMap::new();
    let mut gt_size: BTreeMap<u16, u32> = BTreeMap::new();
    let mut seg_size: BTreeMap<u16, u32> = BTreeMap::new();
    for k in 0..n {
        let (m, s) = (gt[k], seg[k]);
        if m != 0 {
            *gt_size.entry(m).or_default() += 1;
        }
        if s != 0 {
            *seg_size.entry(s).or_default() += 1;
        }
        if m != 0 && s != 0 {
            *overlap.entry((m, s)).or_default() += 1;
        }
    }
    let (all, pairs) = classify(&overlap, &gt_size, &seg_size, tolerance, &|_| true);
    let min_px = (min_region_fraction * n as f64).ceil() as u32;
    let (large, _) = classify(&overlap, &gt_size, &seg_size, tolerance, &|m| {
        gt_size[&m] > min_px
    });
    let (mut sum, mut max, mut cnt) = (0.0, f64::NAN, 0u32);
    for &(m, s) in &pairs {
        if let (Some(a), Some(b)) = (gt_normals.get(&m), seg_normals.get(&s)) {
            let ang = a.normalize().dot(&b.normalize()).clamp(-1.0, 1.0).acos();
            sum += ang;
            max = if max.is_nan() { ang } else { max.max(ang) };
            cnt += 1;
        }
    }
    HooverReport {
        tolerance,
        large_correct_fraction: if large.ground_truth_regions > 0 {
            large.correct as f64 / large.ground_truth_regions as f64
        } else {
            1.0
        },
        all,
        large,
        large_min_pixels: min_px,
        mean_normal_error_rad: if cnt > 0 { sum / cnt as f64 } else { f64::NAN },
        max_normal_error_rad: max,
        normal_pairs: cnt,
        correct_pairs: pairs,
    }
}
