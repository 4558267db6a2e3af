"""rclpy harness for the scanner_driver node (issue 3): images arrive with the right encoding, size,
stamps and frame ids at the configured rate; parameters are visible; bad parameters fail cleanly.

Uses the fixtures of tests/conftest.py. From the repository root:

    . tests/ros_env.sh
    tests/netns_run.sh "$FTS_PYTHON" -m pytest tests/test_scanner_driver.py
"""

import time

from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, PointCloud2

W, H, RATE = 64, 48, 5.0
ARGS = ("--ros-args", "-p", f"width:={W}", "-p", f"height:={H}", "-p", f"frame_rate_hz:={RATE}")


def stamp(m):
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def test_images_encoding_size_frame_and_rate(ros_node, probe):
    ros_node("scanner_driver", *ARGS, wait_for=("scanner_driver", "/fts"), probe=probe)
    t0 = time.monotonic()
    imgs = probe.collect("/fts/scanner/range", Image, n=8, timeout=30)
    wall = time.monotonic() - t0
    for m in imgs:
        assert m.encoding == "32FC1" and (m.width, m.height) == (W, H) and m.step == 4 * W
        assert m.header.frame_id == "scanner_optical_frame"
        assert len(m.data) == 4 * W * H
    s = [stamp(m) for m in imgs]
    d = [b - a for a, b in zip(s, s[1:])]
    assert all(x > 0 for x in d), d
    mean = sum(d) / len(d)
    assert abs(mean - 1.0 / RATE) < 0.1 / RATE, f"stamp interval {mean} s"
    assert wall < 8 / RATE + 10.0
    for topic, enc in [("/fts/scanner/reflectance", "32FC1"), ("/fts/scanner/range_sigma", "32FC1"), ("/fts/sim/labels", "16UC1")]:
        (m,) = probe.collect(topic, Image, n=1, timeout=20)
        assert m.encoding == enc and (m.width, m.height) == (W, H) and m.header.frame_id == "scanner_optical_frame"


def test_sensor_topics_reach_reliable_and_best_effort_subscribers(ros_node, probe):
    """REP-2003: drivers publish sensor data reliable, so that a default (reliable) subscriber,
    as `ros2 topic echo` and RViz make, receives it as well as a SensorData (best-effort) one."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    ros_node("scanner_driver", *ARGS, wait_for=("scanner_driver", "/fts"), probe=probe)
    for rel in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        got = probe.collect("/fts/scanner/range", Image, n=2, timeout=30,
                            qos=QoSProfile(depth=5, reliability=rel))
        assert len(got) == 2 and got[0].encoding == "32FC1", rel
    info = probe.node.get_publishers_info_by_topic("/fts/scanner/range")
    assert [i.qos_profile.reliability for i in info] == [ReliabilityPolicy.RELIABLE]


def test_one_stamp_per_frame_across_topics(ros_node, probe):
    from fts_msgs.msg import ScanInfo

    ros_node("scanner_driver", *ARGS, wait_for=("scanner_driver", "/fts"), probe=probe)
    got = {}
    subs = []
    for topic, ty in [("/fts/scanner/range", Image), ("/fts/scanner/reflectance", Image), ("/fts/scanner/range_sigma", Image),
                      ("/fts/scanner/scan_info", ScanInfo), ("/fts/scanner/points", PointCloud2), ("/fts/sim/target_truth", Odometry)]:
        got[topic] = []
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT)
        subs.append(probe.node.create_subscription(ty, topic, (lambda t: lambda m: got[t].append(m))(topic), qos))

    def common():
        sets = [set(stamp(m) for m in v) for v in got.values()]
        return set.intersection(*sets) if all(sets) else set()

    probe.spin_until(lambda: len(common()) >= 2, 40, "two frames on every topic")
    for s in subs:
        probe.node.destroy_subscription(s)
    info = got["/fts/scanner/scan_info"][-1]
    assert (info.width, info.height) == (W, H)
    assert len(info.column_azimuth_rad) == W and len(info.row_elevation_rad) == H
    assert len(info.row_reference_from_scanner) == H
    assert info.modulation_mode in ("acquisition", "approach", "docking")
    truth = got["/fts/sim/target_truth"][-1]
    assert truth.header.frame_id == "scanner_optical_frame" and truth.child_frame_id == "target_truth"
    assert 1.0 < truth.pose.pose.position.z < 101.0
    pc = got["/fts/scanner/points"][-1]
    assert [f.name for f in pc.fields] == ["x", "y", "z", "reflectance", "range_sigma", "t"]


def test_points_are_built_only_while_subscribed(ros_node, probe):
    """No pipeline node reads scanner/points: without a subscriber the node does not build the
    cloud and counts the frame in /diagnostics; a subscriber gets clouds."""
    from diagnostic_msgs.msg import DiagnosticArray

    ros_node("scanner_driver", *ARGS, wait_for=("scanner_driver", "/fts"), probe=probe)
    arrays = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 10)

    def unsubscribed():
        for arr in reversed(arrays):
            for st in arr.status:
                if "scanner_driver" in st.name:
                    for kv in st.values:
                        if kv.key == "unsubscribed./fts/scanner/points":
                            return int(kv.value)
        return 0

    probe.spin_until(lambda: unsubscribed() >= 2, 30, "unsubscribed./fts/scanner/points >= 2")
    clouds = probe.collect("/fts/scanner/points", PointCloud2, n=2, timeout=30)
    for pc in clouds:
        assert (pc.width, pc.height, pc.point_step) == (W, H, 24)
        assert pc.header.frame_id == "scanner_optical_frame"


def test_parameters_are_declared(ros_node, probe):
    ros_node("scanner_driver", *ARGS, wait_for=("scanner_driver", "/fts"), probe=probe)
    p = probe.get_parameters("/fts/scanner_driver", ["width", "frame_rate_hz", "radiometry.laser_power_w", "modulation.names"])
    assert p["width"] == W and p["frame_rate_hz"] == RATE and p["radiometry.laser_power_w"] == 1.0
    assert list(p["modulation.names"]) == ["acquisition", "approach", "docking"]


def test_bad_parameter_is_one_clear_error(run_node):
    r = run_node("scanner_driver", "--ros-args", "-p", "frame_rate_hz:=-1.0")
    assert r.returncode != 0
    lines = r.error_lines()
    assert len(lines) == 1 and "frame_rate_hz" in lines[0] and "-1" in lines[0], lines


def test_use_sim_time_stamps_start_at_the_clock(ros_node, probe):
    """With use_sim_time the node waits for the first /clock before it starts its frame clock
    (logged once; nothing is published meanwhile), then stamps its frames from that time."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    n = ros_node("scanner_driver", *ARGS, "-p", "use_sim_time:=true",
                 wait_for=("scanner_driver", "/fts"), probe=probe)
    got = []
    probe.node.create_subscription(Image, "/fts/scanner/range", got.append,
                                   QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT))
    probe.spin_until(lambda: "waiting for /clock" in n.output(), 10, "'waiting for /clock' in the log")
    probe.spin_for(2.0)
    assert got == [], f"frames published before any /clock: stamps {[stamp(m) for m in got]}"

    # /clock from 1000 s, advancing with the wall clock at 20 Hz.
    T0 = 1000.0
    clock = probe.publisher("/clock", Clock)
    t_wall0 = time.monotonic()

    def tick():
        c = Clock()
        t = T0 + (time.monotonic() - t_wall0)
        c.clock.sec, c.clock.nanosec = int(t), int((t % 1.0) * 1e9)
        clock.publish(c)

    probe.node.create_timer(0.05, tick)
    probe.spin_until(lambda: len(got) >= 3, 30, "3 range images after /clock started")
    elapsed = time.monotonic() - t_wall0
    s = [stamp(m) for m in got]
    assert all(T0 <= x <= T0 + elapsed + 1.0 for x in s), f"stamps {s}, /clock {T0}..{T0 + elapsed:.1f} s"
    assert n.output().count("waiting for /clock") == 1, n.output()[-2000:]


def test_use_sim_time_frames_follow_the_clock_rate_and_restart_when_it_goes_back(ros_node, probe):
    """With use_sim_time the frame schedule runs on /clock, not on the wall clock: a /clock at a
    quarter of the wall rate gives a quarter of the frames, 1 / frame_rate_hz apart in /clock
    time and never stamped ahead of it. When /clock goes back (a simulation reset) the schedule
    restarts from the new time (clock.jump_back, WARN), instead of waiting for the old time."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    ros_node("scanner_driver", *ARGS, "-p", "use_sim_time:=true",
             wait_for=("scanner_driver", "/fts"), probe=probe)
    got, diags = [], []
    probe.node.create_subscription(Image, "/fts/scanner/range", lambda m: got.append((sim["t"], m)),
                                   QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT))
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    clock = probe.publisher("/clock", Clock)
    SLOW = 0.25
    sim = {"base": 1000.0, "wall0": time.monotonic(), "t": 1000.0}

    def tick():
        t = sim["base"] + SLOW * (time.monotonic() - sim["wall0"])
        sim["t"] = t
        c = Clock()
        c.clock.sec, c.clock.nanosec = int(t), int((t % 1.0) * 1e9)
        clock.publish(c)

    probe.node.create_timer(0.01, tick)
    probe.spin_until(lambda: len(got) >= 5, 40, "5 range images on the slow /clock")
    wall = time.monotonic() - sim["wall0"]
    s = [stamp(m) for _, m in got]
    d = [b - a for a, b in zip(s, s[1:])]
    # Stamps 1 / RATE apart on /clock (the wall schedule gave 4x as many frames, 1 / RATE apart
    # on the wall clock, stamped ahead of /clock).
    assert all(abs(x - 1.0 / RATE) < 0.25 / RATE for x in d), d
    assert all(st <= t_clock + 0.02 for t_clock, st in ((t, stamp(m)) for t, m in got)), \
        [(t, stamp(m)) for t, m in got]
    assert len(got) <= SLOW * wall * RATE + 2, (len(got), wall)

    # Reset the simulation to 100 s.
    n_before = len(got)
    sim["base"], sim["wall0"] = 100.0, time.monotonic()

    def status():
        for arr in reversed(diags):
            for st in arr.status:
                if "scanner_driver" in st.name:
                    return {kv.key: kv.value for kv in st.values}
        return {}

    probe.spin_until(lambda: len(got) >= n_before + 3, 40, "3 range images after /clock went back")
    after = [stamp(m) for _, m in got[n_before:]]
    assert all(100.0 <= x <= 100.0 + SLOW * (time.monotonic() - sim["wall0"]) + 0.02 for x in after), after
    probe.spin_until(lambda: int(status().get("clock.jump_back", 0)) == 1, 10, "clock.jump_back = 1")


def test_use_sim_time_without_clock_still_shuts_down(ros_node, probe):
    n = ros_node("scanner_driver", *ARGS, "-p", "use_sim_time:=true",
                 wait_for=("scanner_driver", "/fts"), probe=probe)
    probe.spin_until(lambda: "waiting for /clock" in n.output(), 10, "'waiting for /clock' in the log")
    t0 = time.monotonic()
    assert n.stop(timeout=5.0) == 0
    assert time.monotonic() - t0 < 5.0


def test_imu_clock_jump_restarts_the_track_and_a_stopped_imu_is_held(ros_node, probe):
    """attitude_source imu: one Imu stamped 1e6 s ahead does not lock out the later samples (the
    track restarts: imu.track_reset); when the Imu stops, base_link's attitude is held, not
    extrapolated, and the frames are counted as imu.stale with the status at WARN."""
    import math

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import Imu
    from tf2_msgs.msg import TFMessage

    ros_node("scanner_driver", *ARGS, "-p", "attitude_source:=imu",
             wait_for=("scanner_driver", "/fts"), probe=probe)
    diags, yaws = [], []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)

    def on_tf(m):
        for t in m.transforms:
            if t.child_frame_id == "base_link":
                q = t.transform.rotation
                yaws.append((time.monotonic(), 2.0 * math.atan2(q.z, q.w)))

    probe.node.create_subscription(TFMessage, "/tf", on_tf, 50)
    imu = probe.publisher("/fts/platform/imu", Imu)
    rate = 0.2
    sent = {"n": 0, "stop": False}
    t_wall0 = time.time()

    def send(t, yaw):
        m = Imu()
        m.header.stamp.sec, m.header.stamp.nanosec = int(t), int((t % 1.0) * 1e9)
        m.orientation.z, m.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        m.angular_velocity.z = rate
        imu.publish(m)

    def tick():
        if sent["stop"]:
            return
        t = time.time()
        send(t, rate * (t - t_wall0))
        sent["n"] += 1
        if sent["n"] == 25:
            send(t + 1e6, 0.0)

    probe.node.create_timer(0.02, tick)

    def status():
        for arr in reversed(diags):
            for st in arr.status:
                if "scanner_driver" in st.name:
                    return st, {kv.key: kv.value for kv in st.values}
        return None, {}

    probe.spin_until(lambda: int(status()[1].get("received.imu", 0)) >= 80, 30, "80 Imu samples received")
    st, v = status()
    assert int(v.get("imu.track_reset", 0)) == 1, v
    assert int(v.get("rejected.imu.invalid", 0)) == 0, v
    assert int(v.get("imu.stale", 0)) == 0, v
    sent["stop"] = True
    probe.spin_until(lambda: int(status()[1].get("imu.stale", 0)) >= 3, 20, "imu.stale >= 3")
    st, v = status()
    assert st.level == DiagnosticStatus.WARN and "imu.stale" in st.message, (st.level, st.message)
    # Held: base_link's yaw no longer changes from frame to frame (0.2 rad/s would add 0.04 rad).
    t_stop = time.monotonic()
    probe.spin_until(lambda: sum(1 for t, _ in yaws if t > t_stop) >= 5, 20, "5 TF frames after the stop")
    after = [y for t, y in yaws if t > t_stop]
    assert max(after) - min(after) < 1e-6, after


def test_a_scenario_that_cannot_load_is_one_error_line_before_dds(run_node, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [ {model: no_such_model} ]\n")
    for value, named in [("/no/such/scenario.yaml", "scenario_file = /no/such/scenario.yaml"),
                         (str(bad), f"scenario_file = {bad}")]:
        run_node("scanner_driver", "--ros-args", "-p", f"scenario_file:={value}").assert_one_error_before_dds(named)
