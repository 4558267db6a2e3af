//! `fts_monitor`: the docking demo's progress line and report, as a ROS node.
//!
//! Subscribes to the pipeline's outputs and the simulation truth (which only this evaluation
//! node reads): `/fts/target/odometry`, `/fts/target/docking_state`, `/fts/sim/target_truth`,
//! `/fts/obstacles/report`, `/fts/segmentation/features` and `/fts/matching/pose` (latency per
//! stage, from the end of each scan), `/tf` and `/tf_static` (the platform's motion, to carry each
//! filter output back to its truth stamp in `odom` as pose_kalman predicts), and one frame of `/fts/scanner/range`, `/fts/scanner/reflectance`
//! and `/fts/segmentation/labels`. Prints a progress line every `progress_period_s`; after
//! `duration_s` (or on SIGINT/SIGTERM) prints the Table 1 table and writes the report folder.

use fts_bringup::monitor::Monitor;
use fts_bringup::report::FrameImages;
use fts_msgs::geometry_msgs::PoseWithCovarianceStamped;
use fts_msgs::image::pixels_from_image;
use fts_msgs::msg::{DockingState, FeatureMap, ObstacleReport, ScanInfo};
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::sensor_msgs::Image;
use fts_msgs::tf2_msgs::TFMessage;
use fts_node::{NodeParams, Qos};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Parameters of the monitor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct MonitorParams {
    /// Run length [s]; 0 runs until SIGINT. Default 0.
    duration_s: f64,
    /// Report folder; empty: `reports/<scenario>-<unix time>`. Default empty.
    report_dir: String,
    /// Scenario name written in the report. Default `docking_approach`.
    scenario: String,
    /// Period of the progress line [s], in [0.1, 60]. Default 1.
    progress_period_s: f64,
    /// Time into the run at which a frame's images are captured for the report [s]. Default 5.
    capture_frame_at_s: f64,
    /// The frame pose_kalman stabilises in (its `platform_frame`; TF `platform_frame → … →
    /// reference_frame`). Default `odom`.
    platform_frame: String,
    /// The frame of the filter's outputs (pose_kalman's `reference_frame`). Default
    /// `scanner_optical_frame`.
    reference_frame: String,
}

impl Default for MonitorParams {
    fn default() -> Self {
        MonitorParams {
            duration_s: 0.0,
            report_dir: String::new(),
            scenario: "docking_approach".into(),
            progress_period_s: 1.0,
            capture_frame_at_s: 5.0,
            platform_frame: "odom".into(),
            reference_frame: "scanner_optical_frame".into(),
        }
    }
}

impl NodeParams for MonitorParams {
    fn validate(&self) -> Result<(), String> {
        if !(self.duration_s >= 0.0 && self.duration_s.is_finite()) {
            return Err(format!("duration_s = {}: must be >= 0", self.duration_s));
        }
        if !(0.1..=60.0).contains(&self.progress_period_s) {
            return Err(format!(
                "progress_period_s = {}: must be in [0.1, 60]",
                self.progress_period_s
            ));
        }
        if !(self.capture_frame_at_s >= 0.0 && self.capture_frame_at_s.is_finite()) {
            return Err(format!(
                "capture_frame_at_s = {}: must be >= 0",
                self.capture_frame_at_s
            ));
        }
        if self.reference_frame.is_empty() {
            return Err("reference_frame is empty: must name the filter's output frame".into());
        }
        Ok(())
    }
}

fn main() -> ExitCode {
    fts_node::main::<MonitorParams, _, _>("fts_monitor", |mut node| async move {
        let p = node.params();
        let mut shutdown = node.graceful_shutdown();
        let odom = node.subscription::<Odometry>("target/odometry", Qos::State)?;
        let docking = node.subscription::<DockingState>("target/docking_state", Qos::State)?;
        let truth = node.subscription::<Odometry>("sim/target_truth", Qos::State)?;
        // The platform's motion, as pose_kalman subscribes to it.
        let tf = node.subscription::<TFMessage>("/tf", Qos::State)?;
        let tf_static = node.subscription::<TFMessage>("/tf_static", Qos::Latched)?;
        // Latency of the pipeline over DDS: from the end of a scan (its mid-scan stamp plus half the
        // scan duration) to the arrival here of the pose measurement made from it.
        let measurement =
            node.subscription::<PoseWithCovarianceStamped>("matching/pose", Qos::State)?;
        let scan_info = node.subscription::<ScanInfo>("scanner/scan_info", Qos::State)?;
        let features = node.subscription::<FeatureMap>("segmentation/features", Qos::State)?;
        let mut half_scan_s = 0.0f64;
        // Per stage: end of scan -> feature map, -> pose measurement, -> filtered output that
        // includes that measurement (docking_state's stamp minus its time since measurement).
        let mut latency_seg_s: Vec<f64> = Vec::new();
        let mut latency_s: Vec<f64> = Vec::new();
        let mut latency_filter_s: Vec<f64> = Vec::new();
        let mut last_filtered_meas_s = f64::NEG_INFINITY;
        let wall_now = || {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs_f64())
                .unwrap_or(0.0)
        };
        let plausible = |l: f64| l.is_finite() && l > -1.0 && l < 10.0;
        let obstacles = node.subscription::<ObstacleReport>("obstacles/report", Qos::State)?;
        // The images are wanted for one frame of the report only: subscribed shortly before the
        // capture time and dropped once a frame is captured, so that the scanner does not send
        // three more 256x256 images per frame to this node for the whole run (their transport
        // would add to the latency the monitor measures).
        let mut images: Option<[fts_node::Subscription<Image>; 3]> = None;
        let diagnostics = node.diagnostics();
        let mut monitor = Monitor::with_frames(&p.scenario, &p.platform_frame, &p.reference_frame);
        let started = Instant::now();
        let mut progress = tokio::time::interval(Duration::from_secs_f64(p.progress_period_s));
        let (mut last_range, mut last_refl): (Option<Image>, Option<Image>) = (None, None);
        let mut frame: Option<FrameImages> = None;
        let end = async {
            if p.duration_s > 0.0 {
                tokio::time::sleep(Duration::from_secs_f64(p.duration_s)).await;
            } else {
                std::future::pending::<()>().await;
            }
        };
        tokio::pin!(end);
        loop {
            tokio::select! {
                _ = &mut end => break,
                _ = shutdown.changed() => break,
                m = odom.recv() => { monitor.on_estimate(&m); }
                m = docking.recv() => {
                    if m.valid && m.time_since_measurement_s.is_finite() {
                        let meas_s = m.header.stamp.as_secs_f64() - m.time_since_measurement_s;
                        if meas_s > last_filtered_meas_s + 1e-3 {
                            last_filtered_meas_s = meas_s;
                            let l = wall_now() - (meas_s + half_scan_s);
                            if plausible(l) {
                                latency_filter_s.push(l);
                            }
                        }
                    }
                    monitor.on_docking_state(&m);
                }
                m = features.recv() => {
                    let l = wall_now() - (m.header.stamp.as_secs_f64() + half_scan_s);
                    if plausible(l) {
                        latency_seg_s.push(l);
                    }
                }
                m = truth.recv() => { monitor.on_truth(&m); }
                m = tf.recv() => {
                    if let Err(e) = monitor.on_tf(&m, false) {
                        diagnostics.warn("rejected.tf", e);
                    }
                }
                m = tf_static.recv() => {
                    if let Err(e) = monitor.on_tf(&m, true) {
                        diagnostics.warn("rejected.tf_static", e);
                    }
                }
                m = scan_info.recv() => half_scan_s = 0.5 * m.scan_duration_s,
                m = measurement.recv() => {
                    let l = wall_now() - (m.header.stamp.as_secs_f64() + half_scan_s);
                    if plausible(l) {
                        latency_s.push(l);
                    }
                }
                m = obstacles.recv() => monitor.on_obstacles(&m),
                m = recv_image(&images, 0) => last_range = Some(m),
                m = recv_image(&images, 1) => last_refl = Some(m),
                m = recv_image(&images, 2) => {
                    if frame.is_none() && started.elapsed().as_secs_f64() >= p.capture_frame_at_s {
                        let same = |i: &Option<Image>| i.as_ref().filter(|i| i.header.stamp == m.header.stamp).cloned();
                        if let (Some(r), Some(f)) = (same(&last_range), same(&last_refl)) {
                            match (pixels_from_image::<f32>(&r), pixels_from_image::<f32>(&f), pixels_from_image::<u16>(&m)) {
                                (Ok(rp), Ok(fp), Ok(lp)) if rp.len() == lp.len() && fp.len() == lp.len() => {
                                    frame = Some(FrameImages { width: m.width as usize, height: m.height as usize, range_m: rp, reflectance: fp, labels: lp });
                                }
                                _ => diagnostics.warn("rejected.frame_images", "range/reflectance/labels images do not match"),
                            }
                        }
                    }
                }
                _ = progress.tick() => {
                    println!("{}", monitor.progress_line());
                    let t = started.elapsed().as_secs_f64();
                    if frame.is_some() {
                        images = None;
                    } else if images.is_none() && t + p.progress_period_s + 0.5 >= p.capture_frame_at_s {
                        images = Some([
                            node.subscription::<Image>("scanner/range", Qos::Sensor)?,
                            node.subscription::<Image>("scanner/reflectance", Qos::Sensor)?,
                            node.subscription::<Image>("segmentation/labels", Qos::Sensor)?,
                        ]);
                    }
                }
            }
        }
        monitor.report.frame = frame;
        for (what, v) in [
            ("feature map (segmentation)", &latency_seg_s),
            ("pose measurement (model_matching)", &latency_s),
            ("filtered pose (pose_kalman)", &latency_filter_s),
        ] {
            let (med, p99) = fts_bringup::pipeline::median_p99(v);
            monitor.report.notes.push(format!(
                "latency over DDS, end of scan -> {what} received: median {:.1} ms, p99 {:.1} ms ({} messages)",
                med * 1e3,
                p99 * 1e3,
                v.len()
            ));
        }
        monitor.report.notes.push(format!(
            "run length: {:.1} s wall clock",
            started.elapsed().as_secs_f64()
        ));
        let dir = if p.report_dir.is_empty() {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            PathBuf::from(format!("reports/{}-{secs}", p.scenario))
        } else {
            PathBuf::from(&p.report_dir)
        };
        println!(
            "\nTable 1 ({} estimates compared with truth):\n{}",
            monitor.report.estimates.len(),
            monitor.report.table1().render()
        );
        println!(
            "left out: {} estimates before convergence (every row is scored over the converged ones)",
            monitor.report.unconverged()
        );
        if monitor.unpaired_truth > 0 {
            println!(
                "not scored: {} truth samples whose frame no filter output took within {} s",
                monitor.unpaired_truth,
                fts_bringup::monitor::MAX_PAIRING_DELAY_S
            );
        }
        if monitor.unpaired_no_platform > 0 {
            println!(
                "not scored: {} truth samples whose output could not be carried back (no platform TF near the truth or output stamp)",
                monitor.unpaired_no_platform
            );
        }
        for n in &monitor.report.notes {
            println!("{n}");
        }
        monitor.report.write(&dir)?;
        println!("report written to {}", dir.display());
        Ok(())
    })
}

/// The next message of image subscription `i`, or never while the images are not subscribed.
async fn recv_image(images: &Option<[fts_node::Subscription<Image>; 3]>, i: usize) -> Image {
    match images {
        Some(s) => s[i].recv().await,
        None => std::future::pending().await,
    }
}
