"""End-to-end check of the pose_kalman binary from rclpy (real ROS 2, Fast DDS).

Run inside the loopback-only namespace of the harness, with a test-unique domain:

    cargo build -p pose_kalman
    . tests/ros_env.sh
    ROS_DOMAIN_ID=177 tests/netns_run.sh "$FTS_PYTHON" nodes/pose_kalman/tests/ros/node_smoke.py target/debug/pose_kalman

Publishes 10 Hz poses of a target closing at 0.1 m/s on /fts/matching/pose (one outlier, one in a wrong
frame) and checks what a default (reliable) rclpy subscriber sees: /fts/target/pose and /tf at ~50 Hz in
scanner_optical_frame, /fts/target/odometry with the closing speed in target axes, /diagnostics counting the
outlier and the wrong frame, a run-time parameter set accepted and a read-only one refused, and a clean exit
on SIGINT. Exits non-zero on any failure.
"""

import os
import signal
import subprocess
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from tf2_msgs.msg import TFMessage


def main() -> int:
    if not os.environ.get("FTS_NET_ISOLATION"):
        print("refusing to open DDS outside tests/netns_run.sh", file=sys.stderr)
        return 2
    rclpy.init()
    n = rclpy.create_node("pose_kalman_probe")
    pub = n.create_publisher(PoseWithCovarianceStamped, "/fts/matching/pose", 10)
    got = {"pose": [], "odom": [], "diag": [], "tf": []}
    n.create_subscription(PoseWithCovarianceStamped, "/fts/target/pose", got["pose"].append, 10)
    n.create_subscription(Odometry, "/fts/target/odometry", got["odom"].append, 10)
    n.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, 10)
    n.create_subscription(TFMessage, "/tf", got["tf"].append, 10)
    setp = n.create_client(SetParameters, "/fts/pose_kalman/set_parameters")
    proc = subprocess.Popen([sys.argv[1]], stdout=subprocess.DEVNULL)
    assert setp.wait_for_service(timeout_sec=20), "parameter service not found"
    t0 = time.time()
    k = 0
    while time.time() - t0 < 8.0:
        rclpy.spin_once(n, timeout_sec=0.005)
        if time.time() - t0 < 0.1 * k:
            continue
        m = PoseWithCovarianceStamped()
        m.header.stamp = n.get_clock().now().to_msg()
        m.header.frame_id = "scanner_optical_frame"
        m.pose.pose.position.x = 0.5
        m.pose.pose.position.z = 20.0 - 0.1 * (time.time() - t0)
        m.pose.pose.orientation.w = 1.0
        m.pose.covariance = [1e-4 if i in (0, 7, 14) else 1e-5 if i in (21, 28, 35) else 0.0 for i in range(36)]
        if k == 40:
            m.pose.pose.position.x = 5.0
        if k == 41:
            m.header.frame_id = "base_link"
        pub.publish(m)
        k += 1

    def set_param(name: str, value: float):
        req = SetParameters.Request()
        req.parameters = [Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
        f = setp.call_async(req)
        rclpy.spin_until_future_complete(n, f, timeout_sec=5)
        return f.result().results[0]

    ok_set = set_param("mahalanobis_gate_chi2", 30.0)
    refused = set_param("publish_rate_hz", 10.0)
    proc.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=10)

    failures = []
    check = lambda cond, what: cond or failures.append(what)
    check(rc == 0, f"exit code {rc}")
    check(len(got["pose"]) > 300, f"only {len(got['pose'])} poses in ~8 s")
    check(len(got["tf"]) > 300 and len(got["odom"]) > 300, "tf/odometry missing")
    if got["pose"]:
        p = got["pose"][-1]
        check(p.header.frame_id == "scanner_optical_frame", p.header.frame_id)
        check(abs(p.pose.pose.position.x - 0.5) < 0.02, f"x = {p.pose.pose.position.x}")
    if got["odom"]:
        o = got["odom"][-1]
        check(o.child_frame_id == "target", o.child_frame_id)
        check(abs(o.twist.twist.linear.z + 0.1) < 0.02, f"closing speed {o.twist.twist.linear.z}")
    values = {kv.key: kv.value for d in got["diag"][-1:] for s in d.status for kv in s.values}
    check(values.get("rejected.outlier") == "1", f"diagnostics {values}")
    check(values.get("rejected.frame") == "1", f"diagnostics {values}")
    check(values.get("status") == "tracking", f"status {values.get('status')}")
    check(ok_set.successful, f"dynamic set refused: {ok_set.reason}")
    check(not refused.successful and "read-only" in refused.reason, f"read-only set: {refused}")
    for f in failures:
        print("FAIL:", f)
    print("pose_kalman node smoke:", "OK" if not failures else f"{len(failures)} failures",
          {a: len(b) for a, b in got.items()})
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
