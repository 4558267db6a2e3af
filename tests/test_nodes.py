"""What a ROS user sees of the five fts_sensing nodes, from rclpy over Fast DDS.

Each node alone: its name in /fts, its parameters through the standard services, its outputs
decoded with the right encodings, sizes, frames and stamps, and one clear error line for a bad
command line. Then the perception chain together: a default (reliable) rclpy subscriber — what
`ros2 topic echo` uses — receives the filtered pose of the simulated target.
"""

from __future__ import annotations

import math

import pytest

NODES = ["scanner_driver", "segmentation", "model_matching", "pose_kalman", "obstacle_avoidance"]


def _best_effort(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


def _reliable(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


# ------------------------------------------------------------------ every node alone


@pytest.mark.parametrize("node", NODES)
def test_node_is_visible_with_its_parameters(ros_node, probe, node):
    ros_node(node, wait_for=(node, "/fts"), probe=probe, timeout=60)
    names = probe.list_parameters(f"/fts/{node}")
    assert "use_sim_time" in names
    assert len(names) > 3, names
    # Every parameter in the node's documented params file is declared.
    import yaml  # noqa: PLC0415 (PyYAML comes with the ROS wheels)
    from conftest import REPO_DIR

    doc = yaml.safe_load((REPO_DIR / "config" / f"{node}.yaml").read_text())
    section = doc[node]["ros__parameters"]

    def flat(prefix, d):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(f"{prefix}{k}.", v)
            else:
                yield f"{prefix}{k}"

    documented = set(flat("", section))
    missing = documented - set(names)
    assert not missing, f"documented in config/{node}.yaml but not declared: {sorted(missing)}"

    # `ros2 param describe`: every parameter has its type and a description (the doc comment of
    # its field), and the read-only ones say so (use_sim_time and the QoS overrides always).
    descriptors = probe.describe_parameters(f"/fts/{node}", names)
    assert [d.name for d in descriptors] == names
    undescribed = [d.name for d in descriptors if len(d.description) < 10]
    assert not undescribed, f"parameters without a description: {undescribed}"
    assert all(d.type != 0 for d in descriptors), [(d.name, d.type) for d in descriptors]
    by_name = {d.name: d for d in descriptors}
    assert by_name["use_sim_time"].read_only
    assert all(d.read_only for n, d in by_name.items() if n.startswith("qos_overrides.")), by_name.keys()
    assert "[" not in by_name["use_sim_time"].description and "\\" not in "".join(d.description for d in descriptors)


@pytest.mark.parametrize("node", NODES)
def test_unknown_parameter_is_one_error_line(run_node, node):
    r = run_node(node, "--ros-args", "-p", "no_such_parameter:=1")
    assert r.returncode == 2, r.stderr
    lines = r.error_lines()
    assert len(lines) == 1, lines
    assert "no_such_parameter" in lines[0]


@pytest.mark.parametrize("node", NODES)
def test_malformed_params_file_is_one_error_line(run_node, tmp_path, node):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    x: [1, 2\n")
    r = run_node(node, "--ros-args", "--params-file", str(bad))
    assert r.returncode == 2, r.stderr
    lines = r.error_lines()
    assert len(lines) == 1 and "bad.yaml" in lines[0], lines


def test_scanner_out_of_range_rate_is_refused(run_node):
    r = run_node("scanner_driver", "--ros-args", "-p", "frame_rate_hz:=-5.0")
    assert r.returncode == 2
    (line,) = r.error_lines()
    assert "frame_rate_hz" in line and "-5" in line


# ------------------------------------------------------------------ scanner_driver outputs


def test_scanner_images_encoding_size_frames_stamps_rate(ros_node, probe):
    from sensor_msgs.msg import Image

    ros_node("scanner_driver", "--ros-args", "-p", "frame_rate_hz:=5.0",
             wait_for=("scanner_driver", "/fts"), probe=probe, timeout=60)
    got = {"range": [], "reflectance": [], "range_sigma": []}
    subs = [probe.node.create_subscription(Image, f"/fts/scanner/{k}", got[k].append, _best_effort())
            for k in got]
    try:
        probe.spin_until(lambda: all(len(v) >= 8 for v in got.values()), 60, "8 frames of each image")
    finally:
        for s in subs:
            probe.node.destroy_subscription(s)
    for kind, imgs in got.items():
        for img in imgs:
            assert img.encoding == "32FC1", kind
            assert (img.width, img.height, img.step) == (256, 256, 1024), kind
            assert img.header.frame_id == "scanner_optical_frame", kind
            assert img.is_bigendian == 0
            assert len(img.data) == 256 * 1024
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
    # All images of one frame share one stamp.
    common = {stamp(m) for m in got["range"]} & {stamp(m) for m in got["reflectance"]} & {stamp(m) for m in got["range_sigma"]}
    assert len(common) >= 4, "range, reflectance and range_sigma of a frame must share the header stamp"
    # The configured rate: stamps advance by the frame period (the stamp is the scan's mid time).
    ts = sorted(stamp(m) for m in got["range"])
    periods = [b - a for a, b in zip(ts, ts[1:])]
    assert all(p > 0 for p in periods)
    median = sorted(periods)[len(periods) // 2]
    assert abs(median - 0.2) < 0.02, f"median stamp period {median:.3f} s at frame_rate_hz 5"
    # Physics on the wire: the target is there, at the default scenario's range, NaN elsewhere.
    import array

    r = array.array("f")
    r.frombytes(bytes(got["range"][-1].data))
    valid = [x for x in r if not math.isnan(x)]
    assert 100 < len(valid) < len(r), "the target fills part of the image"
    assert all(0.5 < x < 200.0 for x in valid)


def test_scanner_scan_info_and_truth(ros_node, probe):
    from fts_msgs.msg import ScanInfo
    from nav_msgs.msg import Odometry

    ros_node("scanner_driver", "--ros-args", "-p", "frame_rate_hz:=5.0",
             wait_for=("scanner_driver", "/fts"), probe=probe, timeout=60)
    (info,) = probe.collect("/fts/scanner/scan_info", ScanInfo, n=1, timeout=60)
    assert (info.width, info.height) == (256, 256)
    assert len(info.column_azimuth_rad) == 256 and len(info.row_elevation_rad) == 256
    assert len(info.row_time_offset_s) == 256 and len(info.row_reference_from_scanner) == 256
    assert info.row_elevation_rad[0] > info.row_elevation_rad[-1], "row 0 is the top row"
    assert info.unambiguous_interval_m > 0
    for c, f in zip(info.ambiguity_intervals_m, info.modulation_frequencies_hz):
        assert abs(c - 299792458.0 / (2 * f)) < 1e-6 * c, "Ra = c / 2f"
    (truth,) = probe.collect("/fts/sim/target_truth", Odometry, n=1, qos=_reliable(), timeout=60)
    assert truth.header.frame_id == "scanner_optical_frame"
    p = truth.pose.pose.position
    assert 10.0 < math.sqrt(p.x ** 2 + p.y ** 2 + p.z ** 2) < 150.0


# ------------------------------------------------------------------ the perception chain


def test_perception_chain_publishes_filtered_pose_to_a_default_subscriber(ros_node, probe):
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from fts_msgs.msg import DockingState, FeatureMap, ModelMatch

    for n in ["scanner_driver", "segmentation", "model_matching", "pose_kalman"]:
        ros_node(n, wait_for=(n, "/fts"), probe=probe, timeout=60)
    (features,) = probe.collect("/fts/segmentation/features", FeatureMap, n=1, qos=_reliable(), timeout=90)
    assert features.header.frame_id == "scanner_optical_frame"
    assert len(features.surfaces) >= 1
    matches = probe.collect("/fts/matching/match", ModelMatch, n=3, qos=_reliable(), timeout=90)
    assert any(m.matched and m.model_id == "box_satellite" for m in matches), [(m.matched, m.model_id, m.reason) for m in matches]
    # A default rclpy subscription (reliable, depth 10) — what `ros2 topic echo` does.
    poses = probe.collect("/fts/target/pose", PoseWithCovarianceStamped, n=5, qos=_reliable(), timeout=90)
    for m in poses:
        assert m.header.frame_id == "scanner_optical_frame"
        p = m.pose.pose.position
        rng = math.sqrt(p.x ** 2 + p.y ** 2 + p.z ** 2)
        assert 10.0 < rng < 150.0, rng
        cov = m.pose.covariance
        assert all(cov[i * 7] > 0 for i in range(6)), "variances on the diagonal"
    (ds,) = probe.collect("/fts/target/docking_state", DockingState, n=1, qos=_reliable(), timeout=30)
    assert ds.range_m > 0 and ds.range_sigma_m > 0


# ------------------------------------------------------------------ obstacle_avoidance


def test_obstacle_stop_is_latched_and_report_published(ros_node, probe):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Bool
    from fts_msgs.msg import ObstacleReport

    ros_node("obstacle_avoidance", wait_for=("obstacle_avoidance", "/fts"), probe=probe, timeout=60)
    probe.spin_for(2.0)
    # A late-joining transient-local subscriber still gets the stop flag.
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    (stop,) = probe.collect("/fts/obstacles/stop", Bool, n=1, qos=latched, timeout=30)
    assert stop.data in (True, False)
    (report,) = probe.collect("/fts/obstacles/report", ObstacleReport, n=1, qos=_reliable(), timeout=30)
    assert len(report.links) > 10, "every link of the telerobot is reported"


def test_a_refused_atomic_set_leaves_the_parameters_as_they_were(ros_node, probe):
    """SetParametersAtomically with two values that are valid alone but not together: refused,
    and the node's parameters (what it uses and what ros2 param get shows) are unchanged, so a
    later unrelated set is judged against the real values."""
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    fq = "/fts/pose_kalman"
    ros_node("pose_kalman", wait_for=("pose_kalman", "/fts"), probe=probe, timeout=60)
    before = probe.get_parameters(fq, ["coasting_after_s", "reinit_timeout_s"])
    assert before == {"coasting_after_s": 0.5, "reinit_timeout_s": 5.0}, before
    # coasting_after_s must be <= reinit_timeout_s: 4 <= 5 and 0.5 <= 3 hold alone, 4 <= 3 not.
    req = SetParametersAtomically.Request(parameters=[
        Parameter("coasting_after_s", value=4.0).to_parameter_msg(),
        Parameter("reinit_timeout_s", value=3.0).to_parameter_msg(),
    ])
    r = probe.call(SetParametersAtomically, f"{fq}/set_parameters_atomically", req)
    assert not r.result.successful and "reinit_timeout_s" in r.result.reason, r.result.reason
    # Neither value was applied.
    assert probe.get_parameters(fq, ["coasting_after_s", "reinit_timeout_s"]) == before
    # An unrelated set must not be refused because of a value the node never took.
    ((ok, reason),) = probe.set_parameters(fq, {"mahalanobis_gate_chi2": 25.0}).values()
    assert ok, reason
    ((ok, reason),) = probe.set_parameters(fq, {"coasting_after_s": 4.5}).values()
    assert ok, reason
    # Two values valid only together (7 <= 8, while 7 alone is above reinit 5 and 8 alone is
    # fine): one atomic set takes both.
    req = SetParametersAtomically.Request(parameters=[
        Parameter("coasting_after_s", value=7.0).to_parameter_msg(),
        Parameter("reinit_timeout_s", value=8.0).to_parameter_msg(),
    ])
    r = probe.call(SetParametersAtomically, f"{fq}/set_parameters_atomically", req)
    assert r.result.successful, r.result.reason
    assert probe.get_parameters(fq, ["coasting_after_s", "reinit_timeout_s"]) == {
        "coasting_after_s": 7.0, "reinit_timeout_s": 8.0}


def test_model_matching_does_not_mix_a_feature_map_and_range_frame_of_two_frames(ros_node, probe):
    """A feature map whose frame_id is not its range frame's: the range points are not used for
    verification (counted and named in /diagnostics) instead of being mixed with features in
    another frame."""
    from diagnostic_msgs.msg import DiagnosticArray
    from fts_msgs.msg import FeatureMap

    ros_node("scanner_driver", wait_for=("scanner_driver", "/fts"), probe=probe, timeout=60)
    ros_node("segmentation", "--ros-args", "-r", "segmentation/features:=segmentation/features_raw",
             wait_for=("segmentation", "/fts"), probe=probe, timeout=60)
    ros_node("model_matching", wait_for=("model_matching", "/fts"), probe=probe, timeout=60)
    relay = probe.node.create_publisher(FeatureMap, "/fts/segmentation/features", _reliable())

    def relabel(m):
        m.header.frame_id = "base_link"
        relay.publish(m)

    probe.node.create_subscription(FeatureMap, "/fts/segmentation/features_raw", relabel, _reliable())

    def rejection():
        for a in probe.collect("/diagnostics", DiagnosticArray, n=1, timeout=20):
            for st in a.status:
                if "model_matching" in st.name and "its feature map in 'base_link'" in st.message:
                    return st.message
        return None

    found = []
    probe.spin_until(lambda: found.append(rejection()) or found[-1] is not None, 90,
                     "the frame mismatch named in /diagnostics")
    assert "is in 'scanner_optical_frame'" in found[-1], found[-1]


@pytest.mark.parametrize("args, named", [
    (["-p", "model_directory:=/no/such/dir"], "model_directory = /no/such/dir"),
    (["-p", "model_ids:=[no_such_model]"], "no_such_model"),
])
def test_model_library_problems_are_one_error_line_before_dds(run_node, args, named):
    r = run_node("model_matching", "--ros-args", *args)
    r.assert_one_error_before_dds(named)


@pytest.mark.parametrize("node, args, named", [
    ("scanner_driver", ["-p", "attitude_source:=imu", "-p", "imu_topic:=bad name"], "imu_topic = bad name"),
    ("segmentation", ["-r", "scanner/range:=bad//x"], "invalid topic name 'bad//x'"),
    ("pose_kalman", ["-r", "__ns:=relative"], "must be absolute"),
])
def test_bad_names_are_one_error_line_before_dds(run_node, node, args, named):
    """As rcl, which checks remap rules and names when it parses them."""
    run_node(node, "--ros-args", *args).assert_one_error_before_dds(named)
