"""model_matching from rclpy: feature-map surfaces that contradict msgs/fts_msgs/msg/Surface.msg are refused
one by one, counted under rejected.surfaces with their reason in rejected.surfaces.last, and the rest of the
map is used."""

from conftest import qos_preset


def _plane(sid: int, normal, d: float, covariance=None):
    from fts_msgs.msg import Surface
    from geometry_msgs.msg import Point, Vector3

    s = Surface()
    s.id = sid
    s.type = Surface.TYPE_PLANE
    s.parameters = [*normal, d]
    s.parameter_covariance = covariance if covariance is not None else \
        [1e-6 if i % 5 == 0 else 0.0 for i in range(16)]
    s.normal = Vector3(x=normal[0], y=normal[1], z=normal[2])
    # On the plane n . p = d, in front of the scanner.
    s.centroid = Point(x=normal[0] * d, y=normal[1] * d, z=normal[2] * d)
    s.area_m2 = 1.0
    s.pixel_count = 400
    s.fit_rms_m = 0.002
    return s


def test_surfaces_inconsistent_with_their_documentation_are_refused_and_named(ros_node, probe):
    """Four planes facing the scanner (normal towards it, -z, at 20 m): one as segmentation publishes it,
    one whose normal field is flipped against its parameters, one with a 3-entry parameter covariance (a
    plane's 4 parameters need 16) and one with -1e6 variances. The last three are refused, each named with
    its reason; the good one is not."""
    from diagnostic_msgs.msg import DiagnosticArray
    from fts_msgs.msg import FeatureMap

    ros_node("model_matching", wait_for=("model_matching", "/fts"), probe=probe, timeout=60)
    pub = probe.node.create_publisher(FeatureMap, "/fts/segmentation/features", qos_preset("state"))
    diagnostics = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, qos_preset("state"))
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 30, "model_matching's features subscription")

    n = (0.0, 0.0, -1.0)
    flipped = _plane(2, n, -20.0)
    flipped.normal.z = 1.0
    m = FeatureMap()
    m.header.frame_id = "scanner_optical_frame"
    m.header.stamp = probe.node.get_clock().now().to_msg()
    m.image_width, m.image_height, m.valid_pixels = 256, 256, 1600
    m.surfaces = [
        _plane(1, n, -20.0),
        flipped,
        _plane(3, n, -20.5, covariance=[-1.0] * 3),
        _plane(4, n, -21.0, covariance=[-1e6 if i % 5 == 0 else 0.0 for i in range(16)]),
    ]

    def values():
        for a in reversed(diagnostics):
            for s in a.status:
                if "model_matching" in s.name:
                    return {kv.key: kv.value for kv in s.values}
        return {}

    def refused():
        pub.publish(m)
        probe.spin_for(0.5)
        return int(values().get("rejected.surfaces", "0")) >= 3

    probe.spin_until(refused, 30, "rejected.surfaces >= 3")
    last = values().get("rejected.surfaces.last", "")
    assert "surface 2: normal" in last and "disagrees with the plane normal" in last, last
    assert "surface 3: parameter_covariance has 3 entries, 4 parameters need 16" in last, last
    assert "surface 4: parameter covariance has a negative variance" in last, last
    assert "surface 1:" not in last, last
