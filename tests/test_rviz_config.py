"""config/fts_sensing.rviz, the RViz view of the suite, against the suite itself.

Read as RViz reads it (YAML): every display's topic is one the README's topic table lists, with
the message type that display draws, and with the QoS REP-2003 asks of a sensor data consumer
(best effort on SENSOR topics: the latest frame, without making the publisher resend lost
fragments of large images to RViz). Then live: with the five nodes running, an rclpy subscriber with each display's own QoS
receives that display's messages, and TF joins each message's frame to the view's fixed frame.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RVIZ = ROOT / "config" / "fts_sensing.rviz"
NODES = ["scanner_driver", "segmentation", "model_matching", "pose_kalman", "obstacle_avoidance"]

# Display class -> the message type it subscribes to.
DISPLAY_TYPES = {
    "rviz_default_plugins/PointCloud2": "sensor_msgs/PointCloud2",
    "rviz_default_plugins/MarkerArray": "visualization_msgs/MarkerArray",
    "rviz_default_plugins/PoseWithCovariance": "geometry_msgs/PoseWithCovarianceStamped",
    "rviz_default_plugins/Image": "sensor_msgs/Image",
}
# Displays without a topic.
NO_TOPIC = {"rviz_default_plugins/Grid", "rviz_default_plugins/TF"}


def _config():
    import yaml

    return yaml.safe_load(RVIZ.read_text())


def _topic_displays(cfg):
    return [d for d in cfg["Visualization Manager"]["Displays"] if d["Class"] not in NO_TOPIC]


def _topic_table():
    """README topic table: topic -> (message type, QoS preset)."""
    rows = {}
    for line in (ROOT / "README.md").read_text().splitlines():
        m = re.match(r"^\| `(/[^`]+)` \| ([A-Za-z_]+/[A-Za-z0-9_]+)[^|]*\| ([A-Z /]+) \|", line)
        if m:
            rows[m.group(1)] = (m.group(2), m.group(3).strip())
    return rows


def _qos(topic_block):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliability = {"Reliable": ReliabilityPolicy.RELIABLE, "Best Effort": ReliabilityPolicy.BEST_EFFORT}
    durability = {"Volatile": DurabilityPolicy.VOLATILE, "Transient Local": DurabilityPolicy.TRANSIENT_LOCAL}
    return QoSProfile(depth=int(topic_block["Depth"]),
                      history={"Keep Last": HistoryPolicy.KEEP_LAST}[topic_block["History Policy"]],
                      reliability=reliability[topic_block["Reliability Policy"]],
                      durability=durability[topic_block["Durability Policy"]])


def test_every_display_reads_a_listed_topic_of_its_type_with_a_matching_qos():
    cfg = _config()
    table = _topic_table()
    assert len(table) > 20, "the README topic table was not found"
    displays = cfg["Visualization Manager"]["Displays"]
    classes = {d["Class"] for d in displays}
    assert classes <= set(DISPLAY_TYPES) | NO_TOPIC, classes - set(DISPLAY_TYPES) - NO_TOPIC
    names = [d["Name"] for d in displays]
    assert len(set(names)) == len(names), names
    seen = set()
    for d in _topic_displays(cfg):
        t = d["Topic"]
        topic = t["Value"]
        assert topic in table, f"{d['Name']}: {topic} is not in the README's topic table"
        msg_type, preset = table[topic]
        assert msg_type == DISPLAY_TYPES[d["Class"]], (d["Name"], topic, msg_type)
        # REP-2003: sensor data is read best effort (its publishers are reliable, so either matches).
        if preset == "SENSOR":
            assert t["Reliability Policy"] == "Best Effort", (d["Name"], topic)
        assert t["Durability Policy"] == "Volatile", (d["Name"], topic)
        _qos(t)
        seen.add(topic)
    # The suite's display outputs are all in the view.
    for topic in ("/fts/segmentation/cloud", "/fts/segmentation/markers", "/fts/obstacles/markers",
                  "/fts/target/pose", "/fts/segmentation/labels_color", "/fts/scanner/points"):
        assert topic in seen, topic
    # REP-105: the fixed frame is the robot's body, a frame of the suite's TF tree.
    assert cfg["Visualization Manager"]["Global Options"]["Fixed Frame"] == "base_link"


def _tf_parents(probe, timeout):
    """child -> parent of /tf and /tf_static, until `timeout` or both have spoken."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage

    parents = {}

    def add(msg):
        for t in msg.transforms:
            parents[t.child_frame_id] = t.header.frame_id

    static = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subs = [probe.node.create_subscription(TFMessage, "/tf", add, QoSProfile(depth=100)),
            probe.node.create_subscription(TFMessage, "/tf_static", add, static)]
    probe.spin_for(timeout)
    for s in subs:
        probe.node.destroy_subscription(s)
    return parents


def _root(parents, frame):
    seen = set()
    while frame in parents and frame not in seen:
        seen.add(frame)
        frame = parents[frame]
    return frame


def test_every_display_receives_its_messages_from_the_running_suite(ros_node, probe):
    import importlib

    for n in NODES:
        ros_node(n, wait_for=(n, "/fts"), probe=probe, timeout=60)
    cfg = _config()
    fixed = cfg["Visualization Manager"]["Global Options"]["Fixed Frame"]
    frames = {}
    for d in _topic_displays(cfg):
        t = d["Topic"]
        pkg, name = DISPLAY_TYPES[d["Class"]].split("/")
        msg_type = getattr(importlib.import_module(f"{pkg}.msg"), name)
        # Lazy outputs (the segmented cloud) start once the node has discovered this reader.
        (msg,) = probe.collect(t["Value"], msg_type, n=1, qos=_qos(t), timeout=90)
        if name == "MarkerArray":
            frame = next((m.header.frame_id for m in msg.markers if m.header.frame_id), None)
        else:
            frame = msg.header.frame_id
        if frame:
            frames[t["Value"]] = frame
    assert "/fts/segmentation/cloud" in frames and "/fts/target/pose" in frames, frames
    # Every frame these messages are drawn in joins the fixed frame in TF.
    parents = _tf_parents(probe, 3.0)
    root = _root(parents, fixed)
    for topic, frame in frames.items():
        assert _root(parents, frame) == root, (topic, frame, fixed, parents)
