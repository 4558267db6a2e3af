"""obstacle_avoidance input accounting, from rclpy through the real node.

Nothing the node receives disappears without a trace in /diagnostics:
- JointState entries naming fixed or mimic joints are ignored (a mimic follows its source joint),
  counted per entry in ``joint_states.dependent_names`` and named in a WARN raised once for the
  names (not once per message);
- a range, range_sigma or scan_info message whose stamp is already pending replaces the earlier
  one, which is counted in ``dropped.duplicate_<topic>``.
"""

from __future__ import annotations

import struct

import pytest

NODE = "obstacle_avoidance"
FRAME_ID = "scanner_optical_frame"


def _reliable(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


class _Diagnostics:
    """Every /diagnostics status of the node, in arrival order."""

    def __init__(self, probe):
        from diagnostic_msgs.msg import DiagnosticArray

        self.probe = probe
        self.statuses = []

        def on(arr):
            self.statuses.extend(s for s in arr.status if s.name.endswith("/" + NODE))

        probe.node.create_subscription(DiagnosticArray, "/diagnostics", on, _reliable())

    def values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.statuses[-1].values} if self.statuses else {}

    def number(self, key: str) -> int:
        return int(self.values().get(key, "0"))

    def settle(self, key: str, at_least: int, quiet_s: float = 3.0, timeout: float = 30.0) -> dict[str, str]:
        """Waits for counter ``key`` >= ``at_least``, then ``quiet_s`` more (nothing is sent any
        more, so the last status is one consistent snapshot); its values."""
        self.probe.spin_until(lambda: self.number(key) >= at_least, timeout,
                              f"/diagnostics {key} >= {at_least} (last: {self.values()})")
        self.probe.spin_for(quiet_s)
        return self.values()


def _wait_matched(probe, pubs):
    probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 30,
                     "the obstacle_avoidance node's subscriptions")


def test_fixed_and_mimic_joint_names_are_counted_and_named_once(ros_node, probe):
    from sensor_msgs.msg import JointState

    diag = _Diagnostics(probe)
    ros_node(NODE, wait_for=(NODE, "/fts"), probe=probe, timeout=60)
    pub = probe.publisher("/joint_states", JointState, _reliable())
    _wait_matched(probe, [pub])
    probe.spin_until(lambda: diag.statuses, 20, "a /diagnostics status of the node")
    sent = 6
    for _ in range(sent):
        m = JointState()
        m.header.stamp = probe.node.get_clock().now().to_msg()
        # One independent joint, one mimic joint, one fixed joint.
        m.name = ["left_finger_a_joint", "left_finger_b_joint", "scanner_mount_joint"]
        m.position = [0.01, 0.02, 0.5]
        pub.publish(m)
        probe.spin_for(0.1)
    v = diag.settle("received.joint_states", sent)
    received = int(v["received.joint_states"])
    assert received == sent, v
    # Law: each received message had two dependent names, each counted.
    assert int(v.get("joint_states.dependent_names", "0")) == 2 * received, v
    # Named in a WARN, raised once for these names rather than once per message.
    warned = [s for s in diag.statuses if "left_finger_b_joint" in s.message]
    assert warned, [s.message for s in diag.statuses]
    assert all("scanner_mount_joint" in s.message for s in warned), [s.message for s in warned]
    assert int(v.get("joint_states", "0")) == 1, v
    # Nothing else was wrong with the messages.
    assert int(v.get("joint_states.unknown_names", "0")) == 0, v
    assert int(v.get("joint_states.rejected", "0")) == 0, v


def _image(stamp, w=4, h=4):
    from sensor_msgs.msg import Image

    m = Image()
    m.header.stamp = stamp
    m.header.frame_id = FRAME_ID
    m.width, m.height, m.encoding, m.is_bigendian, m.step = w, h, "32FC1", 0, 4 * w
    m.data = struct.pack(f"<{w * h}f", *([5.0] * (w * h)))
    return m


def _scan_info(stamp, w=4, h=4):
    from fts_msgs.msg import ScanInfo

    m = ScanInfo()
    m.header.stamp = stamp
    m.header.frame_id = FRAME_ID
    m.width, m.height = w, h
    return m


def test_parts_replaced_by_a_duplicate_stamp_are_counted(ros_node, probe):
    """Three range images of one stamp, two sigma images of another and two scan infos of a third
    (so no frame completes and every part stays pending): per topic, every received message but
    one was replaced and is counted, and nothing else is dropped."""
    from builtin_interfaces.msg import Time
    from fts_msgs.msg import ScanInfo
    from sensor_msgs.msg import Image

    diag = _Diagnostics(probe)
    ros_node(NODE, wait_for=(NODE, "/fts"), probe=probe, timeout=60)
    pubs = {
        "range": probe.publisher("/fts/scanner/range", Image, _reliable()),
        "range_sigma": probe.publisher("/fts/scanner/range_sigma", Image, _reliable()),
        "scan_info": probe.publisher("/fts/scanner/scan_info", ScanInfo, _reliable()),
    }
    _wait_matched(probe, pubs.values())
    copies = {"range": 3, "range_sigma": 2, "scan_info": 2}
    stamps = {"range": Time(sec=101), "range_sigma": Time(sec=102), "scan_info": Time(sec=103)}
    for topic, n in copies.items():
        for _ in range(n):
            msg = _scan_info(stamps[topic]) if topic == "scan_info" else _image(stamps[topic])
            pubs[topic].publish(msg)
            probe.spin_for(0.1)
    v = diag.settle("received.range", copies["range"])
    for topic, n in copies.items():
        received = int(v.get(f"received.{topic}", "0"))
        assert received == n, (topic, v)
        assert int(v.get(f"dropped.duplicate_{topic}", "0")) == received - 1, (topic, v)
        assert int(v.get(f"dropped.unmatched_{topic}", "0")) == 0, (topic, v)
    assert "frames.rejected" not in v and "frames.without_sigma" not in v, v


@pytest.mark.parametrize("args, named", [
    (["-p", "urdf_path:=/no/such/robot.urdf"], "urdf_path = /no/such/robot.urdf"),
    (["-p", "base_frame:=no_such_link"], "no_such_link"),
])
def test_robot_problems_are_one_error_line_before_dds(run_node, args, named):
    r = run_node("obstacle_avoidance", "--ros-args", *args)
    r.assert_one_error_before_dds(named)


def test_a_long_trajectory_check_does_not_hold_up_the_reports(ros_node, probe):
    """A trajectory of 40 full swings of the shoulder (about 15k samples) is checked on another
    thread: the clearance reports keep their rate while it runs, and its verdict arrives."""
    import time

    from builtin_interfaces.msg import Duration
    from fts_msgs.msg import ObstacleReport, TrajectoryVerdict
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    # With the scanner's frames, the arm is checked against real occupancy (without any the
    # check is quick and the test would prove nothing).
    from visualization_msgs.msg import MarkerArray

    ros_node("scanner_driver", wait_for=("scanner_driver", "/fts"), probe=probe, timeout=60)
    ros_node(NODE, "--ros-args", "-p", "marker_max_voxels:=10", wait_for=(NODE, "/fts"), probe=probe,
             timeout=60)
    diag = _Diagnostics(probe)
    probe.spin_until(lambda: diag.number("occupied_voxels") > 100, 60,
                     f"occupied voxels from the scans (last: {diag.values()})")
    # The occupancy markers hold at most marker_max_voxels cells; the others are counted.
    (arr,) = probe.collect("/fts/obstacles/markers", MarkerArray, n=1, qos=_reliable(), timeout=20)
    cubes = [m for m in arr.markers if m.ns == "occupied"]
    assert cubes and len(cubes[0].points) == 10, [len(m.points) for m in cubes]
    probe.spin_until(lambda: diag.number("markers.truncated_voxels") > 0, 20,
                     f"markers.truncated_voxels counted (last: {diag.values()})")
    reports, verdicts = [], []
    probe.node.create_subscription(ObstacleReport, "/fts/obstacles/report",
                                   lambda m: reports.append(time.monotonic()), _reliable())
    probe.node.create_subscription(TrajectoryVerdict, "/fts/obstacles/trajectory_verdict",
                                   verdicts.append, _reliable())
    pub = probe.node.create_publisher(JointTrajectory, "/fts/obstacles/check_trajectory", _reliable())
    _wait_matched(probe, [pub])
    probe.spin_until(lambda: len(reports) >= 5, 30, "clearance reports")
    m = JointTrajectory()
    m.joint_names = ["left_shoulder_roll_joint"]
    for k in range(40):
        p = JointTrajectoryPoint()
        p.positions = [2.5 if k % 2 == 0 else -2.5]
        p.time_from_start = Duration(sec=k + 1)
        m.points.append(p)
    t0 = time.monotonic()
    pub.publish(m)
    probe.spin_until(lambda: verdicts, 120, "the verdict of the long trajectory")
    t1 = time.monotonic()
    assert verdicts[0].samples_checked > 10000, verdicts[0]
    during = [t for t in reports if t0 <= t <= t1]
    gaps = [b - a for a, b in zip([t0] + during, during + [t1])]
    # Reports at 10 Hz: a gap of a second means the check held the node's loop.
    assert max(gaps) < 1.0, (f"check took {t1 - t0:.2f} s, longest gap between reports "
                             f"{max(gaps):.2f} s")
