//! CDR compatibility with the real ROS 2 stack, proven on golden bytes.
//!
//! `tests/golden/<pkg>__<Msg>.cdr` are the exact bytes of rclpy's
//! `rclpy.serialization.serialize_message` (rmw_fastrtps_cpp, ROS 2 kilted) for the populated
//! instances built in `tests/golden/golden_values.py`; this file builds the same values in Rust.
//! For every type:
//!
//! 1. the encapsulation header is `00 01 00 00` (CDR, little endian, no options);
//! 2. `cdr_encoding` decodes rclpy's bytes into the Rust type, consuming exactly the data bytes,
//!    and the result equals the Rust-built value field by field;
//! 3. Rust's encoding of the value equals rclpy's bytes at every data byte, and has zeros at the
//!    alignment padding offsets listed in `tests/golden/manifest.txt`.
//!
//! The two legal differences (checked by `make_golden.py` against an independent reference
//! encoder, `tests/golden/cdr_layout.py`): rmw_fastrtps leaves alignment padding bytes
//! uninitialised, so rclpy's padding holds heap garbage where Rust writes zeros; and it reports
//! the *estimated* serialized size, so some files end with a few unwritten tail bytes after the
//! last field (a CDR reader stops at the last field; decoding here proves that).
//!
//! With `FTS_WRITE_RUST_CDR=<dir>` each test also writes Rust's encoding (with header) to
//! `<dir>/<pkg>__<Msg>.cdr`; `tests/test_cdr_interop.py` deserializes those with rclpy.

// Literals mirror golden_values.py digit for digit (hence approx_constant, excessive_precision).
#![allow(
    clippy::unwrap_used,
    clippy::excessive_precision,
    clippy::approx_constant
)]

use byteorder::LittleEndian;
use fts_msgs::builtin_interfaces::{Duration, Time};
use fts_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use fts_msgs::geometry_msgs::{
    Point, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Transform,
    TransformStamped, Twist, TwistWithCovariance, TwistWithCovarianceStamped, Vector3,
};
use fts_msgs::msg;
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::sensor_msgs::{CompressedImage, Image, Imu, JointState, PointCloud2, PointField};
use fts_msgs::std_msgs::{Bool, ColorRGBA, Header};
use fts_msgs::tf2_msgs::TFMessage;
use fts_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use fts_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Debug;
use std::path::PathBuf;

// ------------------------------------------------------------------ harness

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/golden")
}

/// One manifest line: total bytes, data bytes, padding offsets.
struct Entry {
    total: usize,
    data: usize,
    padding: BTreeSet<usize>,
}

fn manifest() -> BTreeMap<String, Entry> {
    let path = golden_dir().join("manifest.txt");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = BTreeMap::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f.len(), 4, "manifest line '{line}'");
        let mut padding = BTreeSet::new();
        if f[3] != "-" {
            for run in f[3].split(',') {
                let (start, len) = run.split_once('+').unwrap();
                let (start, len): (usize, usize) = (start.parse().unwrap(), len.parse().unwrap());
                padding.extend(start..start + len);
            }
        }
        out.insert(
            f[0].to_string(),
            Entry {
                total: f[1].parse().unwrap(),
                data: f[2].parse().unwrap(),
                padding,
            },
        );
    }
    out
}

/// Decode the golden file into `T`, compare with `expected`, re-encode and compare bytes.
fn check<T>(name: &str, expected: &T)
where
    T: Serialize + DeserializeOwned + PartialEq + Debug,
{
    let file = format!("{name}.cdr");
    let manifest = manifest();
    let entry = manifest
        .get(&file)
        .unwrap_or_else(|| panic!("{file} is not in tests/golden/manifest.txt"));
    let path = golden_dir().join(&file);
    let golden = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        golden.len(),
        entry.total,
        "{file}: size differs from the manifest"
    );
    assert_eq!(
        &golden[..4],
        &[0x00, 0x01, 0x00, 0x00],
        "{file}: encapsulation header is not CDR_LE"
    );

    // rclpy -> Rust
    let (decoded, consumed) = cdr_encoding::from_bytes::<T, LittleEndian>(&golden[4..])
        .unwrap_or_else(|e| panic!("{file}: cdr_encoding cannot decode rclpy's bytes: {e}"));
    assert_eq!(
        consumed + 4,
        entry.data,
        "{file}: decoding consumed {consumed} bytes, rclpy's data is {} bytes",
        entry.data - 4
    );
    assert_eq!(&decoded, expected, "{file}: decoded value differs");

    // Rust -> bytes
    let mut encoded = vec![0x00, 0x01, 0x00, 0x00];
    encoded.extend(cdr_encoding::to_vec::<T, LittleEndian>(expected).unwrap());
    assert_eq!(
        encoded.len(),
        entry.data,
        "{file}: Rust encodes {} bytes, rclpy's data is {} bytes",
        encoded.len(),
        entry.data
    );
    for (i, (&r, &g)) in encoded.iter().zip(&golden).enumerate() {
        if entry.padding.contains(&i) {
            assert_eq!(
                r, 0,
                "{file}: Rust padding byte at offset {i} is {r:#04x}, not 0"
            );
        } else {
            assert_eq!(
                r, g,
                "{file}: data byte at offset {i}: Rust {r:#04x}, rclpy {g:#04x}"
            );
        }
    }
    // Round trip of Rust's own bytes.
    let (again, _) = cdr_encoding::from_bytes::<T, LittleEndian>(&encoded[4..]).unwrap();
    assert_eq!(&again, expected, "{file}: Rust round trip differs");

    if let Some(dir) = std::env::var_os("FTS_WRITE_RUST_CDR") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(&file), &encoded).unwrap();
    }
}

// ------------------------------------------------------------------ value helpers
// These mirror tests/golden/golden_values.py one for one.

fn time(sec: i32, nanosec: u32) -> Time {
    Time { sec, nanosec }
}
fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header {
        stamp: time(sec, nanosec),
        frame_id: frame_id.to_string(),
    }
}
fn vec3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}
fn point(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}
fn quat(x: f64, y: f64, z: f64, w: f64) -> Quaternion {
    Quaternion { x, y, z, w }
}
fn pose(p: (f64, f64, f64), q: (f64, f64, f64, f64)) -> Pose {
    Pose {
        position: point(p.0, p.1, p.2),
        orientation: quat(q.0, q.1, q.2, q.3),
    }
}
/// `cov()` of golden_values.py: distinct off-diagonal entries, positive diagonal.
fn cov(n: usize, scale: f64, offset: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            out.push(if i != j {
                scale * ((i * n + j) as f64) - offset
            } else {
                1.0 + i as f64 * 0.5
            });
        }
    }
    out
}
fn cov9(scale: f64, offset: f64) -> [f64; 9] {
    cov(3, scale, offset).try_into().unwrap()
}
fn cov36(scale: f64, offset: f64) -> [f64; 36] {
    cov(6, scale, offset).try_into().unwrap()
}
/// Python float (f64) stored into a float32 field: the same f64 -> f32 rounding.
fn f32_of(x: f64) -> f32 {
    x as f32
}
fn color(r: f64, g: f64, b: f64, a: f64) -> ColorRGBA {
    ColorRGBA {
        r: f32_of(r),
        g: f32_of(g),
        b: f32_of(b),
        a: f32_of(a),
    }
}
fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

// ------------------------------------------------------------------ standard types

fn builtin_interfaces_time() -> Time {
    time(-1234567, 999999999)
}

fn std_msgs_header() -> Header {
    header(1700000000, 123456789, "scanner_optical_frame→ß")
}

fn std_msgs_bool() -> Bool {
    Bool { data: true }
}

fn sensor_msgs_image() -> Image {
    let values = [1.5, f64::NAN, -0.0, 1e-40, f64::INFINITY, 123.456];
    Image {
        header: header(1700000001, 5, "scanner_optical_frame"),
        height: 3,
        width: 2,
        encoding: "32FC1".into(),
        is_bigendian: 0,
        step: 8,
        data: values
            .iter()
            .flat_map(|&v| f32_of(v).to_le_bytes())
            .collect(),
    }
}

fn sensor_msgs_point_cloud2() -> PointCloud2 {
    let field = |name: &str, offset, datatype| PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    };
    let pts: [(f64, f64, f64, u8); 3] = [
        (1.0, -2.0, 3.5, 7),
        (-0.25, 0.5, 10.0, 255),
        (0.0, 0.0, -1.0, 0),
    ];
    let mut data = Vec::new();
    for (x, y, z, r) in pts {
        data.extend(f32_of(x).to_le_bytes());
        data.extend(f32_of(y).to_le_bytes());
        data.extend(f32_of(z).to_le_bytes());
        data.push(r);
    }
    PointCloud2 {
        header: header(1700000002, 6, "scanner_optical_frame"),
        height: 1,
        width: 3,
        fields: vec![
            field("x", 0, PointField::FLOAT32),
            field("y", 4, PointField::FLOAT32),
            field("z", 8, PointField::FLOAT32),
            field("réflectance", 12, PointField::UINT8),
        ],
        is_bigendian: false,
        point_step: 13,
        row_step: 39,
        data,
        is_dense: false,
    }
}

fn sensor_msgs_joint_state() -> JointState {
    JointState {
        header: header(1700000003, 7, ""),
        name: strings(&["shoulder_yaw", "elbow", "wrist_roll_ω"]),
        position: vec![0.1, -1.5707963267948966, 3.141592653589793],
        velocity: vec![],
        effort: vec![-2.5, 0.0, 1e300],
    }
}

fn sensor_msgs_imu() -> Imu {
    Imu {
        header: header(1700000004, 8, "imu_link"),
        orientation: quat(0.0, 0.0, 0.7071067811865476, 0.7071067811865476),
        orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        angular_velocity: vec3(0.01, -0.02, 0.03),
        angular_velocity_covariance: cov9(1e-4, 0.0),
        linear_acceleration: vec3(-9.80665, 0.0, 1e-9),
        linear_acceleration_covariance: cov9(-2e-3, 0.5),
    }
}

fn geometry_msgs_pose_stamped() -> PoseStamped {
    PoseStamped {
        header: header(1700000005, 9, "odom"),
        pose: pose(
            (1.0, -2.0, 3.25),
            (
                0.1825741858350554,
                0.3651483716701107,
                0.5477225575051661,
                0.7302967433402214,
            ),
        ),
    }
}

fn geometry_msgs_pose_with_covariance_stamped() -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: header(1700000006, 10, "scanner_optical_frame"),
        pose: PoseWithCovariance {
            pose: pose((-0.5, 0.25, 12.0), (0.0, -1.0, 0.0, 0.0)),
            covariance: cov36(1e-3, 0.01),
        },
    }
}

fn geometry_msgs_twist_with_covariance_stamped() -> TwistWithCovarianceStamped {
    TwistWithCovarianceStamped {
        header: header(1700000007, 11, "base_link"),
        twist: TwistWithCovariance {
            twist: Twist {
                linear: vec3(0.1, -0.2, 0.3),
                angular: vec3(-0.004, 0.005, -0.006),
            },
            covariance: cov36(-2e-2, 1.0),
        },
    }
}

fn geometry_msgs_transform_stamped() -> TransformStamped {
    TransformStamped {
        header: header(1700000008, 12, "base_link"),
        child_frame_id: "scanner_link".into(),
        transform: Transform {
            translation: vec3(0.6, 0.0, 0.45),
            rotation: quat(0.0, 0.0, 0.0, 1.0),
        },
    }
}

fn nav_msgs_odometry() -> Odometry {
    Odometry {
        header: header(1700000009, 13, "scanner_optical_frame"),
        child_frame_id: "target_truth".into(),
        pose: PoseWithCovariance {
            pose: pose((0.3, -0.4, 25.0), (0.5, -0.5, 0.5, -0.5)),
            covariance: cov36(3e-4, 0.0),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: vec3(0.0, 0.0, -0.05),
                angular: vec3(0.0, 0.0174533, 0.0),
            },
            covariance: cov36(-1e-5, 0.25),
        },
    }
}

fn tf2_msgs_tf_message() -> TFMessage {
    TFMessage {
        transforms: vec![
            TransformStamped {
                header: header(1700000010, 14, "odom"),
                child_frame_id: "base_link".into(),
                transform: Transform {
                    translation: vec3(-1.0, 2.0, -3.0),
                    rotation: quat(0.0, 0.0, 0.3826834323650898, 0.9238795325112867),
                },
            },
            TransformStamped {
                header: header(1700000010, 15, "scanner_optical_frame"),
                child_frame_id: "target_é".into(),
                transform: Transform {
                    translation: vec3(0.0, 0.0, 30.0),
                    rotation: quat(0.5, 0.5, 0.5, 0.5),
                },
            },
        ],
    }
}

fn visualization_msgs_marker_array() -> MarkerArray {
    let m1 = Marker {
        header: header(1700000011, 16, "base_link"),
        ns: "clearance".into(),
        id: -7,
        r#type: Marker::LINE_LIST,
        action: Marker::ADD,
        pose: pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        scale: vec3(0.01, 0.0, 0.0),
        color: color(1.0, 0.5, 0.0, 0.75),
        lifetime: Duration {
            sec: 0,
            nanosec: 500000000,
        },
        frame_locked: true,
        points: vec![point(0.0, 0.0, 0.0), point(1.0, -1.0, 0.5)],
        colors: vec![color(0.1, 0.2, 0.3, 1.0), color(-0.0, 1.0, 0.0, 0.5)],
        texture_resource: String::new(),
        texture: CompressedImage {
            header: header(0, 0, ""),
            format: String::new(),
            data: vec![],
        },
        uv_coordinates: vec![],
        text: String::new(),
        mesh_resource: String::new(),
        mesh_file: MeshFile {
            filename: String::new(),
            data: vec![],
        },
        mesh_use_embedded_materials: false,
    };
    let m2 = Marker {
        header: header(1700000011, 17, "scanner_optical_frame"),
        ns: "Ünknown space".into(),
        id: 2147483647,
        r#type: Marker::TEXT_VIEW_FACING,
        action: 0, // Marker.MODIFY, which ROS defines as 0 like ADD
        pose: pose((1.5, 2.5, -3.5), (0.0, 0.0, 1.0, 0.0)),
        scale: vec3(0.2, 0.2, 0.2),
        color: color(0.0, 0.0, 1.0, 1.0),
        lifetime: Duration {
            sec: -1,
            nanosec: 1,
        },
        frame_locked: false,
        points: vec![],
        colors: vec![],
        texture_resource: "package://fts/tex.png".into(),
        texture: CompressedImage {
            header: header(1, 2, "tex"),
            format: "png".into(),
            data: vec![0x89, 0x50, 0x4E],
        },
        uv_coordinates: vec![UVCoordinate {
            u: f32_of(0.25),
            v: f32_of(-0.75),
        }],
        text: "STOP ✋ 1.25 m".into(),
        mesh_resource: "file:///m.stl".into(),
        mesh_file: MeshFile {
            filename: "m.stl".into(),
            data: vec![1, 2, 3, 4, 5],
        },
        mesh_use_embedded_materials: true,
    };
    MarkerArray {
        markers: vec![m1, m2],
    }
}

fn diagnostic_msgs_diagnostic_array() -> DiagnosticArray {
    let kv = |k: &str, v: &str| KeyValue {
        key: k.into(),
        value: v.into(),
    };
    DiagnosticArray {
        header: header(1700000012, 18, ""),
        status: vec![
            DiagnosticStatus {
                level: DiagnosticStatus::WARN,
                name: "scanner_driver: frames".into(),
                message: "rate 9.8 Hz < 10 Hz".into(),
                hardware_id: "amcw-λ1".into(),
                values: vec![kv("dropped_frames", "3"), kv("rate_hz", "9.8")],
            },
            DiagnosticStatus {
                level: DiagnosticStatus::OK,
                name: "x".into(),
                message: String::new(),
                hardware_id: String::new(),
                values: vec![],
            },
        ],
    }
}

fn trajectory_msgs_joint_trajectory() -> JointTrajectory {
    JointTrajectory {
        header: header(1700000013, 19, "base_link"),
        joint_names: strings(&["j1", "j2_é"]),
        points: vec![
            JointTrajectoryPoint {
                positions: vec![0.0, -0.5],
                velocities: vec![0.1, 0.2],
                accelerations: vec![],
                effort: vec![],
                time_from_start: Duration { sec: 0, nanosec: 0 },
            },
            JointTrajectoryPoint {
                positions: vec![1.0, -1.5],
                velocities: vec![],
                accelerations: vec![-0.01, 0.02],
                effort: vec![5.5],
                time_from_start: Duration {
                    sec: 2,
                    nanosec: 250000000,
                },
            },
        ],
    }
}

// ------------------------------------------------------------------ fts_msgs

fn fts_msgs_scan_info() -> msg::ScanInfo {
    msg::ScanInfo {
        header: header(1700000100, 500000000, "scanner_optical_frame"),
        width: 3,
        height: 2,
        column_azimuth_rad: vec![-0.1, 0.0, 0.1],
        row_elevation_rad: vec![0.05, -0.05],
        row_time_offset_s: vec![-0.025, 0.025],
        column_time_offset_s: vec![-0.0001, 0.0, 0.0001],
        row_reference_from_scanner: vec![
            quat(0.0, 0.0, 0.0, 1.0),
            quat(0.001, -0.002, 0.0005, 0.9999973),
        ],
        scan_duration_s: 0.05,
        frame_period_s: 0.1,
        frame_index: u64::MAX,
        modulation_mode: "dual_frequency".into(),
        modulation_frequencies_hz: vec![10e6, 9e6],
        ambiguity_intervals_m: vec![14.9896229, 16.6551366],
        unambiguous_interval_m: 149.896229,
        min_range_m: 0.5,
        max_range_m: 100.0,
        snr_min_db: f32_of(-3.5),
        snr_median_db: f32_of(20.25),
        snr_max_db: f32_of(41.0),
        snr_threshold_db: 6.0,
        valid_pixels: 5,
        gated_pixels: 1,
    }
}

fn fts_msgs_feature_map() -> msg::FeatureMap {
    let plane = msg::Surface {
        id: 1,
        r#type: msg::Surface::TYPE_PLANE,
        parameters: vec![0.0, 0.0, -1.0, -12.5],
        parameter_covariance: cov(4, 1e-6, 0.0),
        normal: vec3(0.0, 0.0, -1.0),
        centroid: point(0.1, -0.2, 12.5),
        area_m2: 2.25,
        boundary: vec![
            point(-0.5, -0.5, 12.5),
            point(0.5, -0.5, 12.5),
            point(0.5, 0.5, 12.5),
        ],
        pixel_count: 1234,
        mean_reflectance: f32_of(0.625),
        fit_rms_m: 0.0031,
        adjacent_surface_ids: vec![2],
    };
    let cyl = msg::Surface {
        id: 2,
        r#type: msg::Surface::TYPE_CYLINDER,
        parameters: vec![0.0, 1.0, 0.0, 1.0, 0.0, 13.0, 0.75],
        parameter_covariance: vec![],
        normal: vec3(-1.0, 0.0, 0.0),
        centroid: point(0.25, 0.0, 12.25),
        area_m2: 1.5,
        boundary: vec![],
        pixel_count: 7,
        mean_reflectance: f32_of(0.1),
        fit_rms_m: 0.005,
        adjacent_surface_ids: vec![1, 3],
    };
    let edge = msg::Edge {
        id: 10,
        r#type: msg::Edge::TYPE_CONCAVE_ROOF,
        surface_a: 1,
        surface_b: 2,
        occluding_surface: 0,
        start: point(0.5, -0.5, 12.5),
        end: point(0.5, 0.5, 12.5),
        direction: vec3(0.0, 1.0, 0.0),
        dihedral_angle_rad: 1.5707963267948966,
        pixel_count: 33,
    };
    let vertex = msg::Vertex {
        id: 20,
        position: point(0.5, 0.5, 12.5),
        position_covariance: [1e-4, 0.0, 0.0, 0.0, 2e-4, 0.0, 0.0, 0.0, 3e-4],
        surface_ids: vec![1, 2, 3],
        edge_ids: vec![],
    };
    msg::FeatureMap {
        header: header(1700000101, 1, "scanner_optical_frame"),
        image_width: 256,
        image_height: 128,
        surfaces: vec![plane, cyl],
        edges: vec![edge],
        vertices: vec![vertex],
        noise_regions: 4,
        noise_pixels: 17,
        valid_pixels: 30000,
    }
}

fn fts_msgs_model_match() -> msg::ModelMatch {
    let cand = |id: &str, score, matched_surfaces, inlier_fraction| msg::CandidateScore {
        model_id: id.into(),
        score,
        matched_surfaces,
        inlier_fraction,
    };
    msg::ModelMatch {
        header: header(1700000102, 2, "scanner_optical_frame"),
        matched: true,
        reason: String::new(),
        mode: "acquisition".into(),
        model_id: "satellite_α".into(),
        score: 0.875,
        runner_up_model_id: "box".into(),
        runner_up_score: 0.25,
        candidates: vec![
            cand("satellite_α", 0.875, 5, 0.95),
            cand("box", 0.25, 1, 0.125),
        ],
        pose: PoseWithCovariance {
            pose: pose((0.1, 0.2, 15.0), (0.0, 0.0, 0.0, 1.0)),
            covariance: cov36(1e-5, 0.0),
        },
        equivalent_poses: vec![
            pose((0.1, 0.2, 15.0), (0.0, 0.0, 0.0, 1.0)),
            pose((0.1, 0.2, 15.0), (0.0, 0.0, 1.0, 0.0)),
        ],
        correspondences: vec![msg::Correspondence {
            scene_surface_id: 1,
            model_surface_id: "top_face".into(),
            residual_m: 0.002,
        }],
        feature_points: vec![msg::FeaturePoint {
            name: "docking_port".into(),
            position: point(0.0, -0.3, 14.5),
        }],
        inlier_fraction: 0.95,
        rms_residual_m: 0.0042,
        processing_time_s: 0.0123,
    }
}

fn fts_msgs_docking_state() -> msg::DockingState {
    msg::DockingState {
        header: header(1700000103, 3, "scanner_optical_frame"),
        valid: true,
        status: "tracking".into(),
        time_since_measurement_s: 0.05,
        range_m: 15.0,
        range_sigma_m: 0.01,
        range_rate_mps: -0.1,
        range_rate_sigma_mps: 0.002,
        azimuth_rad: 0.0066666,
        azimuth_sigma_rad: 1e-4,
        elevation_rad: -0.02,
        elevation_sigma_rad: 1.5e-4,
        azimuth_rate_radps: -1e-5,
        azimuth_rate_sigma_radps: 2e-6,
        elevation_rate_radps: 3e-5,
        elevation_rate_sigma_radps: 4e-6,
        roll_rad: 0.1,
        roll_sigma_rad: 0.01,
        pitch_rad: -0.2,
        pitch_sigma_rad: 0.02,
        yaw_rad: 3.0,
        yaw_sigma_rad: 0.03,
        attitude_rate_radps: vec3(0.0, 0.0174533, -0.001),
        attitude_rate_sigma_radps: vec3(1e-4, 2e-4, 3e-4),
    }
}

fn fts_msgs_obstacle_report() -> msg::ObstacleReport {
    let link1 = msg::LinkClearance {
        link_name: "upper_arm".into(),
        status: msg::LinkClearance::STATUS_WARNING,
        distance_m: 0.35,
        point_on_link: point(0.5, 0.0, 0.8),
        point_on_obstacle: point(0.85, 0.0, 0.8),
        obstacle: "occupancy".into(),
        self_collision: false,
    };
    let link2 = msg::LinkClearance {
        link_name: "wrist".into(),
        status: msg::LinkClearance::STATUS_CLEAR,
        distance_m: f64::INFINITY,
        point_on_link: point(0.0, 0.0, 0.0),
        point_on_obstacle: point(0.0, 0.0, 0.0),
        obstacle: String::new(),
        self_collision: false,
    };
    let selfc = msg::LinkClearance {
        link_name: "forearm".into(),
        status: msg::LinkClearance::STATUS_STOP,
        distance_m: 0.02,
        point_on_link: point(0.3, 0.1, 0.6),
        point_on_obstacle: point(0.3, 0.12, 0.6),
        obstacle: "base_link".into(),
        self_collision: true,
    };
    msg::ObstacleReport {
        header: header(1700000104, 4, "base_link"),
        links: vec![link1, link2],
        self_collisions: vec![selfc],
        stop: true,
        min_clearance_m: 0.02,
        closest_link: "forearm".into(),
        warning_margin_m: 0.5,
        stop_margin_m: 0.1,
        occupied_voxels: 4321,
        unknown_as_occupied: true,
    }
}

fn fts_msgs_trajectory_verdict() -> msg::TrajectoryVerdict {
    msg::TrajectoryVerdict {
        header: header(1700000105, 5, "base_link"),
        collision_free: false,
        first_collision_time_s: 1.25,
        first_colliding_link: "wrist".into(),
        obstacle: "unknown".into(),
        min_clearance_m: -0.01,
        samples_checked: 26,
        reason: "wrist enters unknown space at t=1.25 s".into(),
    }
}

// ------------------------------------------------------------------ tests

/// Every golden file the tests below check (kept in step with golden_values.py).
const CHECKED: &[&str] = &[
    "builtin_interfaces__Time",
    "std_msgs__Header",
    "std_msgs__Bool",
    "sensor_msgs__Image",
    "sensor_msgs__PointCloud2",
    "sensor_msgs__JointState",
    "sensor_msgs__Imu",
    "geometry_msgs__PoseStamped",
    "geometry_msgs__PoseWithCovarianceStamped",
    "geometry_msgs__TwistWithCovarianceStamped",
    "geometry_msgs__TransformStamped",
    "nav_msgs__Odometry",
    "tf2_msgs__TFMessage",
    "visualization_msgs__MarkerArray",
    "diagnostic_msgs__DiagnosticArray",
    "trajectory_msgs__JointTrajectory",
    "fts_msgs__ScanInfo",
    "fts_msgs__FeatureMap",
    "fts_msgs__ModelMatch",
    "fts_msgs__DockingState",
    "fts_msgs__ObstacleReport",
    "fts_msgs__TrajectoryVerdict",
];

#[test]
fn every_golden_file_is_checked() {
    let in_manifest: BTreeSet<String> = manifest().into_keys().collect();
    let checked: BTreeSet<String> = CHECKED.iter().map(|n| format!("{n}.cdr")).collect();
    assert_eq!(
        in_manifest, checked,
        "manifest.txt and the Rust checks differ"
    );
    let mut on_disk = BTreeSet::new();
    for e in std::fs::read_dir(golden_dir()).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".cdr") {
            on_disk.insert(name);
        }
    }
    assert_eq!(
        on_disk, checked,
        "golden .cdr files on disk and the Rust checks differ"
    );
}

#[test]
fn golden_files_have_padding_where_alignment_requires() {
    // Independent sanity check of the manifest: JointState's header.frame_id is "" (4-byte
    // length + 1 NUL at offsets 12..17), so name's sequence length needs 3 padding bytes.
    let m = manifest();
    let js = &m["sensor_msgs__JointState.cdr"];
    assert!((17..20).all(|i| js.padding.contains(&i)));
    assert!(!js.padding.contains(&16) && !js.padding.contains(&20));
}

macro_rules! golden_test {
    ($($test:ident: $name:literal => $value:expr;)+) => {
        $(#[test]
        fn $test() {
            check($name, &$value);
        })+
    };
}

golden_test! {
    golden_time: "builtin_interfaces__Time" => builtin_interfaces_time();
    golden_header: "std_msgs__Header" => std_msgs_header();
    golden_bool: "std_msgs__Bool" => std_msgs_bool();
    golden_image: "sensor_msgs__Image" => sensor_msgs_image();
    golden_point_cloud2: "sensor_msgs__PointCloud2" => sensor_msgs_point_cloud2();
    golden_joint_state: "sensor_msgs__JointState" => sensor_msgs_joint_state();
    golden_imu: "sensor_msgs__Imu" => sensor_msgs_imu();
    golden_pose_stamped: "geometry_msgs__PoseStamped" => geometry_msgs_pose_stamped();
    golden_pose_with_covariance_stamped: "geometry_msgs__PoseWithCovarianceStamped" => geometry_msgs_pose_with_covariance_stamped();
    golden_twist_with_covariance_stamped: "geometry_msgs__TwistWithCovarianceStamped" => geometry_msgs_twist_with_covariance_stamped();
    golden_transform_stamped: "geometry_msgs__TransformStamped" => geometry_msgs_transform_stamped();
    golden_odometry: "nav_msgs__Odometry" => nav_msgs_odometry();
    golden_tf_message: "tf2_msgs__TFMessage" => tf2_msgs_tf_message();
    golden_marker_array: "visualization_msgs__MarkerArray" => visualization_msgs_marker_array();
    golden_diagnostic_array: "diagnostic_msgs__DiagnosticArray" => diagnostic_msgs_diagnostic_array();
    golden_joint_trajectory: "trajectory_msgs__JointTrajectory" => trajectory_msgs_joint_trajectory();
    golden_scan_info: "fts_msgs__ScanInfo" => fts_msgs_scan_info();
    golden_feature_map: "fts_msgs__FeatureMap" => fts_msgs_feature_map();
    golden_model_match: "fts_msgs__ModelMatch" => fts_msgs_model_match();
    golden_docking_state: "fts_msgs__DockingState" => fts_msgs_docking_state();
    golden_obstacle_report: "fts_msgs__ObstacleReport" => fts_msgs_obstacle_report();
    golden_trajectory_verdict: "fts_msgs__TrajectoryVerdict" => fts_msgs_trajectory_verdict();
}

#[test]
fn image_nan_pixel_survives_bit_exact() {
    // PartialEq on Vec<u8> compares bytes, so NaN and -0.0 pixels are checked exactly; make the
    // intent explicit on the decoded golden image.
    let golden = std::fs::read(golden_dir().join("sensor_msgs__Image.cdr")).unwrap();
    let (img, _) = cdr_encoding::from_bytes::<Image, LittleEndian>(&golden[4..]).unwrap();
    let px: Vec<f32> = img
        .data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(px.len(), 6);
    assert!(px[1].is_nan());
    assert!(px[2] == 0.0 && px[2].is_sign_negative());
    assert!(px[3] > 0.0 && !px[3].is_normal());
    assert!(px[4].is_infinite());
}
