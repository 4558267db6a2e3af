//! The `scanner_driver` ROS 2 node: runs a [`ScannerBackend`] (the simulator of `scanner_driver`'s
//! library, or a hardware backend) at `frame_rate_hz` and publishes, per frame and with one stamp
//! (the mid-scan time):
//! `scanner/range`, `scanner/reflectance`, `scanner/range_sigma` (sensor_msgs/Image 32FC1),
//! `scanner/scan_info` (fts_msgs/ScanInfo), `scanner/points` (sensor_msgs/PointCloud2, only while
//! it has a subscriber), the truth
//! topics `sim/target_truth` (nav_msgs/Odometry) and `sim/labels` (16UC1), and TF
//! (`odom → base_link`, `scanner_optical_frame → target_truth`; `base_link → scanner_link →
//! scanner_optical_frame` on /tf_static). With `attitude_source: imu` the platform attitude comes
//! from sensor_msgs/Imu on `imu_topic` (extrapolated for at most `imu_timeout_s` past the last
//! sample, then held: `imu.stale`; a jump back of the Imu clock by more than `imu_clock_jump_s`
//! restarts the attitude track: `imu.track_reset`). With `use_sim_time` the frame schedule runs on
//! `/clock` from its first message (the node waits for it) and restarts when `/clock` goes back
//! (`clock.jump_back`, see [`scanner_driver::pacing`]).
//!
//! Large images over Fast DDS need bigger socket buffers on the receiving side (see
//! `/work/shared/reference/ros2-interop.md`): `FASTDDS_BUILTIN_TRANSPORTS="DEFAULT?sockets_size=4MB"`.

use anyhow::Context as _;
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::msg::ScanInfo;
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::sensor_msgs::{Image, Imu, PointCloud2};
use fts_node::{FtsNode, NodeParams, Qos};
use scanner_driver::ScannerParams;
use scanner_driver::backend::{ScannerBackend, SimulatedScanner};
use scanner_driver::messages::{frame_messages, point_cloud, static_transforms};
use scanner_driver::motion::AttitudePush;
use scanner_driver::pacing::{CLOCK_JUMP_BACK_S, Due, FramePacer};
use scanner_driver::scenario::Scenario;
use scanner_driver::sim::Simulator;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The library's parameters as the node declares them (`ros2 param list /fts/scanner_driver`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct Params(ScannerParams);

impl NodeParams for Params {
    fn validate(&self) -> Result<(), String> {
        self.0.validate().map_err(|e| e.to_string())
    }

    /// The scenario loads with its models, and the simulator accepts it (before the node joins
    /// the graph).
    fn check_resources(&self) -> Result<(), String> {
        if self.0.attitude_source == "imu" {
            fts_node::args::check_topic_name(&self.0.imu_topic)
                .map_err(|e| format!("imu_topic = {}: {e}", self.0.imu_topic))?;
        }
        let scenario = Scenario::load(resolve_scenario(&self.0.scenario_file))
            .map_err(|e| format!("scenario_file = {}: {e}", self.0.scenario_file))?;
        Simulator::new(self.0.clone(), scenario)
            .map(|_| ())
            .map_err(|e| format!("scenario_file = {}: {e}", self.0.scenario_file))
    }
}

/// A relative scenario path is taken from the working directory, then from the workspace root.
fn resolve_scenario(path: &str) -> PathBuf {
    let p = PathBuf::from(path);
    if p.is_absolute() || p.exists() {
        return p;
    }
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join(&p);
    if root.exists() { root } else { p }
}

/// The frame clock: seconds since the schedule's start on the wall clock, or on `/clock` under
/// `use_sim_time`.
enum FrameClock {
    Wall(Instant),
    /// The `/clock` time of the start \[ns\].
    Sim(i64),
}

impl FrameClock {
    fn start(node: &FtsNode<Params>) -> Self {
        if node.use_sim_time() {
            Self::Sim(node.now().as_nanos())
        } else {
            Self::Wall(Instant::now())
        }
    }

    fn elapsed_s(&self, node: &FtsNode<Params>) -> f64 {
        match self {
            Self::Wall(start) => start.elapsed().as_secs_f64(),
            Self::Sim(start_ns) => (node.now().as_nanos() - start_ns) as f64 * 1e-9,
        }
    }

    /// Until the clock reads `t_s`, or (`/clock` only) reads below `floor_s`, a jump back.
    async fn sleep_until(&self, node: &FtsNode<Params>, t_s: f64, floor_s: f64) {
        match self {
            Self::Wall(start) => {
                // tokio's timer fires up to a millisecond late (a millisecond wheel): it wakes
                // `EARLY` before and the rest is slept on the thread, so that a frame goes out
                // when its scan ends (measured lateness 0.8 ms median before).
                const EARLY: Duration = Duration::from_millis(2);
                let at = *start + Duration::from_secs_f64(t_s.max(0.0));
                let wake = at.checked_sub(EARLY).unwrap_or(at);
                tokio::time::sleep_until(tokio::time::Instant::from_std(wake)).await;
                tokio::task::block_in_place(|| {
                    let now = Instant::now();
                    if at > now {
                        std::thread::sleep(at - now);
                    }
                });
            }
            // /clock arrives as messages: polled, as the node's time is an atomic that its
            // /clock reader sets.
            Self::Sim(_) => loop {
                let now_s = self.elapsed_s(node);
                if now_s >= t_s || now_s < floor_s {
                    return;
                }
                tokio::time::sleep(Duration::from_millis(1)).await;
            },
        }
    }
}

fn add(t: Time, secs: f64) -> Time {
    Time::from_nanos(t.as_nanos() + (secs * 1e9).round() as i64)
}

/// Imu → (orientation xyzw, body rate); REP-145: covariance[0] = -1 means no orientation.
fn imu_attitude(m: &Imu) -> Result<([f64; 4], [f64; 3]), &'static str> {
    if m.orientation_covariance[0] == -1.0 {
        return Err("rejected.imu.no_orientation");
    }
    let q = [
        m.orientation.x,
        m.orientation.y,
        m.orientation.z,
        m.orientation.w,
    ];
    let w = [
        m.angular_velocity.x,
        m.angular_velocity.y,
        m.angular_velocity.z,
    ];
    // An unknown angular velocity (covariance[0] = -1) is taken as zero rate.
    let w = if m.angular_velocity_covariance[0] == -1.0 {
        [0.0; 3]
    } else {
        w
    };
    Ok((q, w))
}

fn main() -> ExitCode {
    fts_node::main::<Params, _, _>("scanner_driver", |mut node| async move {
        let p = node.params().0;
        let scenario_path = resolve_scenario(&p.scenario_file);
        let scenario = Scenario::load(&scenario_path)
            .with_context(|| format!("scenario_file = {}", p.scenario_file))?;
        let sim = Simulator::new(p.clone(), scenario)?;
        let scan_duration = sim.raster().scan_duration_s;
        let mut backend: Box<dyn ScannerBackend> = Box::new(SimulatedScanner::new(sim));
        tracing::info!(
            "scanner_driver: backend {}, {}x{} at {} Hz",
            backend.name(),
            p.width,
            p.height,
            p.frame_rate_hz
        );

        let range_pub = node.publisher::<Image>("scanner/range", Qos::Sensor)?;
        let refl_pub = node.publisher::<Image>("scanner/reflectance", Qos::Sensor)?;
        let sigma_pub = node.publisher::<Image>("scanner/range_sigma", Qos::Sensor)?;
        // Reliable: matches both best-effort and reliable subscribers.
        let info_pub = node.publisher::<ScanInfo>("scanner/scan_info", Qos::State)?;
        let points_pub = if p.publish_points {
            Some(node.publisher::<PointCloud2>("scanner/points", Qos::Sensor)?)
        } else {
            None
        };
        let truth_pub = node.publisher::<Odometry>("sim/target_truth", Qos::State)?;
        let labels_pub = node.publisher::<Image>("sim/labels", Qos::Sensor)?;
        let tf_pub = if p.publish_tf {
            Some(node.tf_publisher()?)
        } else {
            None
        };
        let imu_sub = if p.attitude_source == "imu" {
            Some(node.subscription::<Imu>(&p.imu_topic, Qos::Sensor)?)
        } else {
            None
        };
        let diagnostics = node.diagnostics();
        diagnostics.set("backend", backend.name());
        diagnostics.set("attitude_source", &p.attitude_source);

        // The frame clock starts now; ROS stamps are start + simulator time. With
        // use_sim_time, `now()` is 0 until the first /clock message: wait for it, so that stamps
        // start at the /clock time (the body is dropped on SIGINT/SIGTERM while it waits).
        if node.use_sim_time() {
            let mut waiting_logged = false;
            while node.now().as_nanos() <= 0 {
                if !waiting_logged {
                    tracing::info!("use_sim_time: waiting for /clock");
                    diagnostics.set("clock", "waiting for /clock");
                    waiting_logged = true;
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            diagnostics.set("clock", "/clock");
        }
        let mut start_ros = node.now();
        let mut clock = FrameClock::start(&node);
        // Latched static TF; the publisher lives as long as the loop below.
        let tf_static = if p.publish_tf {
            Some(node.tf_static_publisher()?)
        } else {
            None
        };
        if let Some(ts) = &tf_static {
            let m = &p.scanner_mount_xyz_m;
            let r = &p.scanner_mount_rpy_rad;
            ts.publish(static_transforms(
                start_ros,
                &p.frames,
                [m[0], m[1], m[2]],
                [r[0], r[1], r[2]],
            ))?;
        }
        let period_s = 1.0 / p.frame_rate_hz;
        // Frame k's scan starts at k / frame_rate_hz on the frame clock and the frame is
        // published when its scan has ended: the first at start + scan duration.
        let mut pacer = FramePacer::new(p.frame_rate_hz, scan_duration);
        // A real scanner's image is complete the moment its scan ends (rows stream out as they are
        // measured). The simulator renders a whole frame at once, so when the platform attitude
        // comes from the scenario (not from an Imu still to arrive) it renders frame k + 1 during
        // frame k's period (see `render_next`) and holds it until its scan has ended: the render time is not
        // added to the pipeline's latency. With `attitude_source: imu` the frame is rendered after
        // its scan, once the attitude samples covering it have arrived.
        let render_ahead = p.attitude_source == "profile";
        let mut ready: Option<(u64, scanner_driver::sim::Frame)> = None;
        // The frame rendered ahead and when to start it: not right after publishing, when the
        // pipeline is processing the frame just published (the simulator's CPU is no part of a
        // real sensor's latency; on two cores it slowed segmentation 6.8 -> 10.6 ms median in the
        // docking demo), but later in the period, leaving three render times before the next scan
        // end (immediately when the render takes more than a third of the period).
        let mut render_next: Option<(u64, f64)> = None;
        let mut render_s = 0.0f64;
        loop {
            tokio::select! {
                _ = clock.sleep_until(&node, pacer.next_end_s(), pacer.jump_floor_s()) => {
                    let (k, skipped) = match pacer.due(clock.elapsed_s(&node)) {
                        Due::Frame { k, skipped } => (k, skipped),
                        Due::Wait { .. } => continue,
                        Due::JumpedBack { by_s } => {
                            // Only /clock goes back (a simulation reset, a looping bag): the
                            // schedule, the scenario time and the stamps restart from its time.
                            let why = format!(
                                "/clock went back {by_s:.3} s behind the last frame's scan end \
                                 (more than {CLOCK_JUMP_BACK_S} s): frame schedule restarted at {:.3} s",
                                node.now().as_secs_f64()
                            );
                            tracing::warn!("{why}");
                            diagnostics.warn("clock.jump_back", why);
                            start_ros = node.now();
                            clock = FrameClock::start(&node);
                            pacer = FramePacer::new(p.frame_rate_hz, scan_duration);
                            ready = None;
                            render_next = None;
                            continue;
                        }
                    };
                    if skipped > 0 {
                        diagnostics.add("frames.skipped_overrun", skipped);
                    }
                    let t_start = pacer.start_s(k);
                    let scan_end_s = clock.elapsed_s(&node);
                    let t0 = Instant::now();
                    let frame = match ready.take() {
                        Some((kk, f)) if kk == k => f,
                        _ => match tokio::task::block_in_place(|| backend.acquire(t_start)) {
                            Ok(f) => {
                                diagnostics.set("frame_generation_ms", format!("{:.1}", t0.elapsed().as_secs_f64() * 1e3));
                                f
                            }
                            Err(e) => {
                                diagnostics.error("backend", e.to_string());
                                continue;
                            }
                        },
                    };
                    let stamp = add(start_ros, frame.stamp_s);
                    let t_pub = Instant::now();
                    // What the pipeline waits for goes out first; the point cloud (1.5 MB at
                    // 256x256, and its conversion) after it.
                    let msgs = frame_messages(&frame, stamp, &p.frames, false);
                    let header = msgs.range.header.clone();
                    let mut results = vec![
                        range_pub.publish(msgs.range),
                        refl_pub.publish(msgs.reflectance),
                        sigma_pub.publish(msgs.range_sigma),
                        info_pub.publish(msgs.scan_info),
                    ];
                    let pipeline_published = t_pub.elapsed().as_secs_f64();
                    // Only while someone takes it (no pipeline node does; RViz, rosbag and
                    // `ros2 topic echo` do, from the first frame after their discovery).
                    if let Some(pp) = points_pub.as_ref().filter(|pp| node.has_subscribers(pp)) {
                        results.push(pp.publish(point_cloud(&frame, header)));
                    }
                    if backend.has_truth() {
                        results.push(truth_pub.publish(msgs.truth));
                        results.push(labels_pub.publish(msgs.labels));
                    }
                    if let Some(tp) = &tf_pub {
                        results.push(tp.publish(msgs.tf));
                    }
                    for r in results {
                        if let Err(e) = r {
                            tracing::warn!("{e:#}");
                        }
                    }
                    tracing::debug!(
                        target: "fts_latency",
                        "frame {:.3}: tick {:.2} ms after scan end, images and scan_info published in {:.2} ms, all in {:.2} ms",
                        stamp.as_secs_f64(),
                        (scan_end_s - (t_start + scan_duration)) * 1e3,
                        pipeline_published * 1e3,
                        t_pub.elapsed().as_secs_f64() * 1e3
                    );
                    let s = &frame.stats;
                    diagnostics.tick("frames");
                    diagnostics.set("modulation_mode", &frame.mode.name);
                    diagnostics.set("valid_pixels", s.valid_pixels);
                    diagnostics.set("gated_pixels", s.gated_pixels);
                    diagnostics.set("near_pixels", s.near_pixels);
                    diagnostics.set("no_return_pixels", s.no_return_pixels);
                    diagnostics.set("snr_median_db", format!("{:.1}", s.snr_median_db));
                    if !s.attitude_available {
                        diagnostics.warn("attitude.waiting_for_imu", format!("no Imu on {} yet: frames use identity platform attitude", p.imu_topic));
                        diagnostics.count("frames.without_attitude");
                    }
                    if p.attitude_source == "imu" && s.attitude_available {
                        diagnostics.set("imu.gap_s", format!("{:.3}", s.attitude_gap_s));
                    }
                    if s.attitude_stale {
                        diagnostics.warn("imu.stale", format!(
                            "frame {:.3}: no Imu sample on {} within {:.3} s of the scan (more than imu_timeout_s = {} s): \
                             platform attitude held, not extrapolated",
                            stamp.as_secs_f64(), p.imu_topic, s.attitude_gap_s, p.imu_timeout_s
                        ));
                    }
                    if render_ahead {
                        let delay_s = (period_s - 3.0 * render_s).clamp(0.0, 0.5 * period_s);
                        render_next = Some((k + 1, t_start + scan_duration + delay_s));
                    }
                }
                _ = async {
                    match render_next {
                        Some((_, at_s)) => clock.sleep_until(&node, at_s, f64::NEG_INFINITY).await,
                        None => std::future::pending().await,
                    }
                } => {
                    let Some((next, _)) = render_next.take() else { continue };
                    let t0 = Instant::now();
                    match tokio::task::block_in_place(|| backend.acquire(pacer.start_s(next))) {
                        Ok(f) => ready = Some((next, f)),
                        Err(e) => diagnostics.error("backend", e.to_string()),
                    }
                    render_s = t0.elapsed().as_secs_f64();
                    diagnostics.set("frame_generation_ms", format!("{:.1}", render_s * 1e3));
                }
                m = async {
                    match &imu_sub {
                        Some(s) => s.recv().await,
                        None => std::future::pending().await,
                    }
                } => {
                    match imu_attitude(&m) {
                        Ok((q, w)) => {
                            let t = (m.header.stamp.as_nanos() - start_ros.as_nanos()) as f64 * 1e-9;
                            match backend.platform_attitude(t, q, w) {
                                Ok(AttitudePush::Appended) => diagnostics.count("received.imu"),
                                Ok(AttitudePush::Restarted { previous_newest_s, dropped }) => {
                                    diagnostics.count("received.imu");
                                    let why = format!(
                                        "Imu stamp {:.3} s is {:.3} s older than the newest held ({:.3} s; \
                                         more than imu_clock_jump_s = {} s): clock jump, restarted IMU, looping bag or a \
                                         sample stamped in the future; attitude track restarted ({dropped} samples dropped)",
                                        m.header.stamp.as_secs_f64(),
                                        previous_newest_s - t,
                                        start_ros.as_secs_f64() + previous_newest_s,
                                        p.imu_clock_jump_s
                                    );
                                    tracing::warn!("{why}");
                                    diagnostics.warn("imu.track_reset", why);
                                }
                                Err(e) => diagnostics.warn("rejected.imu.invalid", e.to_string()),
                            }
                        }
                        Err(key) => diagnostics.warn(key, "Imu without orientation (orientation_covariance[0] = -1)"),
                    }
                }
            }
        }
    })
}
