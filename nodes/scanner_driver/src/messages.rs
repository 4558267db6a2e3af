//! Pure conversion of a simulated [`Frame`] into the ROS messages the node publishes
//! (`docs/architecture.md`, `msgs/fts_msgs/msg/ScanInfo.msg`). All messages of one frame share the
//! header stamp: the mid time of the scan.

use crate::params::FrameParams;
use crate::sim::Frame;
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::geometry_msgs::{
    Pose, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist, TwistWithCovariance,
    Vector3 as MsgVector3,
};
use fts_msgs::image::image_from_pixels;
use fts_msgs::msg::ScanInfo;
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::sensor_msgs::{Image, PointCloud2, PointField};
use fts_msgs::std_msgs::Header;
use fts_msgs::tf2_msgs::TFMessage;
use nalgebra::{Isometry3, Translation3};

/// Everything published for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameMessages {
    /// `scanner/range`, 32FC1 \[m\], NaN invalid.
    pub range: Image,
    /// `scanner/reflectance`, 32FC1, 0..1.
    pub reflectance: Image,
    /// `scanner/range_sigma`, 32FC1 \[m\].
    pub range_sigma: Image,
    /// `scanner/scan_info`.
    pub scan_info: ScanInfo,
    /// `scanner/points` (organised, height × width, NaN points where the range is invalid).
    pub points: Option<PointCloud2>,
    /// `sim/target_truth`: target pose and twist in the optical frame at the stamp.
    pub truth: Odometry,
    /// `sim/labels`, 16UC1.
    pub labels: Image,
    /// Dynamic TF: `odom → base_link` and `scanner_optical_frame → target_truth` at the stamp.
    pub tf: TFMessage,
}

/// Bytes per point of the point cloud: x y z reflectance range_sigma t, float32 each.
pub const POINT_STEP: u32 = 24;

/// The point-cloud fields: x, y, z \[m\], reflectance, range_sigma \[m\], t \[s\] relative to the stamp.
pub fn point_fields() -> Vec<PointField> {
    ["x", "y", "z", "reflectance", "range_sigma", "t"]
        .iter()
        .enumerate()
        .map(|(k, n)| PointField {
            name: (*n).to_string(),
            offset: 4 * k as u32,
            datatype: PointField::FLOAT32,
            count: 1,
        })
        .collect()
}

fn transform(header: Header, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
    TransformStamped {
        header,
        child_frame_id: child.to_string(),
        transform: Transform::from(*iso),
    }
}

/// The frame's point cloud (x y z in the reference frame \[m\], reflectance, range_sigma \[m\],
/// t \[s\] after `header.stamp`; NaN x y z for no return), on its own so that a node can send it after
/// the images the pipeline waits for without converting them a second time.
pub fn point_cloud(frame: &Frame, header: Header) -> PointCloud2 {
    let (w, h) = (frame.raster.width as u32, frame.raster.height as u32);
    let r = &frame.raster;
    // Presized and written point by point in place (no capacity check per value).
    let mut data = vec![0u8; (w * h * POINT_STEP) as usize];
    let mut records = data.chunks_exact_mut(POINT_STEP as usize);
    for i in 0..r.height {
        // The row's attitude as a matrix: 9 multiply-adds per point instead of a quaternion's
        // rotation (the same rotation to 1e-16).
        let q = frame.row_reference_from_scanner[i].to_rotation_matrix();
        for (j, out) in (0..r.width).zip(records.by_ref()) {
            let k = i * r.width + j;
            let range = frame.range_m[k];
            let p = if range.is_nan() {
                nalgebra::Vector3::repeat(f64::NAN)
            } else {
                q * (r.direction(i, j) * range as f64)
            };
            let t = r.pixel_time_offset_s(i, j);
            let values = [
                p.x as f32,
                p.y as f32,
                p.z as f32,
                frame.reflectance[k],
                frame.range_sigma_m[k],
                t as f32,
            ];
            for (o, v) in out.chunks_exact_mut(4).zip(values) {
                o.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    PointCloud2 {
        header,
        height: h,
        width: w,
        fields: point_fields(),
        is_bigendian: false,
        point_step: POINT_STEP,
        row_step: POINT_STEP * w,
        data,
        is_dense: frame.stats.valid_pixels as usize == r.width * r.height,
    }
}

/// Convert a frame; `stamp` is the ROS time of `frame.stamp_s`.
pub fn frame_messages(
    frame: &Frame,
    stamp: Time,
    frames: &FrameParams,
    with_points: bool,
) -> FrameMessages {
    let (w, h) = (frame.raster.width as u32, frame.raster.height as u32);
    let header = Header {
        stamp,
        frame_id: frames.optical.clone(),
    };
    let r = &frame.raster;
    let scan_info = ScanInfo {
        header: header.clone(),
        width: w,
        height: h,
        column_azimuth_rad: r.column_azimuth_rad.clone(),
        row_elevation_rad: r.row_elevation_rad.clone(),
        row_time_offset_s: r.row_time_offset_s.clone(),
        column_time_offset_s: r.column_time_offset_s.clone(),
        row_reference_from_scanner: frame
            .row_reference_from_scanner
            .iter()
            .map(|q| Quaternion::from(*q))
            .collect(),
        scan_duration_s: r.scan_duration_s,
        frame_period_s: r.frame_period_s,
        frame_index: frame.frame_index,
        modulation_mode: frame.mode.name.clone(),
        modulation_frequencies_hz: frame.mode.frequencies_hz.clone(),
        ambiguity_intervals_m: frame.mode.ambiguity_intervals_m(),
        unambiguous_interval_m: frame.mode.unambiguous_interval_m(),
        min_range_m: frame.min_range_m,
        max_range_m: frame.max_range_m,
        snr_min_db: frame.stats.snr_min_db,
        snr_median_db: frame.stats.snr_median_db,
        snr_max_db: frame.stats.snr_max_db,
        snr_threshold_db: frame.snr_threshold_db,
        valid_pixels: frame.stats.valid_pixels,
        gated_pixels: frame.stats.gated_pixels,
    };
    let points = with_points.then(|| point_cloud(frame, header.clone()));
    let t = &frame.truth;
    let truth = Odometry {
        header: header.clone(),
        child_frame_id: frames.target_truth.clone(),
        pose: PoseWithCovariance {
            pose: Pose::from(t.optical_from_target),
            covariance: [0.0; 36],
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: MsgVector3::from(t.linear_velocity_m_s),
                angular: MsgVector3::from(t.angular_velocity_rad_s),
            },
            covariance: [0.0; 36],
        },
    };
    let odom_from_base = Isometry3::from_parts(Translation3::identity(), frame.odom_from_base_link);
    let tf = TFMessage {
        transforms: vec![
            transform(
                Header {
                    stamp,
                    frame_id: frames.odom.clone(),
                },
                &frames.base_link,
                &odom_from_base,
            ),
            transform(header.clone(), &frames.target_truth, &t.optical_from_target),
        ],
    };
    FrameMessages {
        range: image_from_pixels(header.clone(), w, h, &frame.range_m),
        reflectance: image_from_pixels(header.clone(), w, h, &frame.reflectance),
        range_sigma: image_from_pixels(header.clone(), w, h, &frame.range_sigma_m),
        labels: image_from_pixels(header, w, h, &frame.labels),
        scan_info,
        points,
        truth,
        tf,
    }
}

/// Static TF: `base_link → scanner_link` (the mount) and `scanner_link → scanner_optical_frame`.
pub fn static_transforms(
    stamp: Time,
    frames: &FrameParams,
    mount_xyz_m: [f64; 3],
    mount_rpy_rad: [f64; 3],
) -> TFMessage {
    let mount = Isometry3::from_parts(
        Translation3::new(mount_xyz_m[0], mount_xyz_m[1], mount_xyz_m[2]),
        nalgebra::UnitQuaternion::from_euler_angles(
            mount_rpy_rad[0],
            mount_rpy_rad[1],
            mount_rpy_rad[2],
        ),
    );
    let optical = Isometry3::from_parts(Translation3::identity(), crate::sim::link_from_optical());
    TFMessage {
        transforms: vec![
            transform(
                Header {
                    stamp,
                    frame_id: frames.base_link.clone(),
                },
                &frames.scanner_link,
                &mount,
            ),
            transform(
                Header {
                    stamp,
                    frame_id: frames.scanner_link.clone(),
                },
                &frames.optical,
                &optical,
            ),
        ],
    }
}
