//! The `segmentation` ROS 2 node: subscribes to the scanner's range, range_sigma, reflectance
//! and scan_info topics (SENSOR QoS), matches them by stamp, segments each frame with the
//! library and publishes `segmentation/states` (mono8), `segmentation/labels` (16UC1),
//! `segmentation/features` (fts_msgs/FeatureMap, reliable), and for display
//! `segmentation/labels_color` (rgb8: each surface in the colour of its markers) and
//! `segmentation/markers` (visualization_msgs/MarkerArray, reliable: the feature map drawn for
//! RViz, see `segmentation::markers`) and `segmentation/cloud` (sensor_msgs/PointCloud2: the
//! frame's points with their colour, surface id and state; built only while someone subscribes,
//! the frames without a subscriber counted in `/diagnostics` as `unsubscribed./fts/segmentation/cloud`).
//! Malformed or all-invalid frames are rejected with a counted
//! diagnostic; nothing panics on input.
//!
//! A rejected frame still gets a feature map: an empty one (no surfaces, edges or vertices,
//! `valid_pixels` 0) with the frame's header and size, the reason in `/diagnostics`. Downstream,
//! model_matching then knows the frame is done and runs its coarse centroid on the raw range image
//! (a distant, unresolved target), as the in-process pipeline does; the topic and type are unchanged.

use anyhow::Context as _;
use fts_msgs::msg::{FeatureMap, ScanInfo};
use fts_msgs::sensor_msgs::{Image, PointCloud2};
use fts_msgs::std_msgs::Header;
use fts_msgs::visualization_msgs::MarkerArray;
use fts_node::{NodeParams, Qos};
use segmentation::assembler::{FrameAssembler, TopicMessage};
use segmentation::markers::feature_markers;
use segmentation::{RangeFrame, SegmentationError, SegmentationParams, Segmenter};
use serde::{Deserialize, Serialize};
use std::process::ExitCode;
use std::time::Instant;

/// The library's parameters, as the node declares them (`ros2 param list /fts/segmentation`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct Params(SegmentationParams);

impl NodeParams for Params {
    fn validate(&self) -> Result<(), String> {
        self.0.validate().map_err(|e| e.to_string())
    }
}

fn rejection_key(e: &SegmentationError) -> &'static str {
    match e {
        SegmentationError::Encoding { .. } => "rejected.encoding",
        SegmentationError::Size { .. } | SegmentationError::Empty { .. } => "rejected.size",
        SegmentationError::Layout { .. } => "rejected.layout",
        SegmentationError::StampMismatch { .. } => "rejected.stamp_mismatch",
        SegmentationError::FrameIdMismatch { .. } => "rejected.frame_id_mismatch",
        SegmentationError::ScanInfoLength { .. } | SegmentationError::ScanInfoValue { .. } => {
            "rejected.scan_info"
        }
        SegmentationError::AllInvalid => "rejected.all_invalid",
        SegmentationError::Parameter { .. } => "rejected.parameters",
    }
}

/// The feature map of a rejected frame: no features, the frame's header and size.
fn empty_feature_map(header: Header, info: &ScanInfo) -> FeatureMap {
    FeatureMap {
        header,
        image_width: info.width,
        image_height: info.height,
        surfaces: Vec::new(),
        edges: Vec::new(),
        vertices: Vec::new(),
        noise_regions: 0,
        noise_pixels: 0,
        valid_pixels: 0,
    }
}

fn main() -> ExitCode {
    fts_node::main::<Params, _, _>("segmentation", |mut node| async move {
        let range_sub = node.subscription::<Image>("scanner/range", Qos::Sensor)?;
        let sigma_sub = node.subscription::<Image>("scanner/range_sigma", Qos::Sensor)?;
        let refl_sub = node.subscription::<Image>("scanner/reflectance", Qos::Sensor)?;
        let info_sub = node.subscription::<ScanInfo>("scanner/scan_info", Qos::Sensor)?;
        let states_pub = node.publisher::<Image>("segmentation/states", Qos::Sensor)?;
        let labels_pub = node.publisher::<Image>("segmentation/labels", Qos::Sensor)?;
        let labels_color_pub = node.publisher::<Image>("segmentation/labels_color", Qos::Sensor)?;
        let features_pub = node.publisher::<FeatureMap>("segmentation/features", Qos::State)?;
        let markers_pub = node.publisher::<MarkerArray>("segmentation/markers", Qos::State)?;
        let cloud_pub = node.publisher::<PointCloud2>("segmentation/cloud", Qos::Sensor)?;
        let diagnostics = node.diagnostics();
        let mut assembler = FrameAssembler::new(node.params().0.max_pending_frames as usize);
        let mut reported = assembler.counters;
        // Keeps the per-frame buffers of both phases between frames (~1.5 ms of allocation and
        // zeroing per 256x256 frame otherwise).
        let mut segmenter = Segmenter::new(node.params().0)?;
        loop {
            let msg = tokio::select! {
                m = range_sub.recv() => TopicMessage::Range(m),
                m = sigma_sub.recv() => TopicMessage::RangeSigma(m),
                m = refl_sub.recv() => TopicMessage::Reflectance(m),
                m = info_sub.recv() => TopicMessage::ScanInfo(Box::new(m)),
            };
            let complete = assembler.push(msg);
            let c = assembler.counters;
            diagnostics.add(
                "dropped.incomplete_frames",
                c.dropped_incomplete - reported.dropped_incomplete,
            );
            diagnostics.add(
                "dropped.late_messages",
                c.dropped_late - reported.dropped_late,
            );
            diagnostics.add(
                "dropped.duplicate_messages",
                c.duplicates - reported.duplicates,
            );
            // Parts that never make a frame (their stamps differ by a little, or one topic is
            // missing): counted above; said in words at every 5 dropped since the last complete.
            if c.dropped_since_completed / 5 > reported.dropped_since_completed / 5 {
                diagnostics.warn(
                    "frames.never_complete",
                    format!(
                        "{} incomplete frames dropped since the last complete one: do range, \
                         range_sigma, reflectance and scan_info of a frame all arrive, with \
                         exactly the same header.stamp?",
                        c.dropped_since_completed
                    ),
                );
            }
            if c.stamp_jumps > reported.stamp_jumps {
                let why = format!(
                    "the scanner's stamps jumped back by more than {} s (a clock reset, a rosbag \
                     loop or a frame stamped in the future): frame matching restarted",
                    FrameAssembler::STAMP_JUMP_S
                );
                tracing::warn!("{why}");
                diagnostics.warn("stamp_jumps", why);
            }
            reported = c;
            let Some(frame) = complete else { continue };
            let (Some(range), Some(sigma), Some(refl), Some(info)) = (
                frame.range,
                frame.range_sigma,
                frame.reflectance,
                frame.scan_info,
            ) else {
                continue;
            };
            let params = node.params().0;
            let started = Instant::now();
            // Wall-clock time since the end of the scan (its mid-scan stamp plus half the scan) when
            // the frame was complete here: the scanner's publishing and the transport [s].
            let scan_end_s = range.header.stamp.as_secs_f64() + 0.5 * info.scan_duration_s;
            let received_s = node.now().as_secs_f64() - scan_end_s;
            if segmenter.params() != &params {
                // The node validated them when they were set; a failure keeps the old ones.
                if let Err(e) = segmenter.set_params(params) {
                    diagnostics.warn("parameters", e.to_string());
                }
            }
            let result = RangeFrame::from_messages_gated(&range, &sigma, &refl, &info).and_then(
                |(f, gated)| {
                    if gated > 0 {
                        diagnostics.add("gated_pixels", gated as u64);
                        diagnostics.warn(
                            "gated_frames",
                            format!(
                                "{gated} ranges outside the scan_info window [{}, {}] m (or \
                                 beyond 1e7 m) taken as no return",
                                info.min_range_m, info.max_range_m
                            ),
                        );
                    }
                    segmenter.segment(&f)
                },
            );
            let seg = match result {
                Ok(seg) => seg,
                Err(e) => {
                    diagnostics.warn(rejection_key(&e), e.to_string());
                    tracing::warn!(
                        "frame {}.{:09} rejected: {e}",
                        range.header.stamp.sec,
                        range.header.stamp.nanosec
                    );
                    let empty = empty_feature_map(range.header.clone(), &info);
                    let markers = feature_markers(&empty).markers;
                    features_pub
                        .publish(empty)
                        .context("publishing the empty feature map of a rejected frame")?;
                    markers_pub
                        .publish(markers)
                        .context("publishing the markers of a rejected frame")?;
                    diagnostics.tick("frames.rejected");
                    continue;
                }
            };
            let computed = started.elapsed().as_secs_f64();
            diagnostics.set("last_segment_ms", format!("{:.2}", computed * 1e3));
            diagnostics.set("surfaces", seg.surfaces.len());
            diagnostics.set("edges", seg.edges.len());
            diagnostics.set("vertices", seg.vertices.len());
            diagnostics.set("noise_regions", seg.noise_regions);
            if seg.sanitized_sigma_pixels > 0 {
                diagnostics.add("sanitized_sigma_pixels", seg.sanitized_sigma_pixels as u64);
                diagnostics.warn(
                    "sanitized_sigma_frames",
                    format!(
                        "{} pixels had a non-finite or negative range sigma",
                        seg.sanitized_sigma_pixels
                    ),
                );
            }
            // The feature map first: model_matching waits for it; the images and markers are
            // for display.
            let map = seg.to_feature_map();
            let markers = feature_markers(&map);
            features_pub.publish(map).context("publishing features")?;
            let published = started.elapsed().as_secs_f64();
            states_pub
                .publish(seg.states_image())
                .context("publishing states")?;
            labels_pub
                .publish(seg.labels_image())
                .context("publishing labels")?;
            labels_color_pub
                .publish(seg.labels_color_image())
                .context("publishing the label colour image")?;
            diagnostics.add("markers.skipped_features", markers.skipped as u64);
            markers_pub
                .publish(markers.markers)
                .context("publishing markers")?;
            // The cloud (1.3 MB per 256x256 frame) only while someone takes it.
            if node.has_subscribers(&cloud_pub) {
                match seg.labelled_cloud(segmenter.cloud()) {
                    Ok(cloud) => cloud_pub.publish(cloud).context("publishing the cloud")?,
                    Err(e) => diagnostics.error("cloud", e.to_string()),
                }
            }
            diagnostics.set(
                "last_received_after_scan_end_ms",
                format!("{:.2}", received_s * 1e3),
            );
            diagnostics.tick("frames");
            tracing::debug!(
                target: "fts_latency",
                "frame {:.3}: complete {:.2} ms after scan end, segmented in {:.2} ms, feature map published {:.2} ms after that, images {:.2} ms",
                range.header.stamp.as_secs_f64(),
                received_s * 1e3,
                computed * 1e3,
                (published - computed) * 1e3,
                (started.elapsed().as_secs_f64() - published) * 1e3
            );
        }
    })
}
