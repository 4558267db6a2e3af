"""model_matching from rclpy: feature-map surfaces (vertices) that contradict msgs/fts_msgs/msg/Surface.msg
(Vertex.msg) are refused one by one, counted under rejected.surfaces (rejected.vertices) with their reason in
rejected.surfaces.last (rejected.vertices.last), and the rest of the map is used; a map whose image size
(FeatureMap.msg) cannot hold its content is refused whole under rejected.feature_map."""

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


def _matching_values(diagnostics) -> dict:
    """model_matching's key/values in the newest /diagnostics array that has its status."""
    for a in reversed(diagnostics):
        for s in a.status:
            if "model_matching" in s.name:
                return {kv.key: kv.value for kv in s.values}
    return {}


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
        return _matching_values(diagnostics)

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


def test_surfaces_vertices_and_image_sizes_that_cannot_be_are_refused_and_named(ros_node, probe):
    """Surface.msg, Vertex.msg and FeatureMap.msg fields that cannot be: a plane of 1e300 m² on no pixels, one
    whose fit RMS is NaN and a cylinder of radius 1e300 m through a centroid 1 m from its axis are refused
    one by one under rejected.surfaces; a vertex with negative variances under rejected.vertices (the good
    plane and vertex are kept). The same map with a 0×0 image is refused whole under rejected.feature_map,
    with the reason in the published no-match."""
    from diagnostic_msgs.msg import DiagnosticArray
    from fts_msgs.msg import FeatureMap, ModelMatch, Surface, Vertex
    from geometry_msgs.msg import Point

    ros_node("model_matching", wait_for=("model_matching", "/fts"), probe=probe, timeout=60)
    pub = probe.node.create_publisher(FeatureMap, "/fts/segmentation/features", qos_preset("state"))
    diagnostics, matches = [], []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, qos_preset("state"))
    probe.node.create_subscription(ModelMatch, "/fts/matching/match", matches.append, qos_preset("state"))
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 30, "model_matching's features subscription")

    n = (0.0, 0.0, -1.0)
    huge = _plane(2, n, -20.5)
    huge.area_m2, huge.pixel_count = 1e300, 0
    no_rms = _plane(3, n, -21.0)
    no_rms.fit_rms_m = float("nan")
    # Axis along x, 1 m behind the centroid (0, 0, 21.5): the radial normal there is n, as documented.
    cylinder = _plane(4, n, -21.5)
    cylinder.type = Surface.TYPE_CYLINDER
    cylinder.parameters = [1.0, 0.0, 0.0, 0.0, 0.0, 22.5, 1e300]
    cylinder.parameter_covariance = [1e-6 if i % 8 == 0 else 0.0 for i in range(49)]
    m = FeatureMap()
    m.header.frame_id = "scanner_optical_frame"
    m.image_width, m.image_height, m.valid_pixels = 256, 256, 1600
    m.surfaces = [_plane(1, n, -20.0), huge, no_rms, cylinder]
    corner = Point(x=0.0, y=0.0, z=20.0)
    m.vertices = [
        Vertex(id=1, position=corner, position_covariance=[1e-4 if i % 4 == 0 else 0.0 for i in range(9)],
               surface_ids=[1, 2, 3]),
        Vertex(id=2, position=corner, position_covariance=[-1.0 if i % 4 == 0 else 0.0 for i in range(9)],
               surface_ids=[1, 2, 3]),
    ]

    def values():
        return _matching_values(diagnostics)

    def published(done):
        def check():
            m.header.stamp = probe.node.get_clock().now().to_msg()
            pub.publish(m)
            probe.spin_for(0.5)
            return done(values())
        return check

    probe.spin_until(published(lambda v: int(v.get("rejected.surfaces", "0")) >= 3
                               and int(v.get("rejected.vertices", "0")) >= 1), 30,
                     "rejected.surfaces >= 3 and rejected.vertices >= 1")
    v = values()
    last = v.get("rejected.surfaces.last", "")
    assert "surface 2: area_m2 = 1e300 is more than any surface within the scanner's 10000 m range" in last, last
    assert "surface 3: fit_rms_m = NaN is not a finite length >= 0" in last, last
    assert "surface 4: cylinder radius 1e300 m disagrees with the centroid's distance 1.0000 m from the axis" in last, last
    assert "surface 1:" not in last, last
    vertices = v.get("rejected.vertices.last", "")
    assert "vertex 2: position covariance has a negative variance (-1 at [0][0])" in vertices, vertices
    assert "vertex 1:" not in vertices, vertices

    m.image_width, m.image_height = 0, 0
    probe.spin_until(published(lambda v: int(v.get("rejected.feature_map", "0")) >= 1), 30,
                     "rejected.feature_map >= 1")
    reason = "image_width × image_height = 0×0 holds no pixels, but the map has 4 surfaces and 1600 valid pixels"
    probe.spin_until(lambda: any(reason in x.reason and not x.matched for x in matches), 10,
                     f"a no-match naming '{reason}'")
