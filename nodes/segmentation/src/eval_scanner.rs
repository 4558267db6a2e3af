//! Scoring the segmentation on scanner_driver scenarios (used by the `segmentation_eval`
//! command and the scanner-based tests): render a frame with the simulator, pass it through
//! the scanner's own message conversion (exactly what the node receives), segment it, and
//! compare with the simulator's ground-truth labels (`/fts/sim/labels`).

use crate::eval::{HooverReport, hoover_metrics};
use crate::fit::Moments;
use crate::{RangeFrame, Segmentation, SegmentationError, SegmentationParams, msgs, segment};
use fts_msgs::builtin_interfaces::Time;
use nalgebra::Vector3;
use scanner_driver::Frame;
use scanner_driver::messages::frame_messages;
use scanner_driver::params::FrameParams;
use std::collections::BTreeMap;

/// One evaluated frame.
#[derive(Clone, Debug)]
pub struct EvaluatedFrame {
    /// The frame as the node would receive it.
    pub range_frame: RangeFrame,
    /// Ground-truth labels.
    pub truth_labels: Vec<u16>,
    /// True normals of the planar ground-truth faces (from the noise-free ranges).
    pub truth_normals: BTreeMap<u16, Vector3<f64>>,
    /// The segmentation.
    pub segmentation: Segmentation,
    /// Hoover metrics at the given tolerance.
    pub report: HooverReport,
}

/// Unit normals of the planar faces of a simulated frame, from its noise-free ranges: a face is
/// planar when its noise-free points fit a plane within `1e-3` m RMS (the simulator tessellates
/// curved parts with a 0.5 mm chord error, and rows are corrected at their middle time).
pub fn truth_plane_normals(frame: &Frame) -> BTreeMap<u16, Vector3<f64>> {
    let mut moments: BTreeMap<u16, Moments> = BTreeMap::new();
    let (w, h) = (frame.raster.width, frame.raster.height);
    let mut origin = None;
    for i in 0..h {
        for j in 0..w {
            let k = i * w + j;
            let (l, r) = (frame.labels[k], frame.true_range_m[k]);
            if l == 0 || !r.is_finite() {
                continue;
            }
            let x = frame.row_reference_from_scanner[i] * (frame.raster.direction(i, j) * r as f64);
            let o = *origin.get_or_insert(x);
            moments
                .entry(l)
                .or_default()
                .add(&(x - o), &Vector3::zeros(), 0.0);
        }
    }
    let origin = origin.unwrap_or_else(Vector3::zeros);
    moments
        .into_iter()
        .filter_map(|(l, m)| {
            let (n, _, rms, _) = m.plane(&origin, 0.0)?;
            (m.n >= 10.0 && rms < 1e-3).then_some((l, n))
        })
        .collect()
}

/// The benchmark and profiling frame: scenario `config/scenarios/docking_approach.yaml` (the box
/// satellite close up) at t = 300 s, rendered by scanner_driver at `width` x `height` with its default
/// parameters otherwise, as the node receives it. `None` when the scenario cannot be loaded or the
/// raster is refused (e.g. a zero size).
pub fn docking_approach_frame(width: u32, height: u32) -> Option<RangeFrame> {
    let params = scanner_driver::ScannerParams {
        width,
        height,
        ..scanner_driver::ScannerParams::default()
    };
    scenario_frame("docking_approach", params, 300.0)
}

/// Scenario `config/scenarios/<name>.yaml` at `t_s` [s], rendered by scanner_driver with
/// `params`, as the node receives it. `None` when the scenario cannot be loaded or the raster
/// is refused.
pub fn scenario_frame(
    name: &str,
    params: scanner_driver::ScannerParams,
    t_s: f64,
) -> Option<RangeFrame> {
    let path = format!(
        "{}/../../config/scenarios/{name}.yaml",
        env!("CARGO_MANIFEST_DIR")
    );
    let scenario = scanner_driver::scenario::Scenario::load(path).ok()?;
    let mut sim = scanner_driver::Simulator::new(params, scenario).ok()?;
    range_frame_of(&sim.generate(t_s)).ok().map(|(rf, _)| rf)
}

/// Converts a simulated `frame` to the scanner's messages and back into a [`RangeFrame`]
/// (exactly what the node receives), with the ground-truth labels of `/fts/sim/labels`.
///
/// # Errors
/// Whatever [`RangeFrame::from_messages`] or [`msgs::labels_from_image`] reject.
pub fn range_frame_of(frame: &Frame) -> Result<(RangeFrame, Vec<u16>), SegmentationError> {
    let stamp = Time::from_secs_f64(1000.0 + frame.stamp_s);
    let m = frame_messages(frame, stamp, &FrameParams::default(), false);
    let range_frame =
        RangeFrame::from_messages(&m.range, &m.range_sigma, &m.reflectance, &m.scan_info)?;
    let truth_labels = msgs::labels_from_image(&m.labels, m.range.width, m.range.height)?;
    Ok((range_frame, truth_labels))
}

/// Unit normals of the planar surfaces of `segmentation` by surface id (the label values), as
/// [`hoover_metrics`] takes them.
pub fn plane_normals(segmentation: &Segmentation) -> BTreeMap<u16, Vector3<f64>> {
    segmentation
        .surfaces
        .iter()
        .filter(|s| matches!(s.fit.model, crate::SurfaceModel::Plane { .. }))
        .map(|s| (s.id as u16, s.normal))
        .collect()
}

/// Renders nothing itself: converts a simulated `frame` to the scanner's messages, segments it
/// and scores it at tolerance `t` (faces above `min_fraction` of the image count as large).
pub fn evaluate_frame(
    frame: &Frame,
    params: &SegmentationParams,
    t: f64,
    min_fraction: f64,
) -> Result<EvaluatedFrame, SegmentationError> {
    let (range_frame, truth_labels) = range_frame_of(frame)?;
    let segmentation = segment(&range_frame, params)?;
    let truth_normals = truth_plane_normals(frame);
    let seg_normals = plane_normals(&segmentation);
    let report = hoover_metrics(
        &segmentation.labels,
        &truth_labels,
        t,
        min_fraction,
        &truth_normals,
        &seg_normals,
    );
    Ok(EvaluatedFrame {
        range_frame,
        truth_labels,
        truth_normals,
        segmentation,
        report,
    })
}
