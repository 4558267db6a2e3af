//! `pose_kalman`: the ROS 2 node around the [`pose_kalman`] filter (paper section 2, Table 1).
//!
//! Subscribes (under the node namespace, default `/fts`):
//! * `matching/pose` (geometry_msgs/PoseWithCovarianceStamped): the model matcher's pose measurement;
//! * `matching/match` (fts_msgs/ModelMatch), when `use_equivalent_poses` is true: the same measurement with
//!   the model's symmetry-equivalent poses. The pose and the match of one frame share a stamp: a pose
//!   waits up to `match_wait_s` for its match and is then dropped in its favour (`measurements.superseded_by_match`);
//!   a pose whose match does not come in time is used alone (the filter re-filters the late arrival, so the
//!   wait costs no accuracy), and a match arriving after its pose was used is counted as
//!   `measurements.duplicate_stamp`. Matches with `matched = false` are counted (`matches.no_match`),
//!   except coarse centroids (`mode = "centroid"`, counted `matches.centroid`), whose position-only pose
//!   (rotation variance 1e6 rad²) is used like a match's: the filter updates the position only and reports
//!   the attitude as unavailable (NaN in docking_state, rotation variance 1e6 in pose and odometry) until a
//!   full pose arrives.
//!
//! Both inputs use the SENSOR preset (best effort), which matches reliable and best-effort publishers alike
//! (robot_localization's choice); `qos_overrides.<topic>.subscription.reliability` changes it.
//!
//! Publishes at `publish_rate_hz` (default 50 Hz), and at once after every accepted measurement, the
//! filter's prediction to the current ROS time:
//! `target/pose` (PoseWithCovarianceStamped), `target/odometry` (nav_msgs/Odometry: pose in
//! `reference_frame`, twist in `target_frame` axes, the angular part relative to the reference frame), TF
//! `reference_frame -> target_frame`, and `target/docking_state` (fts_msgs/DockingState, Table 1 with 1σ),
//! all RELIABLE. While no estimate exists or the track is lost, only `target/docking_state` is published,
//! with `valid = false` (quantities NaN before the first measurement). `/diagnostics` carries the status,
//! the time since the last accepted measurement, the filter's counters (`filter.*`) and the 1σ of position
//! and attitude; every rejected measurement raises a WARN naming the reason.

use std::collections::VecDeque;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use fts_msgs::builtin_interfaces::Time;
use fts_msgs::geometry_msgs::{
    self as gm, PoseWithCovariance, PoseWithCovarianceStamped, Transform, TransformStamped, Twist,
    TwistWithCovariance,
};
use fts_msgs::msg::{DockingState, ModelMatch};
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::std_msgs::Header;
use fts_msgs::tf2_msgs::TFMessage;
use fts_node::{Diagnostics, FtsNode, NodeParams, Qos};
use nalgebra::{Quaternion, Vector3};
use pose_kalman::{
    Accepted, AttitudeUnavailable, Counters, Error, Estimate, Params, PlatformTransforms,
    PoseFilter, PoseMeasurement, Rejection,
};
use serde::{Deserialize, Serialize};

/// The library's parameters, as the node's ROS parameters (same names, same defaults).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct NodeConfig(Params);

impl NodeParams for NodeConfig {
    fn validate(&self) -> Result<(), String> {
        self.0.validate().map_err(|e| match e {
            Error::InvalidParameter {
                name,
                value,
                allowed,
            } => format!("{name} = {value}: must be in {allowed}"),
        })
    }

    /// Filter tuning can change at run time (`ros2 param set`); frames, topics, rates and the process
    /// model are fixed at start-up.
    fn dynamic_parameters() -> &'static [&'static str] {
        &[
            "linear_accel_noise_mps2_per_sqrt_hz",
            "lateral_accel_noise_mps2_per_sqrt_hz",
            "angular_accel_noise_radps2_per_sqrt_hz",
            "initial_angular_accel_noise_radps2_per_sqrt_hz",
            "measurement_time_sigma_s",
            "initial_velocity_sigma_mps",
            "initial_angular_rate_sigma_radps",
            "mahalanobis_gate_chi2",
            "min_position_variance_m2",
            "min_rotation_variance_rad2",
            "max_measurement_std_m",
            "history_s",
            "coasting_after_s",
            "reinit_timeout_s",
            "stamp_jump_confirmations",
            "tracking_after_measurements",
            "converged_velocity_sigma_mps",
            "converged_angular_rate_sigma_radps",
            "converged_consistent_measurements",
            "converged_innovation_chi2",
            "reacquire_after_gated",
            "position_only_gate_chi2",
            "match_wait_s",
            "measurement_covariance_scale",
            "adaptive_measurement_noise",
            "adaptive_noise_window",
            "max_adaptive_noise_scale",
        ]
    }
}

fn main() -> ExitCode {
    fts_node::main::<NodeConfig, _, _>("pose_kalman", |node| async move { run(node).await })
}

/// Logs each key at most once a second.
struct Throttle(std::collections::HashMap<&'static str, Instant>);

impl Throttle {
    fn ready(&mut self, key: &'static str) -> bool {
        let now = Instant::now();
        match self.0.get(key) {
            Some(t) if now.duration_since(*t) < Duration::from_secs(1) => false,
            _ => {
                self.0.insert(key, now);
                true
            }
        }
    }
}

async fn run(mut node: FtsNode<NodeConfig>) -> anyhow::Result<()> {
    let mut params = node.params().0;
    let mut filter = PoseFilter::new(&params)?;
    let mut updates = Some(node.param_updates());
    let pose_sub = node.subscription::<PoseWithCovarianceStamped>("matching/pose", Qos::Sensor)?;
    let match_sub = if params.use_equivalent_poses {
        Some(node.subscription::<ModelMatch>("matching/match", Qos::Sensor)?)
    } else {
        None
    };
    let pose_pub = node.publisher::<PoseWithCovarianceStamped>("target/pose", Qos::State)?;
    let odom_pub = node.publisher::<Odometry>("target/odometry", Qos::State)?;
    let dock_pub = node.publisher::<DockingState>("target/docking_state", Qos::State)?;
    let tf_pub = if params.publish_tf {
        Some(node.tf_publisher()?)
    } else {
        None
    };
    let stabilise = !params.platform_frame.is_empty();
    let tf_sub = if stabilise {
        Some(node.subscription::<TFMessage>("/tf", Qos::State)?)
    } else {
        None
    };
    let tf_static_sub = if stabilise {
        Some(node.subscription::<TFMessage>("/tf_static", Qos::Latched)?)
    } else {
        None
    };
    let mut platform = PlatformTransforms::new(
        &params.platform_frame,
        &params.reference_frame,
        params.history_s + 2.0,
        params.attitude_max_extrapolation_s,
    );
    let diag = node.diagnostics();
    // Poses waiting for the match of the same stamp (only with use_equivalent_poses).
    let mut pending: VecDeque<(Instant, PoseMeasurement)> = VecDeque::new();
    let mut wait = Duration::from_secs_f64(params.match_wait_s);
    let mut throttle = Throttle(Default::default());
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / params.publish_rate_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    // Outputs go out at publish_rate_hz and also at once after every accepted measurement, so a
    // new scan's information reaches the users without waiting for the next tick (latency).
    let mut publish_now = false;
    loop {
        if std::mem::take(&mut publish_now) {
            let now = node.now().as_secs_f64();
            let est = output_estimate(&filter, &platform, &diag, &mut throttle, now);
            report(&diag, &filter, est.as_ref());
            let mut publish_errors = Vec::new();
            if let Err(e) = dock_pub.publish(docking_message(&params, est.as_ref(), now)) {
                publish_errors.push(e);
            }
            if let Some(e) = est.as_ref().filter(|e| e.is_valid()) {
                if let Err(err) = pose_pub.publish(pose_message(&params, e)) {
                    publish_errors.push(err);
                }
                if let Err(err) = odom_pub.publish(odometry_message(&params, e)) {
                    publish_errors.push(err);
                }
                if let Some(tf) = &tf_pub
                    && let Err(err) = tf.publish(tf_message(&params, e))
                {
                    publish_errors.push(err);
                }
            }
            for e in publish_errors {
                if throttle.ready("publish") {
                    tracing::warn!("{e:#}");
                }
            }
            diag.tick("published");
        }
        tokio::select! {
            _ = tick.tick() => {
                while pending.front().is_some_and(|(t, _)| t.elapsed() >= wait) {
                    if let Some((_, m)) = pending.pop_front() {
                        let m = with_attitude(&params, &filter, &mut platform, &diag, m);
                        handle(&mut filter, &diag, &mut throttle, "pose", m, node.now().as_secs_f64());
                    }
                }
                publish_now = true;
            }
            changed = param_changed(&mut updates) => {
                let Some(next) = changed else {
                    // The parameter service is gone (shutting down): no more updates.
                    updates = None;
                    continue;
                };
                match filter.set_params(&next) {
                    Ok(()) => {
                        wait = Duration::from_secs_f64(next.match_wait_s);
                        // The platform TF is kept for the filter's re-filtering window and 2 s more.
                        platform.set_history_s(next.history_s + 2.0);
                        params = next;
                        tracing::info!("filter parameters updated");
                    }
                    Err(e) => diag.warn("parameters.refused", e.to_string()),
                }
            }
            m = pose_sub.recv() => {
                diag.tick("received.pose");
                let meas = check_frame(&params, &m.header)
                    .and_then(|()| measurement(&m.header, &m.pose, &[]));
                match meas {
                    Ok(meas) if match_sub.is_some() && !wait.is_zero() => {
                        pending.push_back((Instant::now(), meas));
                        // Bound the queue whatever the rates (a pose waits at most match_wait_s anyway).
                        while pending.len() > 1000 {
                            if let Some((_, m)) = pending.pop_front() {
                                let m = with_attitude(&params, &filter, &mut platform, &diag, m);
                                let now = node.now().as_secs_f64();
                                publish_now |= handle(&mut filter, &diag, &mut throttle, "pose", m, now);
                            }
                        }
                    }
                    meas => {
                        let meas = meas.and_then(|m| with_attitude(&params, &filter, &mut platform, &diag, m));
                        let now = node.now().as_secs_f64();
                        publish_now |= handle(&mut filter, &diag, &mut throttle, "pose", meas, now);
                    }
                }
            }
            m = recv_optional(&match_sub) => {
                diag.tick("received.match");
                // A coarse centroid (matched = false, mode "centroid") carries a position-only pose, which
                // is used like a match's (docs/architecture.md); other no-matches carry nothing.
                if !m.matched && m.mode != "centroid" {
                    diag.count("matches.no_match");
                    continue;
                }
                if !m.matched {
                    diag.count("matches.centroid");
                }
                let meas = check_frame(&params, &m.header)
                    .and_then(|()| measurement(&m.header, &m.pose, &m.equivalent_poses));
                if let Ok(meas) = &meas {
                    let before = pending.len();
                    pending.retain(|(_, p)| p.stamp_s != meas.stamp_s);
                    diag.add("measurements.superseded_by_match", (before - pending.len()) as u64);
                }
                let meas = meas.and_then(|m| with_attitude(&params, &filter, &mut platform, &diag, m));
                let now = node.now().as_secs_f64();
                publish_now |= handle(&mut filter, &diag, &mut throttle, "match", meas, now);
            }
            m = recv_optional(&tf_sub) => {
                add_tf(&mut platform, &diag, &m, false);
            }
            m = recv_optional(&tf_static_sub) => {
                add_tf(&mut platform, &diag, &m, true);
            }
        }
    }
}

/// The next parameter set, or `None` once the sender is gone (pending forever without a receiver).
async fn param_changed(
    updates: &mut Option<tokio::sync::watch::Receiver<NodeConfig>>,
) -> Option<Params> {
    match updates {
        Some(u) => match u.changed().await {
            Ok(()) => Some(u.borrow_and_update().0.clone()),
            Err(_) => None,
        },
        None => std::future::pending().await,
    }
}

async fn recv_optional<M: fts_msgs::RosMessage>(s: &Option<fts_node::Subscription<M>>) -> M {
    match s {
        Some(s) => s.recv().await,
        None => std::future::pending().await,
    }
}

/// Feeds TF into the platform transforms: static ones always, time-varying ones whose parent is the
/// platform frame. Invalid transforms are counted.
fn add_tf(platform: &mut PlatformTransforms, diag: &Diagnostics, m: &TFMessage, is_static: bool) {
    for t in &m.transforms {
        let Some(iso) = t.transform.to_isometry() else {
            diag.warn(
                "tf.invalid",
                format!(
                    "TF {} -> {}: non-finite or zero-quaternion transform",
                    t.header.frame_id, t.child_frame_id
                ),
            );
            continue;
        };
        if !is_static && !t.header.stamp.is_normalised() {
            diag.warn(
                "tf.invalid",
                format!(
                    "TF {} -> {}: stamp nanosec {} must be below 1e9",
                    t.header.frame_id, t.child_frame_id, t.header.stamp.nanosec
                ),
            );
            continue;
        }
        let r = if is_static {
            platform
                .add_static(&t.header.frame_id, &t.child_frame_id, iso)
                .map(|()| true)
        } else {
            platform.add_dynamic(
                t.header.stamp.as_secs_f64(),
                &t.header.frame_id,
                &t.child_frame_id,
                iso,
            )
        };
        match r {
            Ok(true) => diag.count(if is_static {
                "tf.static_received"
            } else {
                "tf.platform_received"
            }),
            Ok(false) => {}
            Err(e) => diag.warn(
                "tf.refused",
                format!("TF {} -> {}: {e}", t.header.frame_id, t.child_frame_id),
            ),
        }
    }
}

/// Attaches `odom_from_reference` at the measurement's stamp (policy). Stabilisation off
/// (`platform_frame` empty): unchanged. Attitude available: attached. No platform TF at all, or none for
/// longer than `reinit_timeout_s` (the platform TF stopped): used unstabilised (the reference frame taken
/// as inertial; `attitude.unavailable` counted), unless the track is stabilised, when it is rejected
/// (`rejected.no_attitude`: a stabilised track must not take an unrotated measurement; it re-initialises
/// unstabilised once it times out). Platform TF present but not at this stamp (too late, too old, or no
/// static chain to the reference frame): rejected (`rejected.no_attitude`).
fn with_attitude(
    params: &Params,
    filter: &PoseFilter,
    platform: &mut PlatformTransforms,
    diag: &Diagnostics,
    mut m: PoseMeasurement,
) -> Result<PoseMeasurement, (&'static str, String)> {
    if params.platform_frame.is_empty() {
        return Ok(m);
    }
    if platform
        .newest_s()
        .is_some_and(|t| m.stamp_s - t > params.reinit_timeout_s)
    {
        diag.warn(
            "attitude.stopped",
            format!(
                "no platform TF from '{}' for more than reinit_timeout_s: dropped its history",
                params.platform_frame
            ),
        );
        platform.clear_dynamic();
    }
    match platform.motion_at(m.stamp_s) {
        Ok(motion) => {
            if platform.newest_s().is_some_and(|t| m.stamp_s > t + 1e-9) {
                diag.count("attitude.extrapolated");
            }
            m.odom_from_reference = Some(motion.odom_from_reference);
            Ok(m)
        }
        Err(AttitudeUnavailable::NoPlatformTf(f)) if !filter.is_stabilised() => {
            diag.warn(
                "attitude.unavailable",
                format!(
                    "no TF from '{f}' yet: filtering in {} unstabilised (platform rotation taken as target motion)",
                    params.reference_frame
                ),
            );
            Ok(m)
        }
        Err(e) => Err((
            "rejected.no_attitude",
            format!("measurement at {:.3} s: {e}", m.stamp_s),
        )),
    }
}

/// The estimate at `now_s` in the reference frame; for a stabilised track without the platform motion at
/// `now_s` nothing is published but docking_state (counted `outputs.no_attitude`).
fn output_estimate(
    filter: &PoseFilter,
    platform: &PlatformTransforms,
    diag: &Diagnostics,
    throttle: &mut Throttle,
    now_s: f64,
) -> Option<Estimate> {
    if !filter.is_stabilised() {
        return filter.estimate(now_s);
    }
    match platform.motion_at(now_s) {
        Ok(m) => filter.estimate_in_reference(now_s, Some(&m)),
        Err(e) => {
            diag.warn(
                "outputs.no_attitude",
                format!("output at {now_s:.3} s: {e}"),
            );
            if throttle.ready("outputs.no_attitude") {
                tracing::warn!("output at {now_s:.3} s skipped: {e}");
            }
            None
        }
    }
}

fn check_frame(params: &Params, header: &Header) -> Result<(), (&'static str, String)> {
    if header.frame_id == params.reference_frame {
        Ok(())
    } else {
        Err((
            "rejected.frame",
            format!(
                "measurement in frame '{}', expected reference_frame '{}'",
                header.frame_id, params.reference_frame
            ),
        ))
    }
}

fn to_pose(p: &gm::Pose) -> pose_kalman::Pose {
    pose_kalman::Pose {
        position_m: Vector3::new(p.position.x, p.position.y, p.position.z),
        orientation: Quaternion::new(
            p.orientation.w,
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
        ),
    }
}

/// A stamp in seconds; refused when `nanosec` is out of range (≥ 1e9: not a builtin_interfaces/Time)
/// or the stamp is zero (the header was never set).
fn stamp_s(t: &Time) -> Result<f64, String> {
    if !t.is_normalised() {
        return Err(format!(
            "stamp {} s + {} ns: nanosec must be below 1e9",
            t.sec, t.nanosec
        ));
    }
    if t.sec == 0 && t.nanosec == 0 {
        return Err("stamp is zero (header stamp not set)".into());
    }
    Ok(t.as_secs_f64())
}

/// The measurement of a pose message; an invalid stamp is refused (`rejected.invalid_stamp`).
fn measurement(
    header: &Header,
    pose: &PoseWithCovariance,
    equivalents: &[gm::Pose],
) -> Result<PoseMeasurement, (&'static str, String)> {
    let stamp_s = stamp_s(&header.stamp).map_err(|e| ("rejected.invalid_stamp", e))?;
    Ok(PoseMeasurement {
        stamp_s,
        pose: to_pose(&pose.pose),
        covariance: pose.covariance,
        equivalent_poses: equivalents.iter().map(to_pose).collect(),
        odom_from_reference: None,
    })
}

fn handle(
    filter: &mut PoseFilter,
    diag: &Diagnostics,
    throttle: &mut Throttle,
    source: &'static str,
    meas: Result<PoseMeasurement, (&'static str, String)>,
    now_s: f64,
) -> bool {
    let m = match meas {
        Ok(m) => m,
        Err((key, e)) => {
            diag.warn(key, e.clone());
            if throttle.ready(key) {
                tracing::warn!("{source}: {e}");
            }
            return false;
        }
    };
    let before = *filter.counters();
    let before_newest = filter.last_accepted_s();
    let result = filter.process_at(&m, now_s);
    let after = *filter.counters();
    if after.stamp_jump_reinitialisations > before.stamp_jump_reinitialisations {
        let e = format!(
            "{source} at t = {:.3} s: {} consecutive measurements on a new time line (clock reset or restarted source; the track's newest was at {:.3} s): track re-initialised",
            m.stamp_s,
            filter.params().stamp_jump_confirmations,
            before_newest.unwrap_or(f64::NAN),
        );
        diag.warn("reinitialised.stamp_jump", e.clone());
        tracing::warn!("{e}");
    }
    for (key, n, what) in [
        (
            "measurements.floored_variances",
            after.floored_variances - before.floored_variances,
            "zero, negative or tiny variances raised to the floor",
        ),
        (
            "measurements.repaired_covariances",
            after.repaired_covariances - before.repaired_covariances,
            "covariance not positive definite: correlations dropped",
        ),
        (
            "measurements.renormalised_quaternions",
            after.renormalised_quaternions - before.renormalised_quaternions,
            "orientation quaternion not normalised",
        ),
        (
            "measurements.dropped_equivalent_poses",
            after.dropped_equivalent_poses - before.dropped_equivalent_poses,
            "invalid equivalent poses dropped",
        ),
    ] {
        if n > 0 {
            diag.warn(key, format!("{source}: {n} {what}"));
        }
    }
    match result {
        Ok(Accepted::Initialised { reinitialised }) => {
            diag.tick("measurements.accepted");
            tracing::info!(
                "{} from {source} at t = {:.3} s",
                if reinitialised {
                    "re-initialised"
                } else {
                    "initialised"
                },
                m.stamp_s
            );
            true
        }
        Ok(Accepted::Updated { .. }) => {
            diag.tick("measurements.accepted");
            true
        }
        Err(Rejection::Duplicate { .. }) => {
            diag.count("measurements.duplicate_stamp");
            false
        }
        Err(e) => {
            let key = match e {
                Rejection::Invalid(_) => "rejected.invalid",
                Rejection::Uninformative(_) => "rejected.uninformative_covariance",
                Rejection::Gated { .. } => "rejected.outlier",
                Rejection::TooOld { .. } => "rejected.late",
                Rejection::StampJump { .. } => "rejected.stamp_jump",
                Rejection::Numerical(_) | Rejection::Duplicate { .. } => "rejected.numerical",
            };
            diag.warn(key, e.to_string());
            if throttle.ready(key) {
                tracing::warn!("{source} at t = {:.3} s: {e}", m.stamp_s);
            }
            false
        }
    }
}

fn report(diag: &Diagnostics, filter: &PoseFilter, est: Option<&Estimate>) {
    let Counters {
        received,
        accepted,
        rejected_invalid,
        rejected_uninformative,
        rejected_outlier,
        rejected_late,
        duplicates,
        rejected_stamp_jump,
        stamp_jump_reinitialisations,
        rejected_numerical,
        refiltered,
        floored_variances,
        repaired_covariances,
        renormalised_quaternions,
        dropped_equivalent_poses,
        equivalent_pose_used,
        initialisations,
        reinitialisations,
        frame_changes,
        unconfirmed_reinitialisations,
        noise_scale_changes,
        reacquisitions,
        position_only_updates,
        attitude_initialisations,
    } = *filter.counters();
    for (k, v) in [
        ("filter.received", received),
        ("filter.accepted", accepted),
        ("filter.rejected_invalid", rejected_invalid),
        ("filter.rejected_uninformative", rejected_uninformative),
        ("filter.rejected_outlier", rejected_outlier),
        ("filter.rejected_late", rejected_late),
        ("filter.duplicates", duplicates),
        ("filter.rejected_stamp_jump", rejected_stamp_jump),
        (
            "filter.stamp_jump_reinitialisations",
            stamp_jump_reinitialisations,
        ),
        ("filter.rejected_numerical", rejected_numerical),
        ("filter.refiltered_late", refiltered),
        ("filter.floored_variances", floored_variances),
        ("filter.repaired_covariances", repaired_covariances),
        ("filter.renormalised_quaternions", renormalised_quaternions),
        ("filter.dropped_equivalent_poses", dropped_equivalent_poses),
        ("filter.equivalent_pose_used", equivalent_pose_used),
        ("filter.initialisations", initialisations),
        ("filter.reinitialisations", reinitialisations),
        ("filter.frame_changes", frame_changes),
        (
            "filter.unconfirmed_reinitialisations",
            unconfirmed_reinitialisations,
        ),
        ("filter.noise_scale_changes", noise_scale_changes),
        ("filter.reacquisitions", reacquisitions),
        ("filter.position_only_updates", position_only_updates),
        ("filter.attitude_initialisations", attitude_initialisations),
    ] {
        diag.set(k, v);
    }
    diag.set("filter.noise_scale", format!("{:.3}", filter.noise_scale()));
    diag.set("filter.stabilised", filter.is_stabilised());
    match est {
        Some(e) => {
            diag.set("status", e.status.as_str());
            diag.set(
                "time_since_measurement_s",
                format!("{:.3}", e.time_since_measurement_s),
            );
            let p = &e.covariance;
            diag.set(
                "position_sigma_m",
                format!("{:.4}", (p[(0, 0)] + p[(1, 1)] + p[(2, 2)]).sqrt()),
            );
            diag.set(
                "attitude_sigma_rad",
                format!("{:.5}", (p[(6, 6)] + p[(7, 7)] + p[(8, 8)]).sqrt()),
            );
        }
        None => {
            diag.set("status", "initialising (no measurement yet)");
            diag.set("time_since_measurement_s", "inf");
        }
    }
}

fn header(params: &Params, stamp_s: f64) -> Header {
    Header::new(Time::from_secs_f64(stamp_s), params.reference_frame.clone())
}

fn pose_of(e: &Estimate) -> gm::Pose {
    let p = e.state.position_m;
    let q = e.state.attitude;
    gm::Pose {
        position: gm::Point {
            x: p.x,
            y: p.y,
            z: p.z,
        },
        orientation: gm::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

fn pose_message(params: &Params, e: &Estimate) -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: header(params, e.stamp_s),
        pose: PoseWithCovariance {
            pose: pose_of(e),
            covariance: e.pose_covariance(),
        },
    }
}

fn v3(v: &Vector3<f64>) -> gm::Vector3 {
    gm::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn odometry_message(params: &Params, e: &Estimate) -> Odometry {
    let (lin, ang, cov) = e.body_twist();
    Odometry {
        header: header(params, e.stamp_s),
        child_frame_id: params.target_frame.clone(),
        pose: PoseWithCovariance {
            pose: pose_of(e),
            covariance: e.pose_covariance(),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: v3(&lin),
                angular: v3(&ang),
            },
            covariance: cov,
        },
    }
}

fn tf_message(params: &Params, e: &Estimate) -> TFMessage {
    let p = pose_of(e);
    TFMessage {
        transforms: vec![TransformStamped {
            header: header(params, e.stamp_s),
            child_frame_id: params.target_frame.clone(),
            transform: Transform {
                translation: gm::Vector3 {
                    x: p.position.x,
                    y: p.position.y,
                    z: p.position.z,
                },
                rotation: p.orientation,
            },
        }],
    }
}

fn docking_message(params: &Params, est: Option<&Estimate>, now_s: f64) -> DockingState {
    let Some(e) = est else {
        let nan = f64::NAN;
        let nan3 = gm::Vector3 {
            x: nan,
            y: nan,
            z: nan,
        };
        return DockingState {
            header: header(params, now_s),
            valid: false,
            status: "initialising".into(),
            time_since_measurement_s: f64::INFINITY,
            range_m: nan,
            range_sigma_m: nan,
            range_rate_mps: nan,
            range_rate_sigma_mps: nan,
            azimuth_rad: nan,
            azimuth_sigma_rad: nan,
            elevation_rad: nan,
            elevation_sigma_rad: nan,
            azimuth_rate_radps: nan,
            azimuth_rate_sigma_radps: nan,
            elevation_rate_radps: nan,
            elevation_rate_sigma_radps: nan,
            roll_rad: nan,
            roll_sigma_rad: nan,
            pitch_rad: nan,
            pitch_sigma_rad: nan,
            yaw_rad: nan,
            yaw_sigma_rad: nan,
            attitude_rate_radps: nan3,
            attitude_rate_sigma_radps: nan3,
        };
    };
    let d = e.docking();
    let [wx, wy, wz] = d.attitude_rate_radps;
    DockingState {
        header: header(params, e.stamp_s),
        valid: e.is_valid(),
        status: e.status.as_str().into(),
        time_since_measurement_s: e.time_since_measurement_s,
        range_m: d.range_m.value,
        range_sigma_m: d.range_m.sigma,
        range_rate_mps: d.range_rate_mps.value,
        range_rate_sigma_mps: d.range_rate_mps.sigma,
        azimuth_rad: d.azimuth_rad.value,
        azimuth_sigma_rad: d.azimuth_rad.sigma,
        elevation_rad: d.elevation_rad.value,
        elevation_sigma_rad: d.elevation_rad.sigma,
        azimuth_rate_radps: d.azimuth_rate_radps.value,
        azimuth_rate_sigma_radps: d.azimuth_rate_radps.sigma,
        elevation_rate_radps: d.elevation_rate_radps.value,
        elevation_rate_sigma_radps: d.elevation_rate_radps.sigma,
        roll_rad: d.roll_rad.value,
        roll_sigma_rad: d.roll_rad.sigma,
        pitch_rad: d.pitch_rad.value,
        pitch_sigma_rad: d.pitch_rad.sigma,
        yaw_rad: d.yaw_rad.value,
        yaw_sigma_rad: d.yaw_rad.sigma,
        attitude_rate_radps: gm::Vector3 {
            x: wx.value,
            y: wy.value,
            z: wz.value,
        },
        attitude_rate_sigma_radps: gm::Vector3 {
            x: wx.sigma,
            y: wy.sigma,
            z: wz.sigma,
        },
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::UnitQuaternion;

    fn pose_msg(stamp_s: f64, q: UnitQuaternion<f64>) -> PoseWithCovarianceStamped {
        let mut covariance = [0.0; 36];
        for i in 0..6 {
            covariance[7 * i] = if i < 3 { 1e-4 } else { 1e-5 };
        }
        PoseWithCovarianceStamped {
            header: Header::new(Time::from_secs_f64(stamp_s), "scanner_optical_frame"),
            pose: PoseWithCovariance {
                pose: gm::Pose {
                    position: gm::Point {
                        x: 0.5,
                        y: -0.2,
                        z: 12.0,
                    },
                    orientation: gm::Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                },
                covariance,
            },
        }
    }

    #[test]
    fn node_config_is_the_library_params_flat() {
        let json = serde_json::to_value(NodeConfig::default()).unwrap();
        assert_eq!(json["publish_rate_hz"], 50.0);
        assert_eq!(json["process_model"], "constant_velocity");
        let bad = NodeConfig(Params {
            publish_rate_hz: 0.0,
            ..Params::default()
        });
        assert_eq!(
            bad.validate().unwrap_err(),
            "publish_rate_hz = 0: must be in [0.001, 1000]"
        );
    }

    #[test]
    fn messages_round_trip_the_measurement() {
        // Without the scan-timing term, which adds the unknown initial rate's share to a new track's
        // attitude covariance: the covariance must come back as sent.
        let params = Params {
            measurement_time_sigma_s: 0.0,
            ..Params::default()
        };
        let mut f = PoseFilter::new(&params).unwrap();
        let q = UnitQuaternion::from_euler_angles(0.1, -0.4, 2.9);
        let m = pose_msg(100.0, q);
        check_frame(&params, &m.header).unwrap();
        f.process(&measurement(&m.header, &m.pose, &[]).unwrap())
            .unwrap();
        let e = f.estimate(100.0).unwrap();
        let out = pose_message(&params, &e);
        assert_eq!(out.header.frame_id, "scanner_optical_frame");
        assert_eq!(out.header.stamp, m.header.stamp);
        assert!((out.pose.pose.position.z - 12.0).abs() < 1e-12);
        let o = out.pose.pose.orientation;
        let back = UnitQuaternion::new_normalize(Quaternion::new(o.w, o.x, o.y, o.z));
        assert!(back.angle_to(&q) < 1e-12);
        assert!(
            (out.pose.covariance[0] - 1e-4).abs() < 1e-15
                && (out.pose.covariance[35] - 1e-5).abs() < 1e-15
        );
        let odom = odometry_message(&params, &e);
        assert_eq!(odom.child_frame_id, "target");
        let tf = tf_message(&params, &e);
        assert_eq!(tf.transforms[0].transform.rotation, o);
        let d = docking_message(&params, Some(&e), 100.0);
        assert!(d.valid);
        assert_eq!(d.status, "initialising");
        assert!((d.range_m - (0.5f64 * 0.5 + 0.04 + 144.0).sqrt()).abs() < 1e-12);
        let none = docking_message(&params, None, 1.0);
        assert!(!none.valid && none.range_m.is_nan());
    }

    fn tf(stamp_s: f64, parent: &str, child: &str, iso: nalgebra::Isometry3<f64>) -> TFMessage {
        TFMessage {
            transforms: vec![TransformStamped {
                header: Header::new(Time::from_secs_f64(stamp_s), parent),
                child_frame_id: child.into(),
                transform: Transform::from(iso),
            }],
        }
    }

    /// The attitude policy: no platform TF → unstabilised; TF → attached (the static chain composed);
    /// a stabilised track never takes a measurement without attitude; outputs need the attitude too.
    #[test]
    fn attitude_policy_from_tf() {
        let params = Params::default();
        let diag = Diagnostics::new("pose_kalman");
        let mut throttle = Throttle(Default::default());
        let mut filter = PoseFilter::new(&params).unwrap();
        let mut platform = PlatformTransforms::new("odom", "scanner_optical_frame", 3.0, 0.3);
        let meas = |t: f64| {
            let m = pose_msg(t, UnitQuaternion::identity());
            measurement(&m.header, &m.pose, &[]).unwrap()
        };
        // No TF at all: used unstabilised, counted.
        let m = with_attitude(&params, &filter, &mut platform, &diag, meas(1.0)).unwrap();
        assert!(m.odom_from_reference.is_none());
        assert_eq!(diag.counter("attitude.unavailable"), 1);
        // TF arrives: odom -> base_link per frame, static base_link -> scanner_optical_frame.
        let yaw = |t: f64| {
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.01 * t),
            )
        };
        let mount = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(0.6, 0.0, 0.45),
            UnitQuaternion::from_euler_angles(
                -std::f64::consts::FRAC_PI_2,
                0.0,
                -std::f64::consts::FRAC_PI_2,
            ),
        );
        add_tf(
            &mut platform,
            &diag,
            &tf(0.0, "base_link", "scanner_optical_frame", mount),
            true,
        );
        for k in 0..=10 {
            let t = 1.0 + 0.1 * k as f64;
            add_tf(
                &mut platform,
                &diag,
                &tf(t, "odom", "base_link", yaw(t)),
                false,
            );
        }
        assert_eq!(diag.counter("tf.platform_received"), 11);
        let m = with_attitude(&params, &filter, &mut platform, &diag, meas(1.5)).unwrap();
        let t = m.odom_from_reference.unwrap();
        assert!((t.translation.vector - (yaw(1.5) * mount).translation.vector).norm() < 1e-9);
        filter.process(&m).unwrap();
        assert!(filter.is_stabilised());
        // Too far past the newest TF: rejected, named.
        let (key, e) =
            with_attitude(&params, &filter, &mut platform, &diag, meas(2.5)).unwrap_err();
        assert_eq!(key, "rejected.no_attitude");
        assert!(e.contains("not available"), "{e}");
        // Outputs at a time with attitude are in the reference frame; without, none.
        let out = output_estimate(&filter, &platform, &diag, &mut throttle, 1.6).unwrap();
        assert!(!out.stabilised);
        assert!((out.state.position_m - Vector3::new(0.5, -0.2, 12.0)).norm() < 0.05);
        assert!(output_estimate(&filter, &platform, &diag, &mut throttle, 9.0).is_none());
        assert_eq!(diag.counter("outputs.no_attitude"), 1);
        // Stabilisation switched off: never attached.
        let off = Params {
            platform_frame: String::new(),
            ..Params::default()
        };
        let m = with_attitude(&off, &filter, &mut platform, &diag, meas(1.5)).unwrap();
        assert!(m.odom_from_reference.is_none());
    }

    /// A stamp with nanosec ≥ 1e9 is not a builtin_interfaces/Time, and a zero one was never set: both
    /// refused with their reason, never turned into seconds.
    #[test]
    fn invalid_stamps_are_refused_with_a_named_reason() {
        let mut m = pose_msg(10.0, UnitQuaternion::identity());
        m.header.stamp = Time {
            sec: 10,
            nanosec: 999_999_999,
        };
        let ok = measurement(&m.header, &m.pose, &[]).unwrap();
        assert!((ok.stamp_s - 10.999_999_999).abs() < 1e-9);
        for (stamp, what) in [
            (
                Time {
                    sec: 10,
                    nanosec: 1_000_000_000,
                },
                "nanosec",
            ),
            (
                Time {
                    sec: 10,
                    nanosec: u32::MAX,
                },
                "nanosec",
            ),
            (Time { sec: 0, nanosec: 0 }, "zero"),
        ] {
            m.header.stamp = stamp;
            let (key, e) = measurement(&m.header, &m.pose, &[]).unwrap_err();
            assert_eq!(key, "rejected.invalid_stamp");
            assert!(e.contains(what), "{e}");
        }
        // Through the node's handling: counted under its key, the filter never sees it.
        let diag = Diagnostics::new("pose_kalman");
        let mut throttle = Throttle(Default::default());
        let mut filter = PoseFilter::new(&Params::default()).unwrap();
        let meas = measurement(&m.header, &m.pose, &[]);
        assert!(!handle(
            &mut filter,
            &diag,
            &mut throttle,
            "pose",
            meas,
            1.0
        ));
        assert_eq!(diag.counter("rejected.invalid_stamp"), 1);
        assert_eq!(filter.counters().received, 0);
        // TF with such a stamp: refused, counted.
        let mut t = tf(1.0, "odom", "base_link", nalgebra::Isometry3::identity());
        t.transforms[0].header.stamp.nanosec = 1_000_000_000;
        let mut platform = PlatformTransforms::new("odom", "scanner_optical_frame", 3.0, 0.3);
        add_tf(&mut platform, &diag, &t, false);
        assert_eq!(diag.counter("tf.invalid"), 1);
        assert!(platform.newest_s().is_none());
    }

    /// The node's side of outlier stamps: a lone future stamp while the track is alive (by the node's
    /// clock) is rejected under `rejected.stamp_jump` and the track goes on; three on a new time line
    /// re-initialise it once, with a WARN under `reinitialised.stamp_jump`; after a genuine gap (the track
    /// lost by the node's clock) the next measurement re-initialises without one.
    #[test]
    fn outlier_stamps_are_counted_and_a_new_time_line_warned() {
        let diag = Diagnostics::new("pose_kalman");
        let mut throttle = Throttle(Default::default());
        let mut filter = PoseFilter::new(&Params::default()).unwrap();
        let mut feed = |filter: &mut PoseFilter, stamp_s: f64, now_s: f64| {
            let m = pose_msg(stamp_s, UnitQuaternion::identity());
            let meas = measurement(&m.header, &m.pose, &[]);
            handle(filter, &diag, &mut throttle, "pose", meas, now_s)
        };
        for k in 0..20 {
            let t = 100.0 + 0.1 * k as f64;
            assert!(feed(&mut filter, t, t + 0.05));
        }
        assert!(!feed(&mut filter, 161.95, 102.0));
        assert_eq!(diag.counter("rejected.stamp_jump"), 1);
        assert!(feed(&mut filter, 102.0, 102.05));
        assert_eq!(filter.counters().reinitialisations, 0);
        for k in 0..3 {
            let t = 162.1 + 0.1 * k as f64;
            feed(&mut filter, t, 102.1 + 0.1 * k as f64);
        }
        assert_eq!(diag.counter("rejected.stamp_jump"), 3);
        assert_eq!(diag.counter("reinitialised.stamp_jump"), 1);
        assert_eq!(filter.counters().reinitialisations, 1);
        assert_eq!(filter.state_time_s(), Some(162.3));
        // A genuine gap: lost at 170 by the node's clock, re-initialised by the next, no stamp-jump WARN.
        assert!(feed(&mut filter, 170.0, 170.05));
        assert_eq!(filter.counters().reinitialisations, 2);
        assert_eq!(diag.counter("reinitialised.stamp_jump"), 1);
        assert_eq!(diag.counter("rejected.stamp_jump"), 3);
    }

    /// A pose whose covariance carries no information (1e30 on every variance) is refused under
    /// `rejected.uninformative_covariance` (a WARN), is not accepted, and so neither publishes nor keeps
    /// the track's time of the newest accepted measurement going.
    #[test]
    fn an_uninformative_covariance_is_refused_under_its_key() {
        let diag = Diagnostics::new("pose_kalman");
        let mut throttle = Throttle(Default::default());
        let mut filter = PoseFilter::new(&Params::default()).unwrap();
        let m = pose_msg(10.0, UnitQuaternion::identity());
        assert!(handle(
            &mut filter,
            &diag,
            &mut throttle,
            "pose",
            measurement(&m.header, &m.pose, &[]),
            10.0
        ));
        let mut m = pose_msg(10.1, UnitQuaternion::identity());
        for i in 0..6 {
            m.pose.covariance[7 * i] = 1e30;
        }
        assert!(!handle(
            &mut filter,
            &diag,
            &mut throttle,
            "pose",
            measurement(&m.header, &m.pose, &[]),
            10.1
        ));
        assert_eq!(diag.counter("rejected.uninformative_covariance"), 1);
        assert_eq!(filter.counters().rejected_uninformative, 1);
        assert_eq!(filter.last_accepted_s(), Some(10.0));
    }

    #[test]
    fn wrong_frame_is_refused_with_its_name() {
        let mut m = pose_msg(1.0, UnitQuaternion::identity());
        m.header.frame_id = "base_link".into();
        let (key, e) = check_frame(&Params::default(), &m.header).unwrap_err();
        assert_eq!(key, "rejected.frame");
        assert!(e.contains("base_link") && e.contains("scanner_optical_frame"));
    }
}
