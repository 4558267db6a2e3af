"""The populated message instances behind the golden CDR files.

One builder per message type; `make_golden.py` serializes them with
`rclpy.serialization.serialize_message` into `tests/golden/<pkg>__<Msg>.cdr`,
`msgs/tests/golden_cdr.rs` constructs the very same values in Rust, and
`tests/test_cdr_interop.py` compares Rust's encodings, deserialized by rclpy,
against these builders.  Change a value here and you must change it there.

The values are chosen to catch layout mistakes: non-ASCII UTF-8 strings,
strings whose length leaves every possible padding before the next field,
empty and non-empty sequences, negative numbers, float extremes (infinity,
negative zero, subnormal), odd-length byte arrays followed by aligned fields,
fixed-size arrays (no length prefix) and nested sequences of structs.
"""

from __future__ import annotations

import math
import struct

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    Transform,
    TransformStamped,
    Twist,
    TwistWithCovariance,
    TwistWithCovarianceStamped,
    Vector3,
)
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CompressedImage, Image, Imu, JointState, PointCloud2, PointField
from std_msgs.msg import Bool, ColorRGBA, Header
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray, MeshFile, UVCoordinate

# ---------------------------------------------------------------- helpers


def time(sec: int, nanosec: int) -> Time:
    return Time(sec=sec, nanosec=nanosec)


def header(sec: int, nanosec: int, frame_id: str) -> Header:
    return Header(stamp=time(sec, nanosec), frame_id=frame_id)


def vec3(x: float, y: float, z: float) -> Vector3:
    return Vector3(x=x, y=y, z=z)


def point(x: float, y: float, z: float) -> Point:
    return Point(x=x, y=y, z=z)


def quat(x: float, y: float, z: float, w: float) -> Quaternion:
    return Quaternion(x=x, y=y, z=z, w=w)


def pose(p: tuple, q: tuple) -> Pose:
    return Pose(position=point(*p), orientation=quat(*q))


def cov(n: int, scale: float, offset: float = 0.0) -> list[float]:
    """Row-major n x n matrix with distinct entries: i*n+j scaled, diagonal positive."""
    return [scale * (i * n + j) - offset if i != j else 1.0 + i * 0.5 for i in range(n) for j in range(n)]


# ---------------------------------------------------------------- standard types


def builtin_interfaces__Time() -> Time:
    return time(-1234567, 999999999)


def std_msgs__Header() -> Header:
    # 22 UTF-8 bytes + NUL = 23: the next field would start at offset 4+23.
    return header(1700000000, 123456789, "scanner_optical_frame→ß")


def std_msgs__Bool() -> Bool:
    return Bool(data=True)


def sensor_msgs__Image() -> Image:
    # 32FC1 range image 3 x 2 with NaN (invalid) pixels; then bytes in order.
    values = [1.5, float("nan"), -0.0, 1e-40, float("inf"), 123.456]
    data = b"".join(struct.pack("<f", v) for v in values)
    return Image(
        header=header(1700000001, 5, "scanner_optical_frame"),
        height=3,
        width=2,
        encoding="32FC1",
        is_bigendian=0,
        step=8,
        data=data,
    )


def sensor_msgs__PointCloud2() -> PointCloud2:
    fields = [
        PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
        PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
        PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
        PointField(name="réflectance", offset=12, datatype=PointField.UINT8, count=1),
    ]
    pts = [(1.0, -2.0, 3.5, 7), (-0.25, 0.5, 10.0, 255), (0.0, 0.0, -1.0, 0)]
    data = b"".join(struct.pack("<fffB", *p) for p in pts)  # point_step 13: odd length
    return PointCloud2(
        header=header(1700000002, 6, "scanner_optical_frame"),
        height=1,
        width=3,
        fields=fields,
        is_bigendian=False,
        point_step=13,
        row_step=39,
        data=data,
        is_dense=False,
    )


def sensor_msgs__JointState() -> JointState:
    return JointState(
        header=header(1700000003, 7, ""),
        name=["shoulder_yaw", "elbow", "wrist_roll_ω"],
        position=[0.1, -1.5707963267948966, 3.141592653589793],
        velocity=[],
        effort=[-2.5, 0.0, 1e300],
    )


def sensor_msgs__Imu() -> Imu:
    return Imu(
        header=header(1700000004, 8, "imu_link"),
        orientation=quat(0.0, 0.0, 0.7071067811865476, 0.7071067811865476),
        orientation_covariance=[-1.0, 0, 0, 0, 0, 0, 0, 0, 0],
        angular_velocity=vec3(0.01, -0.02, 0.03),
        angular_velocity_covariance=cov(3, 1e-4),
        linear_acceleration=vec3(-9.80665, 0.0, 1e-9),
        linear_acceleration_covariance=cov(3, -2e-3, 0.5),
    )


def geometry_msgs__PoseStamped() -> PoseStamped:
    return PoseStamped(
        header=header(1700000005, 9, "odom"),
        pose=pose((1.0, -2.0, 3.25), (0.1825741858350554, 0.3651483716701107, 0.5477225575051661, 0.7302967433402214)),
    )


def geometry_msgs__PoseWithCovarianceStamped() -> PoseWithCovarianceStamped:
    return PoseWithCovarianceStamped(
        header=header(1700000006, 10, "scanner_optical_frame"),
        pose=PoseWithCovariance(
            pose=pose((-0.5, 0.25, 12.0), (0.0, -1.0, 0.0, 0.0)),
            covariance=cov(6, 1e-3, 0.01),
        ),
    )


def geometry_msgs__TwistWithCovarianceStamped() -> TwistWithCovarianceStamped:
    return TwistWithCovarianceStamped(
        header=header(1700000007, 11, "base_link"),
        twist=TwistWithCovariance(
            twist=Twist(linear=vec3(0.1, -0.2, 0.3), angular=vec3(-0.004, 0.005, -0.006)),
            covariance=cov(6, -2e-2, 1.0),
        ),
    )


def geometry_msgs__TransformStamped() -> TransformStamped:
    return TransformStamped(
        header=header(1700000008, 12, "base_link"),
        child_frame_id="scanner_link",
        transform=Transform(translation=vec3(0.6, 0.0, 0.45), rotation=quat(0.0, 0.0, 0.0, 1.0)),
    )


def nav_msgs__Odometry() -> Odometry:
    return Odometry(
        header=header(1700000009, 13, "scanner_optical_frame"),
        child_frame_id="target_truth",
        pose=PoseWithCovariance(
            pose=pose((0.3, -0.4, 25.0), (0.5, -0.5, 0.5, -0.5)),
            covariance=cov(6, 3e-4),
        ),
        twist=TwistWithCovariance(
            twist=Twist(linear=vec3(0.0, 0.0, -0.05), angular=vec3(0.0, 0.0174533, 0.0)),
            covariance=cov(6, -1e-5, 0.25),
        ),
    )


def tf2_msgs__TFMessage() -> TFMessage:
    return TFMessage(
        transforms=[
            TransformStamped(
                header=header(1700000010, 14, "odom"),
                child_frame_id="base_link",
                transform=Transform(translation=vec3(-1.0, 2.0, -3.0), rotation=quat(0.0, 0.0, 0.3826834323650898, 0.9238795325112867)),
            ),
            TransformStamped(
                header=header(1700000010, 15, "scanner_optical_frame"),
                child_frame_id="target_é",
                transform=Transform(translation=vec3(0.0, 0.0, 30.0), rotation=quat(0.5, 0.5, 0.5, 0.5)),
            ),
        ]
    )


def visualization_msgs__MarkerArray() -> MarkerArray:
    m1 = Marker(
        header=header(1700000011, 16, "base_link"),
        ns="clearance",
        id=-7,
        type=Marker.LINE_LIST,
        action=Marker.ADD,
        pose=pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        scale=vec3(0.01, 0.0, 0.0),
        color=ColorRGBA(r=1.0, g=0.5, b=0.0, a=0.75),
        lifetime=Duration(sec=0, nanosec=500000000),
        frame_locked=True,
        points=[point(0.0, 0.0, 0.0), point(1.0, -1.0, 0.5)],
        colors=[ColorRGBA(r=0.1, g=0.2, b=0.3, a=1.0), ColorRGBA(r=-0.0, g=1.0, b=0.0, a=0.5)],
        texture_resource="",
        texture=CompressedImage(header=header(0, 0, ""), format="", data=b""),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=MeshFile(filename="", data=b""),
        mesh_use_embedded_materials=False,
    )
    m2 = Marker(
        header=header(1700000011, 17, "scanner_optical_frame"),
        ns="Ünknown space",
        id=2147483647,
        type=Marker.TEXT_VIEW_FACING,
        action=Marker.MODIFY,
        pose=pose((1.5, 2.5, -3.5), (0.0, 0.0, 1.0, 0.0)),
        scale=vec3(0.2, 0.2, 0.2),
        color=ColorRGBA(r=0.0, g=0.0, b=1.0, a=1.0),
        lifetime=Duration(sec=-1, nanosec=1),
        frame_locked=False,
        points=[],
        colors=[],
        texture_resource="package://fts/tex.png",
        texture=CompressedImage(header=header(1, 2, "tex"), format="png", data=bytes([0x89, 0x50, 0x4E])),
        uv_coordinates=[UVCoordinate(u=0.25, v=-0.75)],
        text="STOP ✋ 1.25 m",
        mesh_resource="file:///m.stl",
        mesh_file=MeshFile(filename="m.stl", data=bytes([1, 2, 3, 4, 5])),
        mesh_use_embedded_materials=True,
    )
    return MarkerArray(markers=[m1, m2])


def diagnostic_msgs__DiagnosticArray() -> DiagnosticArray:
    return DiagnosticArray(
        header=header(1700000012, 18, ""),
        status=[
            DiagnosticStatus(
                level=DiagnosticStatus.WARN,
                name="scanner_driver: frames",
                message="rate 9.8 Hz < 10 Hz",
                hardware_id="amcw-λ1",
                values=[
                    KeyValue(key="dropped_frames", value="3"),
                    KeyValue(key="rate_hz", value="9.8"),
                ],
            ),
            DiagnosticStatus(
                level=DiagnosticStatus.OK,
                name="x",
                message="",
                hardware_id="",
                values=[],
            ),
        ],
    )


def trajectory_msgs__JointTrajectory() -> JointTrajectory:
    return JointTrajectory(
        header=header(1700000013, 19, "base_link"),
        joint_names=["j1", "j2_é"],
        points=[
            JointTrajectoryPoint(
                positions=[0.0, -0.5],
                velocities=[0.1, 0.2],
                accelerations=[],
                effort=[],
                time_from_start=Duration(sec=0, nanosec=0),
            ),
            JointTrajectoryPoint(
                positions=[1.0, -1.5],
                velocities=[],
                accelerations=[-0.01, 0.02],
                effort=[5.5],
                time_from_start=Duration(sec=2, nanosec=250000000),
            ),
        ],
    )


STANDARD = [
    builtin_interfaces__Time,
    std_msgs__Header,
    std_msgs__Bool,
    sensor_msgs__Image,
    sensor_msgs__PointCloud2,
    sensor_msgs__JointState,
    sensor_msgs__Imu,
    geometry_msgs__PoseStamped,
    geometry_msgs__PoseWithCovarianceStamped,
    geometry_msgs__TwistWithCovarianceStamped,
    geometry_msgs__TransformStamped,
    nav_msgs__Odometry,
    tf2_msgs__TFMessage,
    visualization_msgs__MarkerArray,
    diagnostic_msgs__DiagnosticArray,
    trajectory_msgs__JointTrajectory,
]


# ---------------------------------------------------------------- fts_msgs


def _fts():
    import fts_msgs.msg as m  # built by tests/setup_ros_venv.sh

    return m


def fts_msgs__ScanInfo():
    m = _fts()
    return m.ScanInfo(
        header=header(1700000100, 500000000, "scanner_optical_frame"),
        width=3,
        height=2,
        column_azimuth_rad=[-0.1, 0.0, 0.1],
        row_elevation_rad=[0.05, -0.05],
        row_time_offset_s=[-0.025, 0.025],
        column_time_offset_s=[-0.0001, 0.0, 0.0001],
        row_reference_from_scanner=[quat(0.0, 0.0, 0.0, 1.0), quat(0.001, -0.002, 0.0005, 0.9999973)],
        scan_duration_s=0.05,
        frame_period_s=0.1,
        frame_index=18446744073709551615,
        modulation_mode="dual_frequency",
        modulation_frequencies_hz=[10e6, 9e6],
        ambiguity_intervals_m=[14.9896229, 16.6551366],
        unambiguous_interval_m=149.896229,
        min_range_m=0.5,
        max_range_m=100.0,
        snr_min_db=-3.5,
        snr_median_db=20.25,
        snr_max_db=41.0,
        snr_threshold_db=6.0,
        valid_pixels=5,
        gated_pixels=1,
    )


def fts_msgs__FeatureMap():
    m = _fts()
    plane = m.Surface(
        id=1,
        type=m.Surface.TYPE_PLANE,
        parameters=[0.0, 0.0, -1.0, -12.5],
        parameter_covariance=cov(4, 1e-6),
        normal=vec3(0.0, 0.0, -1.0),
        centroid=point(0.1, -0.2, 12.5),
        area_m2=2.25,
        boundary=[point(-0.5, -0.5, 12.5), point(0.5, -0.5, 12.5), point(0.5, 0.5, 12.5)],
        pixel_count=1234,
        mean_reflectance=0.625,
        fit_rms_m=0.0031,
        adjacent_surface_ids=[2],
    )
    cyl = m.Surface(
        id=2,
        type=m.Surface.TYPE_CYLINDER,
        parameters=[0.0, 1.0, 0.0, 1.0, 0.0, 13.0, 0.75],
        parameter_covariance=[],
        normal=vec3(-1.0, 0.0, 0.0),
        centroid=point(0.25, 0.0, 12.25),
        area_m2=1.5,
        boundary=[],
        pixel_count=7,
        mean_reflectance=0.1,
        fit_rms_m=0.005,
        adjacent_surface_ids=[1, 3],
    )
    edge = m.Edge(
        id=10,
        type=m.Edge.TYPE_CONCAVE_ROOF,
        surface_a=1,
        surface_b=2,
        occluding_surface=0,
        start=point(0.5, -0.5, 12.5),
        end=point(0.5, 0.5, 12.5),
        direction=vec3(0.0, 1.0, 0.0),
        dihedral_angle_rad=1.5707963267948966,
        pixel_count=33,
    )
    vertex = m.Vertex(
        id=20,
        position=point(0.5, 0.5, 12.5),
        position_covariance=[1e-4, 0, 0, 0, 2e-4, 0, 0, 0, 3e-4],
        surface_ids=[1, 2, 3],
        edge_ids=[],
    )
    return m.FeatureMap(
        header=header(1700000101, 1, "scanner_optical_frame"),
        image_width=256,
        image_height=128,
        surfaces=[plane, cyl],
        edges=[edge],
        vertices=[vertex],
        noise_regions=4,
        noise_pixels=17,
        valid_pixels=30000,
    )


def fts_msgs__ModelMatch():
    m = _fts()
    return m.ModelMatch(
        header=header(1700000102, 2, "scanner_optical_frame"),
        matched=True,
        reason="",
        mode="acquisition",
        model_id="satellite_α",
        score=0.875,
        runner_up_model_id="box",
        runner_up_score=0.25,
        candidates=[
            m.CandidateScore(model_id="satellite_α", score=0.875, matched_surfaces=5, inlier_fraction=0.95),
            m.CandidateScore(model_id="box", score=0.25, matched_surfaces=1, inlier_fraction=0.125),
        ],
        pose=PoseWithCovariance(pose=pose((0.1, 0.2, 15.0), (0.0, 0.0, 0.0, 1.0)), covariance=cov(6, 1e-5)),
        equivalent_poses=[pose((0.1, 0.2, 15.0), (0.0, 0.0, 0.0, 1.0)), pose((0.1, 0.2, 15.0), (0.0, 0.0, 1.0, 0.0))],
        correspondences=[m.Correspondence(scene_surface_id=1, model_surface_id="top_face", residual_m=0.002)],
        feature_points=[m.FeaturePoint(name="docking_port", position=point(0.0, -0.3, 14.5))],
        inlier_fraction=0.95,
        rms_residual_m=0.0042,
        processing_time_s=0.0123,
    )


def fts_msgs__DockingState():
    m = _fts()
    return m.DockingState(
        header=header(1700000103, 3, "scanner_optical_frame"),
        valid=True,
        status="tracking",
        time_since_measurement_s=0.05,
        range_m=15.0,
        range_sigma_m=0.01,
        range_rate_mps=-0.1,
        range_rate_sigma_mps=0.002,
        azimuth_rad=0.0066666,
        azimuth_sigma_rad=1e-4,
        elevation_rad=-0.02,
        elevation_sigma_rad=1.5e-4,
        azimuth_rate_radps=-1e-5,
        azimuth_rate_sigma_radps=2e-6,
        elevation_rate_radps=3e-5,
        elevation_rate_sigma_radps=4e-6,
        roll_rad=0.1,
        roll_sigma_rad=0.01,
        pitch_rad=-0.2,
        pitch_sigma_rad=0.02,
        yaw_rad=3.0,
        yaw_sigma_rad=0.03,
        attitude_rate_radps=vec3(0.0, 0.0174533, -0.001),
        attitude_rate_sigma_radps=vec3(1e-4, 2e-4, 3e-4),
    )


def fts_msgs__ObstacleReport():
    m = _fts()
    link1 = m.LinkClearance(
        link_name="upper_arm",
        status=m.LinkClearance.STATUS_WARNING,
        distance_m=0.35,
        point_on_link=point(0.5, 0.0, 0.8),
        point_on_obstacle=point(0.85, 0.0, 0.8),
        obstacle="occupancy",
        self_collision=False,
    )
    link2 = m.LinkClearance(
        link_name="wrist",
        status=m.LinkClearance.STATUS_CLEAR,
        distance_m=math.inf,
        point_on_link=point(0.0, 0.0, 0.0),
        point_on_obstacle=point(0.0, 0.0, 0.0),
        obstacle="",
        self_collision=False,
    )
    selfc = m.LinkClearance(
        link_name="forearm",
        status=m.LinkClearance.STATUS_STOP,
        distance_m=0.02,
        point_on_link=point(0.3, 0.1, 0.6),
        point_on_obstacle=point(0.3, 0.12, 0.6),
        obstacle="base_link",
        self_collision=True,
    )
    return m.ObstacleReport(
        header=header(1700000104, 4, "base_link"),
        links=[link1, link2],
        self_collisions=[selfc],
        stop=True,
        min_clearance_m=0.02,
        closest_link="forearm",
        warning_margin_m=0.5,
        stop_margin_m=0.1,
        occupied_voxels=4321,
        unknown_as_occupied=True,
    )


def fts_msgs__TrajectoryVerdict():
    m = _fts()
    return m.TrajectoryVerdict(
        header=header(1700000105, 5, "base_link"),
        collision_free=False,
        first_collision_time_s=1.25,
        first_colliding_link="wrist",
        obstacle="unknown",
        min_clearance_m=-0.01,
        samples_checked=26,
        reason="wrist enters unknown space at t=1.25 s",
    )


FTS = [
    fts_msgs__ScanInfo,
    fts_msgs__FeatureMap,
    fts_msgs__ModelMatch,
    fts_msgs__DockingState,
    fts_msgs__ObstacleReport,
    fts_msgs__TrajectoryVerdict,
]


def file_name(builder) -> str:
    return builder.__name__ + ".cdr"


def message_class(builder):
    return type(builder())


# ---------------------------------------------------------------- comparison


def diff(a, b, path: str = "msg") -> list[str]:
    """Field-by-field differences of two rclpy messages (NaN equals NaN, -0.0 differs from 0.0)."""
    out: list[str] = []
    if hasattr(a, "get_fields_and_field_types"):
        if type(a) is not type(b):
            return [f"{path}: type {type(a).__name__} != {type(b).__name__}"]
        for name in a.get_fields_and_field_types():
            out += diff(getattr(a, name), getattr(b, name), f"{path}.{name}")
        return out
    if isinstance(a, (bytes, bytearray)) or isinstance(b, (bytes, bytearray)):
        if bytes(a) != bytes(b):
            out.append(f"{path}: {bytes(a)!r} != {bytes(b)!r}")
        return out
    if isinstance(a, str) or isinstance(b, str):
        if a != b:
            out.append(f"{path}: {a!r} != {b!r}")
        return out
    if hasattr(a, "__len__") and hasattr(b, "__len__"):
        a, b = list(a), list(b)
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        for i, (x, y) in enumerate(zip(a, b)):
            out += diff(x, y, f"{path}[{i}]")
        return out
    if isinstance(a, float) or isinstance(b, float):
        fa, fb = float(a), float(b)
        same = (math.isnan(fa) and math.isnan(fb)) or (fa == fb and math.copysign(1, fa) == math.copysign(1, fb))
        if not same:
            out.append(f"{path}: {fa!r} != {fb!r}")
        return out
    if a != b:
        out.append(f"{path}: {a!r} != {b!r}")
    return out
