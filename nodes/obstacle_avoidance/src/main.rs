//! The `obstacle_avoidance` ROS 2 node: thin glue around the library's [`ObstacleAvoidance`] state.
//!
//! Subscribes `/joint_states` (sensor_msgs/JointState), `scanner/range`, `scanner/range_sigma`
//! (sensor_msgs/Image 32FC1), `scanner/scan_info` (fts_msgs/ScanInfo) and `obstacles/check_trajectory`
//! (trajectory_msgs/JointTrajectory); publishes `obstacles/report` (fts_msgs/ObstacleReport),
//! `obstacles/stop` (std_msgs/Bool, latched), `obstacles/markers` (visualization_msgs/MarkerArray),
//! `obstacles/trajectory_verdict` (fts_msgs/TrajectoryVerdict) and `/diagnostics`.
//!
//! A frame is integrated when its range image and ScanInfo (matched by header.stamp) have arrived,
//! with the sigma image of the same stamp if it came; a frame whose sigma never arrives is integrated
//! without it when the next frame completes (counted). Everything dropped or rejected is counted in
//! `/diagnostics`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use fts_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use fts_msgs::msg::{
    LinkClearance as LinkClearanceMsg, ObstacleReport, ScanInfo, TrajectoryVerdict as VerdictMsg,
};
use fts_msgs::sensor_msgs::{Image, JointState};
use fts_msgs::std_msgs::{Bool, ColorRGBA, Header};
use fts_msgs::trajectory_msgs::JointTrajectory;
use fts_msgs::visualization_msgs::{Marker, MarkerArray};
use fts_node::{Diagnostics, NodeParams, Qos};
use nalgebra::UnitQuaternion;
use obstacle_avoidance::{
    ClearanceReport, ClearanceStatus, LinkClearance, ObstacleAvoidance, Params, RangeScan,
    Trajectory, TrajectoryPoint, TrajectoryVerdict,
};
use serde::{Deserialize, Serialize};

/// The library's parameter struct, declared to `ros2 param` through fts_node.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct NodeConfig(Params);

impl NodeParams for NodeConfig {
    fn validate(&self) -> Result<(), String> {
        self.0.validate().map_err(|e| e.to_string())
    }

    /// The robot loads (URDF, meshes, its frames), before the node joins the graph.
    fn check_resources(&self) -> Result<(), String> {
        load_robot(&self.0)
            .map(|_| ())
            .map_err(|e| format!("{e:#}"))
    }
}

/// The checker of the robot of `params.urdf_path` (found from the current directory upwards,
/// meshes also under `AMENT_PREFIX_PATH`).
fn load_robot(params: &Params) -> anyhow::Result<ObstacleAvoidance> {
    let cwd = std::env::current_dir().context("current directory")?;
    let roots: Vec<PathBuf> = std::env::var_os("AMENT_PREFIX_PATH")
        .map(|v| std::env::split_paths(&v).collect())
        .unwrap_or_default();
    ObstacleAvoidance::load(params.clone(), &cwd, &roots)
        .with_context(|| format!("urdf_path = {}", params.urdf_path))
}

/// Frames waiting for their other parts, by stamp [ns].
#[derive(Default)]
struct Pending {
    range: BTreeMap<i64, Image>,
    sigma: BTreeMap<i64, Image>,
    info: BTreeMap<i64, ScanInfo>,
}

const MAX_PENDING: usize = 5;

/// Removes entries older than `k`; returns how many.
fn drop_older<T>(m: &mut BTreeMap<i64, T>, k: i64) -> usize {
    let keep = m.split_off(&k);
    let n = m.len();
    *m = keep;
    n
}

fn stamp_ns(h: &Header) -> i64 {
    h.stamp.as_nanos()
}

fn bound<T>(m: &mut BTreeMap<i64, T>, diag: &Diagnostics, what: &str) {
    while m.len() > MAX_PENDING {
        m.pop_first();
        diag.count(&format!("dropped.unmatched_{what}"));
    }
}

/// Files a part of a frame under its stamp. A part whose stamp is already pending replaces the
/// earlier one (the newer message wins) and the replaced one is counted as
/// `dropped.duplicate_{what}`; then the oldest parts beyond [`MAX_PENDING`] are dropped and
/// counted as `dropped.unmatched_{what}`.
fn insert_pending<T>(m: &mut BTreeMap<i64, T>, k: i64, v: T, diag: &Diagnostics, what: &str) {
    if m.insert(k, v).is_some() {
        diag.count(&format!("dropped.duplicate_{what}"));
    }
    bound(m, diag, what);
}

/// How often a recurring, harmless-but-notable input problem is raised to WARN again.
const REPEAT_WARNING_PERIOD: Duration = Duration::from_secs(60);

/// Rate limit of a WARN about a set of names: due when the set grew, or when the last one is at
/// least [`REPEAT_WARNING_PERIOD`] old.
#[derive(Default)]
struct RepeatWarning {
    last: Option<(Instant, usize)>,
}

impl RepeatWarning {
    /// Whether to warn now about `distinct` names seen so far; records the warning if so.
    fn due(&mut self, distinct: usize, now: Instant) -> bool {
        let due = match self.last {
            None => true,
            Some((t, n)) => {
                distinct > n || now.saturating_duration_since(t) >= REPEAT_WARNING_PERIOD
            }
        };
        if due {
            self.last = Some((now, distinct));
        }
        due
    }
}

/// Converts and integrates one frame; returns a problem description on bad input.
fn integrate(
    state: &mut ObstacleAvoidance,
    range: &Image,
    sigma: Option<&Image>,
    info: &ScanInfo,
    diag: &Diagnostics,
) -> Result<(), String> {
    let (w, h) = (info.width, info.height);
    let r = fts_msgs::image::pixels_of_size::<f32>(range, w, h)
        .map_err(|e| format!("range image: {e}"))?;
    let s = match sigma {
        Some(img) => Some(
            fts_msgs::image::pixels_of_size::<f32>(img, w, h)
                .map_err(|e| format!("range_sigma image: {e}"))?,
        ),
        None => None,
    };
    let rowq: Vec<UnitQuaternion<f64>> = info
        .row_reference_from_scanner
        .iter()
        .enumerate()
        .map(|(i, q)| {
            q.to_unit().ok_or_else(|| {
                format!("scan_info row_reference_from_scanner[{i}] is not a valid quaternion")
            })
        })
        .collect::<Result<_, _>>()?;
    let scan = RangeScan {
        width: w as usize,
        height: h as usize,
        range_m: &r,
        range_sigma_m: s.as_deref(),
        column_azimuth_rad: &info.column_azimuth_rad,
        row_elevation_rad: &info.row_elevation_rad,
        row_reference_from_scanner: &rowq,
        stamp_s: info.header.stamp.as_secs_f64(),
    };
    let st = state.insert_scan(&scan).map_err(|e| e.to_string())?;
    diag.tick("scans");
    diag.add("pixels.hits", st.hits);
    diag.add("pixels.no_return", st.no_return);
    diag.add("pixels.below_min_range", st.below_min_range);
    diag.add("pixels.too_noisy", st.too_noisy);
    diag.add("pixels.self_filtered", st.self_filtered);
    diag.add("pixels.beyond_integration_range", st.beyond_range);
    diag.add("cells.capacity_dropped", st.capacity_dropped);
    diag.add("bricks.evicted", st.bricks_evicted);
    diag.add("bricks.forgotten", st.bricks_forgotten);
    if st.capacity_dropped > 0 {
        diag.warn(
            "occupancy",
            format!(
                "map full (max_bricks): {} cell updates dropped in the last scan",
                st.capacity_dropped
            ),
        );
    }
    diag.set("map.bricks", state.map().brick_count());
    diag.set("map.memory_bytes", state.map().memory_bytes());
    Ok(())
}

fn point(p: &nalgebra::Point3<f64>) -> Point {
    if p.coords.iter().all(|v| v.is_finite()) {
        Point {
            x: p.x,
            y: p.y,
            z: p.z,
        }
    } else {
        Point {
            x: f64::NAN,
            y: f64::NAN,
            z: f64::NAN,
        }
    }
}

fn link_msg(l: &LinkClearance) -> LinkClearanceMsg {
    LinkClearanceMsg {
        link_name: l.link_name.clone(),
        status: l.status as u8,
        distance_m: l.distance_m,
        point_on_link: point(&l.point_on_link),
        point_on_obstacle: point(&l.point_on_obstacle),
        obstacle: l.obstacle.clone(),
        self_collision: l.self_collision,
    }
}

fn report_msg(r: &ClearanceReport, header: Header, p: &Params) -> ObstacleReport {
    ObstacleReport {
        header,
        links: r.links.iter().map(link_msg).collect(),
        self_collisions: r.self_collisions.iter().map(link_msg).collect(),
        stop: r.stop,
        min_clearance_m: r.min_clearance_m,
        closest_link: r.closest_link.clone(),
        warning_margin_m: p.warning_margin_m,
        stop_margin_m: p.stop_margin_m,
        occupied_voxels: u32::try_from(r.occupied_voxels).unwrap_or(u32::MAX),
        unknown_as_occupied: r.unknown_as_occupied,
    }
}

fn color(s: ClearanceStatus) -> ColorRGBA {
    let (r, g, b) = match s {
        ClearanceStatus::Clear => (0.1, 0.8, 0.1),
        ClearanceStatus::Warning => (1.0, 0.8, 0.0),
        ClearanceStatus::Stop => (1.0, 0.3, 0.0),
        ClearanceStatus::Collision => (1.0, 0.0, 0.0),
    };
    ColorRGBA { r, g, b, a: 1.0 }
}

fn markers(
    state: &mut ObstacleAvoidance,
    r: &ClearanceReport,
    header: Header,
    truncated: &Diagnostics,
) -> MarkerArray {
    let p = state.params().clone();
    let res = p.voxel_size_m;
    let identity = Pose {
        position: Point {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    let mut cubes = Marker {
        header: header.clone(),
        ns: "occupied".into(),
        id: 0,
        r#type: Marker::CUBE_LIST,
        action: Marker::ADD,
        pose: identity,
        scale: Vector3 {
            x: res,
            y: res,
            z: res,
        },
        color: ColorRGBA {
            r: 0.3,
            g: 0.5,
            b: 1.0,
            a: 0.6,
        },
        ..Default::default()
    };
    // The occupied cells (unknown space treated as occupied is not drawn), at most
    // marker_max_voxels of them: the rest are counted (markers.truncated_voxels).
    let mut occupied = state
        .index()
        .cube_centers()
        .into_iter()
        .filter(|&(_, unknown)| !unknown);
    for (c, _) in occupied.by_ref().take(p.marker_max_voxels as usize) {
        cubes.points.push(Point {
            x: f64::from(c.x),
            y: f64::from(c.y),
            z: f64::from(c.z),
        });
    }
    truncated.add("markers.truncated_voxels", occupied.count() as u64);
    let mut lines = Marker {
        header,
        ns: "closest_points".into(),
        id: 1,
        r#type: Marker::LINE_LIST,
        action: Marker::ADD,
        pose: identity,
        scale: Vector3 {
            x: 0.01,
            y: 0.0,
            z: 0.0,
        },
        color: ColorRGBA {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        },
        ..Default::default()
    };
    for l in r.links.iter().chain(&r.self_collisions) {
        if l.distance_m.is_finite() && l.status != ClearanceStatus::Clear {
            lines.points.push(point(&l.point_on_link));
            lines.points.push(point(&l.point_on_obstacle));
            lines.colors.push(color(l.status));
            lines.colors.push(color(l.status));
        }
    }
    MarkerArray {
        markers: vec![cubes, lines],
    }
}

fn trajectory(msg: &JointTrajectory) -> Trajectory {
    Trajectory {
        joint_names: msg.joint_names.clone(),
        points: msg
            .points
            .iter()
            .map(|p| TrajectoryPoint {
                positions: p.positions.clone(),
                time_from_start_s: p.time_from_start.as_secs_f64(),
            })
            .collect(),
    }
}

fn verdict_msg(v: &TrajectoryVerdict, header: Header) -> VerdictMsg {
    VerdictMsg {
        header,
        collision_free: v.collision_free,
        first_collision_time_s: v.first_collision_time_s,
        first_colliding_link: v.first_colliding_link.clone(),
        obstacle: v.obstacle.clone(),
        min_clearance_m: v.min_clearance_m,
        samples_checked: v.samples_checked,
        reason: v.reason.clone(),
    }
}

fn main() -> ExitCode {
    fts_node::main::<NodeConfig, _, _>("obstacle_avoidance", |mut node| async move {
        let params = node.params().0;
        let mut state = load_robot(&params)?;
        tracing::info!(
            "robot '{}': {} links, {} joints, {} self-collision pairs checked, {} allowed",
            state.checker().model().name(),
            state.checker().model().links().len(),
            state.checker().model().joints().len(),
            state.checker().self_pairs().len(),
            state.checker().acm().allowed_pairs().len()
        );
        let diag = node.diagnostics();
        let base = params.base_frame.clone();

        let report_pub = node.publisher::<ObstacleReport>("obstacles/report", Qos::State)?;
        let stop_pub = node.publisher::<Bool>("obstacles/stop", Qos::Latched)?;
        let marker_pub = node.publisher::<MarkerArray>("obstacles/markers", Qos::State)?;
        let verdict_pub =
            node.publisher::<VerdictMsg>("obstacles/trajectory_verdict", Qos::State)?;
        let joints_sub = node.subscription::<JointState>("/joint_states", Qos::Sensor)?;
        let range_sub = node.subscription::<Image>("scanner/range", Qos::Sensor)?;
        let sigma_sub = node.subscription::<Image>("scanner/range_sigma", Qos::Sensor)?;
        let info_sub = node.subscription::<ScanInfo>("scanner/scan_info", Qos::Sensor)?;
        let traj_sub =
            node.subscription::<JointTrajectory>("obstacles/check_trajectory", Qos::State)?;
        // Verdicts of the trajectory checks running on blocking threads, in the order they end.
        let (verdict_tx, mut verdict_rx) = tokio::sync::mpsc::unbounded_channel::<(
            fts_msgs::std_msgs::Header,
            obstacle_avoidance::Result<TrajectoryVerdict>,
        )>();

        let mut last_stop: Option<bool> = None;
        let mut dependent_warning = RepeatWarning::default();
        let mut pending = Pending::default();
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / params.report_rate_hz));
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let r = state.report();
                    let header = node.header(&base);
                    if let Err(e) = report_pub.publish(report_msg(&r, header.clone(), &params)) {
                        tracing::warn!("report: {e:#}");
                    }
                    if last_stop != Some(r.stop) {
                        stop_pub.publish(Bool { data: r.stop })?;
                        if r.stop {
                            if let Some(w) = r.worst() {
                                tracing::warn!("STOP: link '{}' {:.3} m from {}", w.link_name, w.distance_m, w.obstacle);
                            }
                            diag.count("stop.raised");
                        }
                        last_stop = Some(r.stop);
                    }
                    if let Err(e) = marker_pub.publish(markers(&mut state, &r, header, &diag)) {
                        tracing::warn!("markers: {e:#}");
                    }
                    diag.tick("reports");
                    diag.set("stop", r.stop);
                    diag.set("min_clearance_m", format!("{:.3}", r.min_clearance_m));
                    diag.set("closest_link", &r.closest_link);
                    diag.set("occupied_voxels", r.occupied_voxels);
                    let js = state.joints().stats().clone();
                    diag.set("joint_states.unknown_names", js.unknown_names);
                    diag.set("joint_states.non_finite", js.non_finite);
                    diag.set("joint_states.rejected", js.rejected_messages);
                    diag.set("joint_states.out_of_limits", js.out_of_limits);
                    diag.set("joint_states.dependent_names", js.dependent_names);
                    diag.set("joint_states.never_received", state.joints().missing(state.checker().model()).count());
                }
                m = joints_sub.recv() => {
                    diag.count("received.joint_states");
                    match state.update_joint_state(&m.name, &m.position) {
                        Ok(s) => {
                            if s.unknown > 0 {
                                let names: Vec<&str> = state.joints().unknown_names().collect();
                                diag.warn("joint_states", format!("unknown joint names (first seen): {}", names.join(", ")));
                            }
                            if s.dependent > 0 && dependent_warning.due(state.joints().dependent_names_seen(), Instant::now()) {
                                let names: Vec<&str> = state.joints().dependent_names().collect();
                                diag.warn(
                                    "joint_states",
                                    format!(
                                        "positions of fixed or mimic joints ignored (mimics follow their source joint; counted in joint_states.dependent_names): {}",
                                        names.join(", ")
                                    ),
                                );
                            }
                        }
                        Err(e) => diag.warn("joint_states", e.to_string()),
                    }
                }
                m = range_sub.recv() => {
                    diag.count("received.range");
                    insert_pending(&mut pending.range, stamp_ns(&m.header), m, &diag, "range");
                }
                m = sigma_sub.recv() => {
                    diag.count("received.range_sigma");
                    insert_pending(&mut pending.sigma, stamp_ns(&m.header), m, &diag, "range_sigma");
                }
                m = info_sub.recv() => {
                    diag.count("received.scan_info");
                    insert_pending(&mut pending.info, stamp_ns(&m.header), m, &diag, "scan_info");
                }
                m = traj_sub.recv() => {
                    diag.count("received.check_trajectory");
                    // On a snapshot, on a blocking thread: a long trajectory (thousands of
                    // samples) must not hold up the reports, the stop flag and the scans.
                    let header = node.header(&base);
                    let check = state.trajectory_check();
                    let traj = trajectory(&m);
                    let done = verdict_tx.clone();
                    tokio::task::spawn_blocking(move || {
                        let _ = done.send((header, check.run(&traj)));
                    });
                }
                Some((header, result)) = verdict_rx.recv() => {
                    state.count_trajectory(&result);
                    let v = match result {
                        Ok(v) => v,
                        Err(e) => {
                            diag.warn("trajectory", e.to_string());
                            TrajectoryVerdict {
                                collision_free: false,
                                first_collision_time_s: -1.0,
                                first_colliding_link: String::new(),
                                obstacle: String::new(),
                                min_clearance_m: f64::NAN,
                                samples_checked: 0,
                                reason: format!("rejected: {e}"),
                            }
                        }
                    };
                    verdict_pub.publish(verdict_msg(&v, header))?;
                }
            }
            // Integrate every complete frame (oldest first).
            let complete: Vec<i64> = pending
                .range
                .keys()
                .filter(|k| pending.info.contains_key(k))
                .copied()
                .collect();
            for k in complete {
                let newer_complete = pending
                    .range
                    .keys()
                    .any(|&j| j > k && pending.info.contains_key(&j));
                if !pending.sigma.contains_key(&k) && !newer_complete {
                    continue; // wait a little for the sigma image
                }
                let (Some(range), Some(info)) = (pending.range.remove(&k), pending.info.remove(&k))
                else {
                    continue;
                };
                let sigma = pending.sigma.remove(&k);
                if sigma.is_none() {
                    diag.count("frames.without_sigma");
                }
                if let Err(e) = integrate(&mut state, &range, sigma.as_ref(), &info, &diag) {
                    diag.count("frames.rejected");
                    diag.warn("scan", e);
                }
                // Parts older than an integrated frame can never complete.
                let n = drop_older(&mut pending.range, k)
                    + drop_older(&mut pending.info, k)
                    + drop_older(&mut pending.sigma, k);
                if n > 0 {
                    diag.add("dropped.stale_parts", n as u64);
                }
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_replaced_pending_part_is_counted_and_the_newer_kept() {
        let d = Diagnostics::new("/fts/test");
        let mut m = BTreeMap::new();
        insert_pending(&mut m, 7, "first", &d, "range");
        insert_pending(&mut m, 8, "other stamp", &d, "range");
        assert_eq!(d.counter("dropped.duplicate_range"), 0, "distinct stamps");
        insert_pending(&mut m, 7, "second", &d, "range");
        insert_pending(&mut m, 7, "third", &d, "range");
        assert_eq!(d.counter("dropped.duplicate_range"), 2);
        assert_eq!(m.get(&7), Some(&"third"));
        assert_eq!(m.len(), 2);
        // Every message is accounted for: pending + duplicates + unmatched = inserted.
        for k in 100..110 {
            insert_pending(&mut m, k, "x", &d, "range");
        }
        let inserted = 4 + 10;
        let accounted = m.len() as u64
            + d.counter("dropped.duplicate_range")
            + d.counter("dropped.unmatched_range");
        assert_eq!(m.len(), MAX_PENDING);
        assert_eq!(accounted, inserted);
        assert_eq!(d.counter("dropped.duplicate_scan_info"), 0, "per topic");
    }

    #[test]
    fn repeat_warning_is_due_for_new_names_or_after_its_period() {
        let t0 = Instant::now();
        let mut w = RepeatWarning::default();
        assert!(w.due(1, t0), "first sighting");
        assert!(!w.due(1, t0 + Duration::from_secs(1)), "not per message");
        assert!(!w.due(1, t0 + Duration::from_secs(59)));
        assert!(w.due(2, t0 + Duration::from_secs(59)), "a new name");
        let t1 = t0 + Duration::from_secs(59);
        assert!(!w.due(2, t1 + Duration::from_secs(30)));
        assert!(w.due(2, t1 + REPEAT_WARNING_PERIOD), "once in a while");
    }
}
