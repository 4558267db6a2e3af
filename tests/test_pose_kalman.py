"""pose_kalman from rclpy: runs the node's end-to-end smoke check (nodes/pose_kalman/tests/ros/node_smoke.py)
in the test's domain: 50 Hz outputs to a default subscriber, diagnostics counting an outlier and a wrong
frame, dynamic and read-only parameters, clean SIGINT exit."""

import subprocess
import sys

from conftest import REPO_DIR, binary, node_env


def test_pose_kalman_node_smoke(ros_domain):
    exe = binary("pose_kalman")
    script = REPO_DIR / "nodes" / "pose_kalman" / "tests" / "ros" / "node_smoke.py"
    r = subprocess.run([sys.executable, str(script), str(exe)], env=node_env(ros_domain), cwd=REPO_DIR,
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]


# ------------------------------------------------------------------ stamps and run-time history_s

def _time(t: float):
    from builtin_interfaces.msg import Time

    sec = int(t)
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _now(probe) -> float:
    return probe.node.get_clock().now().nanoseconds * 1e-9


class _PoseKalmanDriver:
    """Publishes poses (and TF) to pose_kalman and reads its /diagnostics counters."""

    def __init__(self, probe):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from tf2_msgs.msg import TFMessage

        from conftest import qos_preset

        self.probe = probe
        n = probe.node
        self.pose_pub = n.create_publisher(PoseWithCovarianceStamped, "/fts/matching/pose", qos_preset("state"))
        self.tf_pub = n.create_publisher(TFMessage, "/tf", qos_preset("state"))
        self.tf_static_pub = n.create_publisher(TFMessage, "/tf_static", qos_preset("latched"))
        self.diagnostics = []
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, qos_preset("state"))
        probe.spin_until(lambda: self.pose_pub.get_subscription_count() > 0, 30,
                         "pose_kalman's matching/pose subscription")

    def pose(self, stamp, z: float = 20.0, x: float = 0.5, covariance=None):
        from geometry_msgs.msg import PoseWithCovarianceStamped

        m = PoseWithCovarianceStamped()
        m.header.stamp = stamp
        m.header.frame_id = "scanner_optical_frame"
        m.pose.pose.position.x = x
        m.pose.pose.position.z = z
        m.pose.pose.orientation.w = 1.0
        m.pose.covariance = covariance if covariance is not None else \
            [1e-4 if i in (0, 7, 14) else 1e-5 if i in (21, 28, 35) else 0.0 for i in range(36)]
        self.pose_pub.publish(m)

    def values(self) -> dict:
        for arr in reversed(self.diagnostics):
            for s in arr.status:
                if "pose_kalman" in s.name:
                    return {kv.key: kv.value for kv in s.values}
        return {}

    def counter(self, key: str) -> int:
        v = self.values().get(key)
        return int(v) if v is not None else 0

    def wait_counter(self, key: str, at_least: int = 1, timeout: float = 20.0) -> None:
        try:
            self.probe.spin_until(lambda: self.counter(key) >= at_least, timeout,
                                  f"/diagnostics counter {key} >= {at_least}")
        except AssertionError as e:
            raise AssertionError(f"{e}; last diagnostics: {self.values()}") from None

    def spin_and_publish(self, stamps_z, period: float = 0.1) -> None:
        for stamp, z in stamps_z:
            self.pose(stamp, z)
            self.probe.spin_for(period)


def test_outlier_and_invalid_stamps_are_counted_and_the_track_survives(ros_node, probe):
    """A pose stamped 60 s in the future, one stamped zero and one with nanosec = 1e9 in a 10 Hz stream:
    each rejected under a named counter, the track never re-initialised; four consecutive poses on a new
    time line (a restarted source 60 s ahead) re-initialise it once, with a WARN naming the reason."""
    ros_node("pose_kalman", wait_for=("pose_kalman", "/fts"), probe=probe, timeout=60)
    d = _PoseKalmanDriver(probe)
    t0 = _now(probe)
    frames = []
    for k in range(50):
        t = t0 + 0.1 * k
        stamp = _time(t)
        if k == 20:
            stamp = _time(t + 60.0)
        elif k == 25:
            stamp = _time(0.0)
        elif k == 30:
            stamp = _time(t)
            stamp.nanosec = 1_000_000_000
        frames.append((stamp, 20.0 - 0.01 * k))
    # Published at their own pace (the stamps are the node's ROS time, give or take the 0.1 s match wait).
    for k, (stamp, z) in enumerate(frames):
        while _now(probe) < t0 + 0.1 * k:
            probe.spin_for(0.005)
        d.pose(stamp, z)
    d.wait_counter("filter.accepted", 47)
    d.wait_counter("rejected.invalid_stamp", 2)
    d.wait_counter("rejected.stamp_jump", 1)
    v = d.values()
    assert v.get("filter.reinitialisations") == "0", v
    assert v.get("filter.initialisations") == "1", v
    assert v.get("rejected.stamp_jump") == "1" and v.get("rejected.invalid_stamp") == "2", v
    # Never restarted: not lost (coasting once the stream ends and the counters are read).
    assert v.get("status") in ("tracking", "initialising", "coasting"), v

    # A restarted source 60 s ahead: the first two are outlier stamps, the third re-initialises.
    t1 = _now(probe) + 60.0
    d.spin_and_publish([(_time(t1 + 0.1 * k), 19.0) for k in range(4)])
    d.wait_counter("reinitialised.stamp_jump", 1)
    d.wait_counter("filter.stamp_jump_reinitialisations", 1)
    v = d.values()
    assert v.get("filter.reinitialisations") == "1", v
    assert v.get("rejected.stamp_jump") == "3", v


def test_an_uninformative_covariance_is_refused_and_does_not_keep_the_track_alive(ros_node, probe):
    """The audit's stream: after a tracked second, poses 1 km off with 1e30 on every variance (nothing
    known) for longer than reinit_timeout_s. Each is refused under rejected.uninformative_covariance, with a
    WARN in /diagnostics naming it, and none refreshes the track: it goes lost as if nothing had arrived."""
    ros_node("pose_kalman", "--ros-args", "-p", "platform_frame:=''", "-p", "use_equivalent_poses:=false",
             "-p", "reinit_timeout_s:=2.0", wait_for=("pose_kalman", "/fts"), probe=probe, timeout=60)
    d = _PoseKalmanDriver(probe)
    t0 = _now(probe)
    d.spin_and_publish([(_time(t0 + 0.1 * k), 20.0) for k in range(10)])
    # A live track; the first pose can go out before the node's reader has matched the writer
    # (seen once in 380 runs: 9 of 10 received), so not all ten are required.
    d.wait_counter("filter.accepted", 8)
    probe.spin_for(1.5)  # /diagnostics comes at 1 Hz: the next one counts every good pose
    accepted = d.counter("filter.accepted")
    nothing_known = [1e30 if i % 7 == 0 else 0.0 for i in range(36)]
    t1 = _now(probe)
    for k in range(30):  # 3 s at 10 Hz, beyond reinit_timeout_s = 2 s
        d.pose(_time(t1 + 0.1 * k), z=20.0, x=1000.0, covariance=nothing_known)
        probe.spin_for(0.1)
    d.wait_counter("rejected.uninformative_covariance", 30)
    d.wait_counter("filter.rejected_uninformative", 30)
    probe.spin_until(lambda: d.values().get("status") == "lost", 10, "status lost")
    v = d.values()
    assert d.counter("filter.accepted") == accepted, v
    assert float(v["time_since_measurement_s"]) > 2.0, v
    warned = [s.message for a in d.diagnostics for s in a.status
              if "pose_kalman" in s.name and s.level == b"\x01" and "uninformative covariance" in s.message]
    assert warned and "max_measurement_std_m" in warned[-1], warned[-3:]


def test_history_s_set_at_run_time_resizes_the_platform_tf_buffer(ros_node, probe):
    """The platform TF is kept for history_s + 2 s: with the default history_s = 1 a pose 6 s older than
    the newest TF has no attitude (rejected.no_attitude); after `ros2 param set history_s 10` the same
    lag is covered and the pose is used."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    ros_node("pose_kalman", wait_for=("pose_kalman", "/fts"), probe=probe, timeout=60)
    d = _PoseKalmanDriver(probe)
    node_fq = "/fts/pose_kalman"

    def transform(t: float, parent: str, child: str) -> TransformStamped:
        ts = TransformStamped()
        ts.header.stamp = _time(t)
        ts.header.frame_id = parent
        ts.child_frame_id = child
        ts.transform.rotation.w = 1.0
        return ts

    base = _now(probe) - 30.0
    d.tf_static_pub.publish(TFMessage(transforms=[transform(base, "base_link", "scanner_optical_frame")]))

    def platform_tf(t_from: float, t_to: float) -> None:
        n = int(round((t_to - t_from) / 0.1))
        d.tf_pub.publish(TFMessage(transforms=[transform(t_from + 0.1 * k, "odom", "base_link")
                                               for k in range(n + 1)]))

    d.wait_counter("tf.static_received", 1)
    platform_tf(base, base + 8.0)
    d.wait_counter("tf.platform_received", 81)
    d.pose(_time(base + 2.0))
    d.wait_counter("rejected.no_attitude", 1)
    assert d.counter("filter.received") == 0, d.values()

    assert probe.set_parameters(node_fq, {"history_s": 10.0})["history_s"][0], "history_s refused"
    assert probe.get_parameters(node_fq, ["history_s"])["history_s"] == 10.0
    probe.spin_for(0.5)
    platform_tf(base + 10.0, base + 18.0)
    d.wait_counter("tf.platform_received", 162)
    d.pose(_time(base + 12.0))
    d.wait_counter("filter.accepted", 1)
    v = d.values()
    assert v.get("rejected.no_attitude") == "1", v
    assert v.get("filter.stabilised") == "true", v
