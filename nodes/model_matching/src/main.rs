//! `model_matching` ROS 2 node: identification and pose measurement (VISTA phase 3).
//!
//! Subscribes to `segmentation/features` (fts_msgs/FeatureMap, STATE), `scanner/range`
//! (sensor_msgs/Image 32FC1, SENSOR) and `scanner/scan_info` (fts_msgs/ScanInfo, SENSOR) for the
//! verification against the raw range points (matched by stamp), and `target/odometry`
//! (nav_msgs/Odometry, STATE) for tracking. Publishes `matching/match` (fts_msgs/ModelMatch, STATE) for
//! every feature map — an explicit no-match with its reason when nothing is identified — and
//! `matching/pose` (geometry_msgs/PoseWithCovarianceStamped, STATE) when a model is matched. When no model
//! matches but the range frame holds a compact target blob (a distant, unresolved target), the coarse
//! centroid ([`model_matching::coarse`]) is published instead: the match with `matched = false`,
//! `mode = "centroid"` and the reason, and the pose with orientation identity and rotation variance 1e6 rad²
//! ("attitude not measured"). An empty feature map (segmentation's answer for a frame it rejected) is a
//! no-match that goes straight to the coarse centroid; `scanner/range_sigma` (SENSOR) gives the centroid's
//! per-pixel range noise, as in the in-process pipeline. Odometry whose attitude is unmeasured (rotation
//! variance >= 1e3) seeds no tracking.

use fts_msgs::builtin_interfaces::Time;
use fts_msgs::geometry_msgs::PoseWithCovarianceStamped;
use fts_msgs::msg::{FeatureMap, ModelMatch, ScanInfo};
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::sensor_msgs::Image;
use fts_node::{NodeParams, Qos};
use model_matching::coarse::{coarse_centroid, coarse_match_msg, coarse_pose};
use model_matching::convert::{
    RANGE_BUFFER_DEPTH, RangeBuffer, model_match_msg, pose_msg, prediction_from_odometry,
    scene_from_feature_map, seconds,
};
use model_matching::{MatchParams, Matcher, Mode, prepare_library};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::process::ExitCode;

/// The node's parameters: exactly [`MatchParams`] (the same struct `ros2 param` shows).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct Params(MatchParams);

impl NodeParams for Params {
    fn validate(&self) -> Result<(), String> {
        self.0
            .validate()
            .map_err(|e| format!("{} = {}: must be {}", e.name, e.value, e.allowed))
    }

    /// The model library loads and holds the models asked for (before the node joins the graph).
    fn check_resources(&self) -> Result<(), String> {
        let library = fts_models::ModelLibrary::load_dir(&self.0.model_directory).map_err(|e| {
            format!(
                "model_directory = {}: loading the model library: {e}",
                self.0.model_directory
            )
        })?;
        prepare_library(&library, &self.0.model_ids)
            .map(|_| ())
            .map_err(|e| format!("model_ids = {:?}: {e}", self.0.model_ids))
    }
}

/// A no-match outcome with its reason.
fn no_match(reason: String) -> model_matching::MatchOutcome {
    model_matching::MatchOutcome {
        matched: false,
        reason,
        mode: Mode::Acquisition,
        best: None,
        runner_up: None,
        candidates: Vec::new(),
        deskew: model_matching::matcher::Deskew::NoMotion,
    }
}

/// The `scanner/range_sigma` pixels of the frame with this stamp (for the coarse centroid's covariance, as
/// the in-process pipeline uses them), dropping older ones; `Ok(None)` when it did not arrive (or there is
/// no range frame), an error naming the problem when its encoding or size does not fit the range frame.
fn take_sigma(
    sigmas: &mut VecDeque<Image>,
    stamp: &Time,
    frame: Option<&model_matching::scene::RangeFrame>,
) -> Result<Option<Vec<f32>>, String> {
    let t = seconds(stamp);
    let i = sigmas.iter().position(|m| m.header.stamp == *stamp);
    let image = i.and_then(|i| sigmas.remove(i));
    sigmas.retain(|m| seconds(&m.header.stamp) > t);
    let (Some(image), Some(frame)) = (image, frame) else {
        return Ok(None);
    };
    fts_msgs::image::pixels_of_size(&image, frame.width as u32, frame.height as u32)
        .map(Some)
        .map_err(|e| format!("scanner/range_sigma: {e}"))
}

/// False for the odometry of a track whose attitude has not been measured yet (rotation variance 1e6,
/// centroid measurements only): its orientation is no prediction to seed tracking with.
fn attitude_measured(o: &Odometry) -> bool {
    let c = &o.pose.covariance;
    [21, 28, 35].iter().all(|&i| c[i].is_finite() && c[i] < 1e3)
}

fn main() -> ExitCode {
    fts_node::main::<Params, _, _>("model_matching", |mut node| async move {
        let params = node.params().0;
        let library = fts_models::ModelLibrary::load_dir(&params.model_directory)
            .map_err(|e| anyhow::anyhow!("loading the model library: {e}"))?;
        let models = prepare_library(&library, &params.model_ids)?;
        tracing::info!(
            "model library: {}",
            models
                .iter()
                .map(|m| m.id.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let matcher = Matcher::new(params.clone(), models)?;
        let match_pub = node.publisher::<ModelMatch>("matching/match", Qos::State)?;
        let pose_pub = node.publisher::<PoseWithCovarianceStamped>("matching/pose", Qos::State)?;
        let features = node.subscription::<FeatureMap>("segmentation/features", Qos::State)?;
        let range = node.subscription::<Image>("scanner/range", Qos::Sensor)?;
        let range_sigma = node.subscription::<Image>("scanner/range_sigma", Qos::Sensor)?;
        let scan_info = node.subscription::<ScanInfo>("scanner/scan_info", Qos::Sensor)?;
        let odometry = node.subscription::<Odometry>("target/odometry", Qos::State)?;
        let diagnostics = node.diagnostics();
        let mut buffer = RangeBuffer::default();
        let mut sigmas: VecDeque<Image> = VecDeque::new();
        let mut last_odometry: Option<Odometry> = None;
        let mut tracked_model: Option<String> = None;
        loop {
            tokio::select! {
                m = range.recv() => buffer.push_image(m),
                m = range_sigma.recv() => {
                    sigmas.push_back(m);
                    while sigmas.len() > RANGE_BUFFER_DEPTH {
                        sigmas.pop_front();
                    }
                }
                m = scan_info.recv() => buffer.push_info(m),
                m = odometry.recv() => last_odometry = Some(m),
                map = features.recv() => {
                    let t0 = std::time::Instant::now();
                    let received_ros_s = node.now().as_secs_f64();
                    diagnostics.tick("feature_maps");
                    let header = map.header.clone();
                    let frame = match buffer.take(&header.stamp, &header.frame_id) {
                        Some(Ok(f)) => Some(f),
                        Some(Err(e)) => {
                            diagnostics.warn("rejected.range_frame", e.to_string());
                            None
                        }
                        None => {
                            diagnostics.count("verification.range_frame_missing");
                            None
                        }
                    };
                    let sigma = take_sigma(&mut sigmas, &header.stamp, frame.as_ref()).unwrap_or_else(|e| {
                        diagnostics.warn("rejected.range_sigma", e);
                        None
                    });
                    // An empty map is segmentation's answer for a frame it rejected (e.g. a distant,
                    // unresolved target): no match, and the coarse centroid below runs on the range frame.
                    let outcome = if map.surfaces.is_empty() && map.valid_pixels == 0 {
                        diagnostics.count("feature_maps.empty");
                        no_match("segmentation rejected the frame (empty feature map)".into())
                    } else {
                        match scene_from_feature_map(&map) {
                            Ok((scene, report)) => {
                                if !report.skipped_surfaces.is_empty() {
                                    diagnostics.add("rejected.surfaces", report.skipped_surfaces.len() as u64);
                                    let last: Vec<String> = report.skipped_surfaces.iter().map(|(id, why)| format!("surface {id}: {why}")).collect();
                                    diagnostics.set("rejected.surfaces.last", last.join("; "));
                                    diagnostics.warn("rejected.surfaces.frames", last.join("; "));
                                }
                                diagnostics.add("ignored.quadric_surfaces", report.ignored_quadrics.len() as u64);
                                diagnostics.add("rejected.edges", report.skipped_edges as u64);
                                diagnostics.add("rejected.vertices", report.skipped_vertices.len() as u64);
                                if !report.skipped_vertices.is_empty() {
                                    let last: Vec<String> = report.skipped_vertices.iter().map(|(id, why)| format!("vertex {id}: {why}")).collect();
                                    diagnostics.set("rejected.vertices.last", last.join("; "));
                                    diagnostics.warn("rejected.vertices.frames", last.join("; "));
                                }
                                let stamp_s = seconds(&header.stamp);
                                let prediction = match (&last_odometry, &tracked_model) {
                                    (Some(o), Some(id)) if attitude_measured(o) => {
                                        let p = prediction_from_odometry(
                                            o, &header.frame_id, id, stamp_s, params.tracking_max_prediction_age_s,
                                        );
                                        if p.is_none() {
                                            // Another frame, too old or newer, or not finite: acquisition instead.
                                            diagnostics.count("tracking.odometry_unusable");
                                        }
                                        p
                                    }
                                    _ => None,
                                };
                                matcher.match_frame(&scene, frame.as_ref(), prediction.as_ref())
                            }
                            Err(e) => {
                                diagnostics.warn("rejected.feature_map", e.to_string());
                                no_match(format!("malformed feature map: {e}"))
                            }
                        }
                    };
                    let dt = t0.elapsed().as_secs_f64();
                    diagnostics.set("processing_time_s", format!("{dt:.4}"));
                    diagnostics.count(&format!("mode.{}", outcome.mode.as_str()));
                    diagnostics.count(&format!("deskew.{}", outcome.deskew.as_str()));
                    if outcome.matched {
                        diagnostics.count("matched");
                        tracked_model = outcome.best.as_ref().map(|b| b.model_id.clone());
                        if let Some(b) = &outcome.best {
                            diagnostics.set("model_id", &b.model_id);
                            diagnostics.set("score", format!("{:.3}", b.score));
                        }
                    } else {
                        diagnostics.count("no_match");
                        diagnostics.set("no_match.last_reason", &outcome.reason);
                        tracked_model = None;
                    }
                    // No model match: a coarse centroid (position only) of a compact blob in the range
                    // frame, published in place of the no-match (docs/architecture.md, coarse contract).
                    let coarse = match (&frame, outcome.matched) {
                        (Some(f), false) => match coarse_centroid(f, sigma.as_deref(), &params.coarse) {
                            Ok(c) => Some(c),
                            Err(e) => {
                                diagnostics.set("coarse.last_reason", e.to_string());
                                None
                            }
                        },
                        _ => None,
                    };
                    let stamp_s = seconds(&header.stamp);
                    if let Some(c) = coarse {
                        diagnostics.count("coarse.centroid");
                        match_pub.publish(coarse_match_msg(&c, header.clone(), &outcome.reason, dt))?;
                        pose_pub.publish(PoseWithCovarianceStamped { header, pose: coarse_pose(&c) })?;
                    } else {
                        match_pub.publish(model_match_msg(&outcome, header.clone(), dt))?;
                        if let Some(p) = pose_msg(&outcome, header) {
                            pose_pub.publish(p)?;
                        }
                    }
                    tracing::debug!(
                        target: "fts_latency",
                        "frame {stamp_s:.3}: feature map received {:.2} ms after its mid-scan stamp, matched in {:.2} ms, published {:.2} ms after that",
                        (received_ros_s - stamp_s) * 1e3,
                        dt * 1e3,
                        (t0.elapsed().as_secs_f64() - dt) * 1e3
                    );
                }
            }
        }
    })
}
