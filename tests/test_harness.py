"""The harness itself: loopback confinement, the Fast DDS large-image profile, the localhost
fallback, domain ids. These guard the assumptions every node test relies on."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from conftest import REPO_DIR, TESTS_DIR, isolation

PY = sys.executable


def _rclpy_subprocess(code: str, env: dict[str, str], timeout: float = 60.0) -> dict:
    """Run rclpy code in a fresh process (Fast DDS reads its XML profile and discovery range
    once per process); the code prints one JSON line as its result."""
    r = subprocess.run([PY, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                       env=env, timeout=timeout, cwd=REPO_DIR)
    assert r.returncode == 0, f"probe process failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])


SOCKETS = """
    import json, os, subprocess, time, rclpy
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("socket_probe")
    time.sleep(0.3)
    out = subprocess.run(["ss", "-uampnH"], capture_output=True, text=True).stdout.splitlines()
    me = f"pid={os.getpid()},"
    rb = []
    for i, line in enumerate(out):
        if me in line and i + 1 < len(out) and "skmem:" in out[i + 1]:
            mem = out[i + 1].split("skmem:(")[1].rstrip(")").split(",")
            rb.append(int([m for m in mem if m.startswith("rb")][0][2:]))
    node.destroy_node(); rclpy.shutdown()
    print(json.dumps({"rb": rb}))
"""


def test_netns_holds_only_loopback(loopback_only):
    if loopback_only != "netns":
        pytest.skip("running in the localhost fallback, not in a network namespace")
    links = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True).stdout
    assert [line.split(":")[1].strip() for line in links.splitlines()] == ["lo"]
    assert "MULTICAST" in links and "UP" in links
    routes = subprocess.run(["ip", "route", "show"], capture_output=True, text=True).stdout
    assert "224.0.0.0/4 dev lo" in routes


def test_large_image_profile_sets_4mib_socket_buffers(loopback_only, ros_domain):
    """tests/fastdds_large_images.xml gives Fast DDS's receive sockets 4 MiB (the kernel reports
    twice the requested size), against ~208 KiB without it."""
    if subprocess.run(["ss", "-V"], capture_output=True).returncode != 0:
        pytest.skip("ss (iproute2) not available")
    base = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    base.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    with_profile = _rclpy_subprocess(SOCKETS, dict(base, FASTDDS_DEFAULT_PROFILES_FILE=str(TESTS_DIR / "fastdds_large_images.xml")))
    without = _rclpy_subprocess(SOCKETS, {k: v for k, v in base.items() if k != "FASTDDS_DEFAULT_PROFILES_FILE"})
    assert with_profile["rb"] and without["rb"]
    assert max(with_profile["rb"]) >= 2 * 4 * 1024 * 1024, with_profile
    assert max(without["rb"]) < 4 * 1024 * 1024, without
    # rmem_max caps what the profile can get: document the requirement if this fails.
    with open("/proc/sys/net/core/rmem_max") as f:
        assert int(f.read()) >= 4 * 1024 * 1024


LOCALHOST_PROBE = """
    import json, os, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import PoseStamped
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("localhost_probe")
    got = []
    node.create_subscription(PoseStamped, "/fts/demo/pose", got.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    end = time.monotonic() + 30
    names = []
    while time.monotonic() < end and not (got and "/fts/demo_node" in names):
        rclpy.spin_once(node, timeout_sec=0.1)
        names = [ns.rstrip("/") + "/" + n for n, ns in node.get_node_names_and_namespaces()]
    print(json.dumps({"nodes": names, "x": got[0].pose.position.x if got else None}))
"""


def test_localhost_fallback_discovers_rust_node(loopback_only, ros_domain, ros_node):
    """The fallback used where no namespace can be made (Fast DDS LOCALHOST discovery + the
    127.0.0.1 XML profile, RustDDS FTS_DDS_LOCALHOST_ONLY=1) still finds our node and its data.
    Run inside the namespace here, so even a wrong restriction cannot leave loopback."""
    if loopback_only != "netns":
        pytest.skip("only checked inside a private network namespace")
    fallback = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "FTS_DDS_LOCALHOST_ONLY": "1",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(TESTS_DIR / "fastdds_localhost.xml"),
    }
    ros_node("demo_node", example=True, env=fallback)
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), **fallback)
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    result = _rclpy_subprocess(LOCALHOST_PROBE, env)
    assert "/fts/demo_node" in result["nodes"], result
    assert result["x"] == 1.0, result


def test_netns_run_falls_back_to_localhost_env(tmp_path):
    """Without unshare, netns_run.sh restricts both DDS stacks to 127.0.0.1 (checked with `env`
    as the command: nothing here opens DDS)."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    for tool in ["bash", "dirname", "env", "cat"]:
        path = subprocess.run(["bash", "-c", f"command -v {tool}"], capture_output=True, text=True).stdout.strip()
        os.symlink(path, bindir / tool)
    env = {"PATH": str(bindir), "HOME": os.environ.get("HOME", "/")}
    r = subprocess.run([str(bindir / "bash"), str(TESTS_DIR / "netns_run.sh"), "env"],
                       capture_output=True, text=True, env=env, timeout=30)
    assert r.returncode == 0, r.stderr
    got = dict(line.split("=", 1) for line in r.stdout.splitlines() if "=" in line)
    assert got["FTS_NET_ISOLATION"] == "localhost"
    assert got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert got["FTS_DDS_LOCALHOST_ONLY"] == "1"
    assert got["FASTDDS_DEFAULT_PROFILES_FILE"].endswith("tests/fastdds_localhost.xml")
    assert "warning" in r.stderr and "127.0.0.1" in r.stderr


def test_netns_run_without_command_is_an_error():
    r = subprocess.run(["bash", str(TESTS_DIR / "netns_run.sh")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "no command" in r.stderr


def test_domain_id_fixture_avoids_shared_domains(ros_domain):
    """Other processes on a shared host use 0 and 42; Fast DDS allows at most 232."""
    assert 100 <= ros_domain <= 232 and ros_domain not in (0, 42)


def test_isolation_is_detected():
    assert isolation() in ("netns", "localhost")
