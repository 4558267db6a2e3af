"""The launch scripts as a user starts them from a shell: option errors, --help, and a node set
that starts with relative and spaced paths and stops on SIGTERM without leaving a process.

The scripts run the binaries the harness built (`--profile debug --no-build`, or release under
FTS_CARGO_PROFILE=release) in the test's own ROS domain.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SCRIPTS = REPO / "launch_scripts"
PROFILE = os.environ.get("FTS_CARGO_PROFILE", "debug")


def _run(script: str, *args: str, env=None, cwd=None, timeout=30) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPTS / script), *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=timeout)


@pytest.mark.parametrize("args, message", [
    (["--ns", "--no-build"], "--ns needs a namespace, not '--no-build'"),
    (["--domain"], "--domain needs a domain id"),
    (["--duration"], "--duration needs seconds"),
    (["--duration", "x"], "--duration must be seconds, not 'x'"),
    (["--domain", "08x"], "is not a domain id"),
    (["--domain", "233"], "is not a domain id"),
    (["--bogus"], "unknown option '--bogus'"),
    (["--ns", "robot1"], "--ns must be an absolute namespace (start with '/'), not 'robot1'"),
    (["--params", "no/such/file.yaml"], "params file 'no/such/file.yaml' not found"),
])
def test_bad_options_are_one_error_line_with_status_2(args, message):
    r = _run("obstacle.sh", *args)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.strip() == f"obstacle.sh: error: {message}" or message in r.stderr, r.stderr
    assert "line " not in r.stderr, f"a raw bash error: {r.stderr}"


def test_demo_report_option_needs_a_value():
    r = _run("demo.sh", "--report")
    assert r.returncode == 2
    assert "demo.sh: error: --report needs a folder" in r.stderr


@pytest.mark.parametrize("script", ["obstacle.sh", "sensing_suite.sh", "perception.sh", "demo.sh"])
def test_help_lists_the_options_and_exits_0(script):
    r = _run(script, "--help")
    assert r.returncode == 0, r.stderr
    for opt in ["--ns", "--domain", "--params", "--scenario", "--duration", "--no-build"]:
        assert opt in r.stdout, (opt, r.stdout)
    assert "fts_launch" not in r.stdout and "A script sets" not in r.stdout
    if script == "demo.sh":
        assert "--report" in r.stdout and "default 120 s" in r.stdout


def test_node_sh_help_exits_0_and_no_node_is_an_error():
    assert _run("node.sh", "--help").returncode == 0
    r = _run("node.sh")
    assert r.returncode == 2 and "usage:" in r.stderr


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for the user (nobody but its parent can reap it).
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_set_starts_with_relative_and_spaced_paths_and_stops_on_sigterm(ros_domain, probe, tmp_path):
    # A scenario in a folder whose name has a space (its models beside it, as in config/), and a
    # params file and log folder given relative to the caller's directory.
    scen_dir = tmp_path / "my scenarios" / "scenarios"
    scen_dir.mkdir(parents=True)
    shutil.copy(REPO / "config" / "scenarios" / "docking_demo.yaml", scen_dir / "sc.yaml")
    (tmp_path / "my scenarios" / "models").symlink_to(REPO / "config" / "models")
    (tmp_path / "extra.yaml").write_text("scanner_driver:\n  ros__parameters:\n    width: 64\n    height: 48\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.Popen(
        ["bash", str(SCRIPTS / "obstacle.sh"), "--profile", PROFILE, "--no-build", "--params", "extra.yaml",
         "--scenario", "my scenarios/scenarios/sc.yaml", "--logs", "logs here"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        probe.spin_until(lambda: {"/fts/scanner_driver", "/fts/obstacle_avoidance"} <= set(probe.node_names()),
                         60, "both nodes of obstacle.sh in the graph")
        # The relative params file reached scanner_driver: its range images are 64 x 48.
        from sensor_msgs.msg import Image
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        imgs = []
        probe.node.create_subscription(Image, "/fts/scanner/range", imgs.append,
                                       QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
        probe.spin_until(lambda: imgs, 60, "a range image from the script's scanner_driver")
        assert (imgs[0].width, imgs[0].height) == (64, 48)
        assert proc.poll() is None, "the set stopped by itself"
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        assert time.monotonic() - t0 < 15, "SIGTERM took too long"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, out
    assert "stopping the set: interrupted (SIGTERM)" in out, out
    pids = [int(p) for p in re.findall(r"started \w+ \(pid (\d+)", out)]
    assert len(pids) == 2, out
    assert not [p for p in pids if _alive(p)], f"nodes left running: {pids}\n{out}"
    logs = tmp_path / "logs here"
    assert (logs / "scanner_driver.log").is_file() and (logs / "obstacle_avoidance.log").is_file()
