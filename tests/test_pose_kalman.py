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
