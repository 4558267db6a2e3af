"""What a ROS 2 user sees of an fts_node-based node, checked from rclpy.

The subject is the runtime's placeholder, `cargo run -p fts_node --example demo_node`:
PoseStamped on `demo/pose` (STATE QoS) at `rate_hz` with the position from its parameters, an
echo `demo/echo_in` -> `demo/echo_out` (z + 1), parameters rate_hz (read-only), frame_id,
position.{x,y,z} (position.x dynamic), tags. The per-node test files follow the same pattern
with the real binaries.
"""

from __future__ import annotations

import signal
import statistics

import pytest
from geometry_msgs.msg import PoseStamped

from conftest import qos_preset

DEMO = "demo_node"
FQ = "/fts/demo_node"


@pytest.fixture
def demo(ros_node, probe):
    """Start demo_node with extra arguments and wait until rclpy sees it at (name, ns)."""

    def start(*args, name="demo_node", ns="/fts", env=None):
        return ros_node(DEMO, *args, example=True, wait_for=(name, ns), probe=probe, env=env)

    return start


# ------------------------------------------------------------------ graph


def test_node_appears_with_default_name_and_namespace(demo, probe):
    demo()
    assert FQ in probe.node_names()


def test_topics_and_types(demo, probe):
    demo()
    probe.wait_for_topic("/fts/demo/pose", "geometry_msgs/msg/PoseStamped")
    probe.wait_for_topic("/fts/demo/echo_out", "geometry_msgs/msg/PoseStamped")
    probe.wait_for_topic("/fts/demo/echo_in", "geometry_msgs/msg/PoseStamped", publisher=False)
    probe.wait_for_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    topics = probe.topics()
    assert topics["/fts/demo/pose"] == ["geometry_msgs/msg/PoseStamped"]
    # The node's own endpoints, as `ros2 node info` lists them.
    pubs = dict(probe.node.get_publisher_names_and_types_by_node("demo_node", "/fts"))
    assert pubs.get("/fts/demo/pose") == ["geometry_msgs/msg/PoseStamped"]
    subs = dict(probe.node.get_subscriber_names_and_types_by_node("demo_node", "/fts"))
    assert subs.get("/fts/demo/echo_in") == ["geometry_msgs/msg/PoseStamped"]


def test_pose_publisher_qos_is_state_preset(demo, probe):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    demo()
    probe.wait_for_topic("/fts/demo/pose", "geometry_msgs/msg/PoseStamped")
    infos = probe.node.get_publishers_info_by_topic("/fts/demo/pose")
    assert len(infos) == 1
    qos = infos[0].qos_profile
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.VOLATILE
    assert infos[0].node_name == "demo_node" and infos[0].node_namespace == "/fts"


def test_qos_override_parameter(demo, probe):
    from rclpy.qos import ReliabilityPolicy

    demo("--ros-args", "-p", "qos_overrides./fts/demo/pose.publisher.reliability:=best_effort")
    probe.wait_for_topic("/fts/demo/pose", "geometry_msgs/msg/PoseStamped")
    (info,) = probe.node.get_publishers_info_by_topic("/fts/demo/pose")
    assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    # A best-effort subscriber still gets the data.
    assert len(probe.collect("/fts/demo/pose", PoseStamped, n=2)) == 2


# ------------------------------------------------------------------ messages


def test_pose_values_and_stamps(demo, probe):
    demo()
    msgs = probe.collect("/fts/demo/pose", PoseStamped, n=6)
    for m in msgs:
        assert m.header.frame_id == "scanner_optical_frame"
        p, q = m.pose.position, m.pose.orientation
        assert (p.x, p.y, p.z) == (1.0, -2.0, 3.5)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), stamps
    # 10 Hz default: stamp spacing (node clock, not test timing) near 0.1 s.
    assert 0.05 < statistics.median(b - a for a, b in zip(stamps, stamps[1:])) < 0.2


@pytest.mark.parametrize("preset", ["state", "sensor"])
def test_state_and_sensor_subscribers_receive(demo, probe, preset):
    """A STATE (reliable) publisher serves reliable and best-effort subscribers alike."""
    demo()
    got = probe.collect("/fts/demo/pose", PoseStamped, n=3, qos=qos_preset(preset))
    assert len(got) == 3


def test_echo_round_trip_through_rust(demo, probe):
    """rclpy -> RustDDS -> rclpy: every field survives, the node adds 1 to z."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    demo()
    probe.wait_for_topic("/fts/demo/echo_in", publisher=False)
    pub = probe.publisher("/fts/demo/echo_in", PoseStamped)
    got = []
    sub = probe.node.create_subscription(PoseStamped, "/fts/demo/echo_out", got.append,
                                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = PoseStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = -5, 999999999
    msg.header.frame_id = "célèste_frame→ω"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = -0.0, 1e-300, -7.25
    msg.pose.orientation.x, msg.pose.orientation.w = 0.6, 0.8
    probe.spin_until(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 20,
                     "echo endpoints matched")

    def sent_and_got():
        if not got:
            pub.publish(msg)
            probe.spin_for(0.2)
        return got

    probe.spin_until(sent_and_got, 20, "echo on /fts/demo/echo_out")
    e = got[0]
    assert e.header.frame_id == "célèste_frame→ω"
    assert (e.header.stamp.sec, e.header.stamp.nanosec) == (-5, 999999999)
    assert str(e.pose.position.x) == "-0.0" and e.pose.position.y == 1e-300
    assert e.pose.position.z == -6.25
    assert (e.pose.orientation.x, e.pose.orientation.y, e.pose.orientation.z, e.pose.orientation.w) == (0.6, 0.0, 0.0, 0.8)


def test_diagnostics_published(demo, probe):
    from diagnostic_msgs.msg import DiagnosticArray

    demo()
    arrays = probe.collect("/diagnostics", DiagnosticArray, n=1, timeout=20)
    names = [s.name for a in arrays for s in a.status]
    assert any("demo_node" in n for n in names), names


# ------------------------------------------------------------------ command line


def test_node_and_namespace_remap(demo, probe):
    demo("--ros-args", "-r", "__node:=renamed", "-r", "__ns:=/y", name="renamed", ns="/y")
    probe.wait_for_topic("/y/demo/pose", "geometry_msgs/msg/PoseStamped")
    assert "/fts/demo_node" not in probe.node_names()
    assert "/fts/demo/pose" not in probe.topics()
    assert probe.list_parameters("/y/renamed")


def test_name_rules_for_another_node_leave_this_one(demo, probe):
    """As rcl: `-r other:__node:=x` and `-r other:__ns:=/y` are rules for the node named other
    (the launch scripts pass one command line to every node)."""
    demo("--ros-args", "-r", "other_node:__node:=hijacked", "-r", "other_node:__ns:=/hijacked_ns",
         "-r", "demo_node:__ns:=/mine", ns="/mine")
    probe.wait_for_topic("/mine/demo/pose", "geometry_msgs/msg/PoseStamped")
    assert "/mine/demo_node" in probe.node_names()
    assert not [n for n in probe.node_names() if "hijacked" in n]


def test_topic_remap(demo, probe):
    demo("--ros-args", "-r", "demo/pose:=/elsewhere/pose", "-r", "/fts/demo/echo_out:=echoed")
    probe.wait_for_topic("/elsewhere/pose", "geometry_msgs/msg/PoseStamped")
    probe.wait_for_topic("/fts/echoed", "geometry_msgs/msg/PoseStamped")
    topics = probe.topics()
    assert "/fts/demo/pose" not in topics and "/fts/demo/echo_out" not in topics
    (m,) = probe.collect("/elsewhere/pose", PoseStamped, n=1)
    assert m.pose.position.z == 3.5


def test_parameter_overrides_reach_the_messages(demo, probe, tmp_path):
    params = tmp_path / "demo.yaml"
    params.write_text(
        "/**:\n"
        "  ros__parameters:\n"
        "    frame_id: from_wildcard\n"
        "    position:\n"
        "      y: 20.5\n"
        "demo_node:\n"
        "  ros__parameters:\n"
        "    position:\n"
        "      z: -1.5\n"
        "    tags: [a, b]\n"
    )
    demo("--ros-args", "--params-file", str(params), "-p", "position.x:=0.25", "-p", "rate_hz:=20.0")
    (m,) = probe.collect("/fts/demo/pose", PoseStamped, n=1)
    assert m.header.frame_id == "from_wildcard"
    assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (0.25, 20.5, -1.5)
    values = probe.get_parameters(FQ, ["rate_hz", "tags", "frame_id"])
    assert values == {"rate_hz": 20.0, "tags": ["a", "b"], "frame_id": "from_wildcard"}


@pytest.mark.parametrize("order,expected", [("file-then-p", 9.0), ("p-then-file", -1.5)])
def test_later_override_wins_like_rcl(demo, probe, tmp_path, order, expected):
    """rcl applies --params-file and -p in command-line order: the later one wins."""
    f = tmp_path / "z.yaml"
    f.write_text("demo_node:\n  ros__parameters:\n    position:\n      z: -1.5\n")
    file_args, p_args = ["--params-file", str(f)], ["-p", "position.z:=9.0"]
    args = file_args + p_args if order == "file-then-p" else p_args + file_args
    demo("--ros-args", *args)
    (m,) = probe.collect("/fts/demo/pose", PoseStamped, n=1)
    assert m.pose.position.z == expected


def test_params_file_keyed_by_fully_qualified_name(demo, probe, tmp_path):
    params = tmp_path / "fq.yaml"
    params.write_text("/fts/demo_node:\n  ros__parameters:\n    frame_id: fq_frame\n"
                      "other_node:\n  ros__parameters:\n    frame_id: not_me\n")
    demo("--ros-args", "--params-file", str(params))
    (m,) = probe.collect("/fts/demo/pose", PoseStamped, n=1)
    assert m.header.frame_id == "fq_frame"


def test_log_level_filters_rosout(demo, probe):
    """--log-level warn: the node's INFO lines (seen on /rosout by default, test above) are gone."""
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    logs = []
    probe.node.create_subscription(Log, "/rosout", logs.append,
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
    demo("--ros-args", "--log-level", "warn")
    probe.collect("/fts/demo/pose", PoseStamped, n=3)
    probe.spin_for(1.0)
    infos = [m.msg for m in logs if m.name == "demo_node" and m.level < Log.WARN]
    assert infos == []


def test_log_level_of_another_logger_leaves_the_node_at_info(demo, probe):
    """As rcl: --log-level NAME:=LEVEL sets that logger only (here RustDDS's), and
    --log-level demo_node:=warn the node's own."""
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    logs = []
    probe.node.create_subscription(Log, "/rosout", logs.append,
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
    demo("--ros-args", "--log-level", "rustdds:=warn")
    probe.spin_until(lambda: [m for m in logs if m.name == "demo_node" and m.level == Log.INFO], 10,
                     "an INFO line of demo_node on /rosout")


def test_use_sim_time_stamps_follow_clock(demo, probe):
    from rosgraph_msgs.msg import Clock

    demo("--ros-args", "-p", "use_sim_time:=true")
    clock = probe.publisher("/clock", Clock)
    sim = Clock()
    sim.clock.sec, sim.clock.nanosec = 1234, 500000000

    def stamped_from_clock():
        clock.publish(sim)
        return [m for m in probe.collect("/fts/demo/pose", PoseStamped, n=1)
                if (m.header.stamp.sec, m.header.stamp.nanosec) == (1234, 500000000)]

    probe.spin_until(stamped_from_clock, 15, "a pose stamped with the /clock time 1234.5 s")


def test_use_sim_time_is_read_only_at_run_time(demo, probe):
    """use_sim_time is chosen at start-up: a run-time set is refused as read-only, with a reason,
    and the node keeps the system clock (ros2 param get shows the clock it really uses)."""
    import time

    from rosgraph_msgs.msg import Clock

    demo()
    clock = probe.publisher("/clock", Clock)
    sim = Clock()
    sim.clock.sec, sim.clock.nanosec = 1234, 500000000

    def stamps():
        return [m.header.stamp.sec for m in probe.collect("/fts/demo/pose", PoseStamped, n=1)]

    assert all(abs(s - time.time()) < 60 for s in stamps()), "system time before the set"
    ((ok, reason),) = probe.set_parameters(FQ, {"use_sim_time": True}).values()
    assert not ok and "read-only" in reason and "-p use_sim_time:=" in reason, reason
    assert probe.get_parameters(FQ, ["use_sim_time"]) == {"use_sim_time": False}
    (d,) = probe.describe_parameters(FQ, ["use_sim_time"])
    assert d.read_only
    for _ in range(3):
        clock.publish(sim)
        assert all(abs(s - time.time()) < 60 for s in stamps()), "still the system clock"


# ------------------------------------------------------------------ parameter services


def test_parameters_listed_and_typed(demo, probe):
    demo()
    names = probe.list_parameters(FQ)
    for n in ["rate_hz", "frame_id", "position.x", "position.y", "position.z", "tags"]:
        assert n in names, names
    values = probe.get_parameters(FQ, ["rate_hz", "frame_id", "position.x", "position.y", "position.z", "tags"])
    assert values == {"rate_hz": 10.0, "frame_id": "scanner_optical_frame", "position.x": 1.0,
                      "position.y": -2.0, "position.z": 3.5, "tags": ["demo"]}
    assert probe.get_parameters(FQ, ["no_such_parameter"]) == {"no_such_parameter": None}
    # Prefix listing, as `ros2 param list` uses it for nested names.
    assert probe.list_parameters(FQ, prefixes=["position"]) == ["position.x", "position.y", "position.z"]


def test_parameter_descriptors_have_the_right_types(demo, probe):
    from rcl_interfaces.msg import ParameterType as T

    demo()
    d = {x.name: x for x in probe.describe_parameters(FQ, ["rate_hz", "frame_id", "position.x", "tags"])}
    assert {n: x.type for n, x in d.items()} == {
        "rate_hz": T.PARAMETER_DOUBLE,
        "frame_id": T.PARAMETER_STRING,
        "position.x": T.PARAMETER_DOUBLE,
        "tags": T.PARAMETER_STRING_ARRAY,
    }
    # The description is the field's doc comment; read-only unless the node changes it at run time.
    assert d["rate_hz"].description == "Publication rate [Hz], in (0, 1000]. Read-only."
    assert d["position.x"].description.startswith("East")
    assert {n: x.read_only for n, x in d.items()} == {
        "rate_hz": True, "frame_id": True, "position.x": False, "tags": True}
    # An unknown name: no descriptors (rclpy answers so too).
    assert list(probe.describe_parameters(FQ, ["rate_hz", "no_such_parameter"])) == []


def test_list_parameters_gives_rcl_prefixes_and_depth(demo, probe):
    from rcl_interfaces.srv import ListParameters

    demo()

    def listed(prefixes, depth):
        r = probe.call(ListParameters, f"{FQ}/list_parameters",
                       ListParameters.Request(prefixes=prefixes, depth=depth)).result
        return sorted(r.names), sorted(r.prefixes)

    names, prefixes = listed([], 0)
    assert "position.x" in names and "rate_hz" in names and "position" in prefixes, (names, prefixes)
    names, prefixes = listed([], 1)
    assert "rate_hz" in names and not [n for n in names if "." in n], names
    assert listed(["position"], 1) == (["position.x", "position.y", "position.z"], [])


def test_rosout_carries_the_node_log(demo, probe):
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    logs = []
    probe.node.create_subscription(Log, "/rosout", logs.append,
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
    node = demo()
    probe.spin_until(lambda: [m for m in logs if m.name == "demo_node" and m.level == Log.INFO and m.msg],
                     10, "an INFO line of demo_node on /rosout")
    # Each line once on stderr (ros2-client echoes /rosout records as its own tracing events).
    out = node.output()
    assert out.count("up on ROS domain") == 1 and "[rosout]" not in out, out


def test_dynamic_parameter_set_changes_output(demo, probe):
    demo()
    ((ok, reason),) = probe.set_parameters(FQ, {"position.x": 42.5}).values()
    assert ok, reason
    assert probe.get_parameters(FQ, ["position.x"]) == {"position.x": 42.5}

    def new_value_seen():
        return [m for m in probe.collect("/fts/demo/pose", PoseStamped, n=1) if m.pose.position.x == 42.5]

    probe.spin_until(new_value_seen, 10, "a pose with position.x = 42.5")


def test_parameter_events_announce_a_change(demo, probe):
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    demo()
    events = []
    probe.node.create_subscription(ParameterEvent, "/parameter_events", events.append,
                                   QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    probe.spin_for(0.5)
    probe.set_parameters(FQ, {"position.x": -3.0})

    def changed():
        return [e for e in events if e.node == FQ and any(p.name == "position.x" for p in e.changed_parameters)]

    (ev, *_) = probe.spin_until(changed, 10, "/parameter_events for position.x")
    (p,) = [p for p in ev.changed_parameters if p.name == "position.x"]
    assert p.value.double_value == -3.0


@pytest.mark.parametrize(
    "name,value,why",
    [
        ("rate_hz", 5.0, "read-only"),
        ("position.x", float("nan"), "out of range"),
        ("position.x", "not a number", "type change"),
        ("no_such_parameter", 1, "undeclared"),
    ],
)
def test_refused_sets_give_a_reason(demo, probe, name, value, why):
    demo()
    before = probe.get_parameters(FQ, ["rate_hz", "position.x"])
    ((ok, reason),) = probe.set_parameters(FQ, {name: value}).values()
    assert not ok, f"setting {name} ({why}) must be refused"
    assert reason.strip(), f"refusing {name} ({why}) must give a reason"
    assert probe.get_parameters(FQ, ["rate_hz", "position.x"]) == before


# ------------------------------------------------------------------ bad input: one line, non-zero


@pytest.mark.parametrize(
    "args,mentions",
    [
        (["--ros-args", "-p", "rate_hz:=-5.0"], "rate_hz"),
        (["--ros-args", "-p", "rate_hz:=2000.0"], "rate_hz"),
        (["--ros-args", "-p", "rate_hz:=fast"], "rate_hz"),
        (["--ros-args", "-p", "no_such_parameter:=1"], "no_such_parameter"),
        (["--ros-args", "-p", "frame_id:="], "frame_id"),
        (["--ros-args", "-p", "missing_separator"], "missing_separator"),
        (["--ros-args", "-r", "__node:=bad-name"], "bad-name"),
        (["--ros-args", "-r", "__ns:=/bad ns"], "bad ns"),
        (["--ros-args", "--params-file", "/nonexistent/params.yaml"], "/nonexistent/params.yaml"),
        (["--ros-args", "--params-file"], "--params-file"),
        (["--ros-args", "--log-level", "chatty"], "chatty"),
        (["--ros-args", "--no-such-flag"], "--no-such-flag"),
        (["--no-such-flag"], "--no-such-flag"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else v,
)
def test_bad_command_line_is_one_clear_error(run_node, args, mentions):
    r = run_node(DEMO, *args, example=True)
    assert r.returncode != 0, f"{args}: exit 0\n{r.stderr}"
    lines = r.error_lines()
    assert len(lines) == 1, f"{args}: expected one error line, got:\n{r.stderr}"
    assert "error" in lines[0].lower() and mentions in lines[0], lines[0]


@pytest.mark.parametrize(
    "content,mentions",
    [
        ("demo_node:\n  ros__parameters:\n    rate_hz: [1, 2\n", "params"),  # broken YAML
        ("demo_node:\n  ros__parameters:\n    rate_hz: -1.0\n", "rate_hz"),  # out of range
        ("demo_node:\n  ros__parameters:\n    rate_hz: fast\n", "rate_hz"),  # wrong type
        ("demo_node:\n  ros__parameters:\n    bogus: 1\n", "bogus"),  # unknown
        ("demo_node:\n  rate_hz: 1.0\n", "ros__parameters"),  # not the ROS shape
        ("- just\n- a list\n", "params"),
    ],
    ids=["broken-yaml", "out-of-range", "wrong-type", "unknown", "no-ros__parameters", "not-a-map"],
)
def test_bad_params_file_is_one_clear_error(run_node, tmp_path, content, mentions):
    f = tmp_path / "params.yaml"
    f.write_text(content)
    r = run_node(DEMO, "--ros-args", "--params-file", str(f), example=True)
    assert r.returncode != 0, r.stderr
    lines = r.error_lines()
    assert len(lines) == 1, f"expected one error line, got:\n{r.stderr}"
    assert "error" in lines[0].lower() and mentions in lines[0], lines[0]


def test_bad_domain_id_is_one_clear_error(run_node):
    r = run_node(DEMO, example=True, env={"ROS_DOMAIN_ID": "300"})
    assert r.returncode != 0
    lines = r.error_lines()
    assert len(lines) == 1 and "ROS_DOMAIN_ID" in lines[0], r.stderr


def test_help_exits_zero(run_node):
    r = run_node(DEMO, "--help", example=True)
    assert r.returncode == 0
    assert "--ros-args" in r.stdout + r.stderr


# ------------------------------------------------------------------ shutdown


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_clean_shutdown_leaves_the_graph(demo, probe, sig):
    n = demo()
    probe.wait_for_topic("/fts/demo/pose", "geometry_msgs/msg/PoseStamped")
    assert n.stop(sig) == 0, n.output()[-2000:]
    # The node announced its departure (ros2-client publishes the participant's node list without
    # it before the participant is dropped): rclpy drops the node well before lease expiry.
    probe.spin_until(lambda: FQ not in probe.node_names(), 5, "demo_node to leave the node list")


@pytest.mark.xfail(strict=True, reason="known RustDDS/Fast DDS limitation: Fast DDS keeps a RustDDS "
                   "participant's endpoints until its lease expires (~60 s) after a clean exit; the node "
                   "itself leaves the graph at once (test_clean_shutdown_leaves_the_graph)")
def test_clean_shutdown_removes_endpoints_at_once(demo, probe):
    n = demo()
    probe.wait_for_topic("/fts/demo/pose", "geometry_msgs/msg/PoseStamped")
    assert n.stop(signal.SIGINT) == 0, n.output()[-2000:]
    probe.spin_until(lambda: probe.node.count_publishers("/fts/demo/pose") == 0, 5, "demo_node's publishers to go")
