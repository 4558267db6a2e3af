"""The segmentation node driven by an rclpy harness with its own frames (not the scanner's).

A scene computed here -- a wall 8 m away with a cone frustum (a nozzle) in front of it -- is
published as the four scanner topics; the node must answer with a feature map holding the wall as
a plane and the cone as one general quadric, and with state and label images of the frame's
stamp and size. Malformed frames (wrong encoding, wrong size, no valid pixel, a frame that never
completes) are rejected and counted in /diagnostics, and the node goes on segmenting.
"""

from __future__ import annotations

import math
import random
import struct

W = H = 256
FOV = math.radians(20.0)
FRAME_ID = "scanner_optical_frame"
# The cone of nodes/segmentation/tests/quadrics.rs: apex, unit axis, half angle, axial extent.
APEX = (-0.8, 0.1, 6.0)
HALF_ANGLE = math.radians(20.0)
NEAR, FAR = 0.4, 1.6
WALL_Z = 8.0


def _best_effort(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


def _reliable(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


# nalgebra's Rotation3::from_euler_angles(0.2, 0.0, 0.1) * x = Rz(0.1) Ry(0) Rx(0.2) x.
AXIS = (math.cos(0.1), math.sin(0.1), 0.0)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _angles(width=W, height=H):
    az = [((j + 0.5) / width - 0.5) * FOV for j in range(width)]
    # Row 0 is the top row: elevation positive up.
    el = [(0.5 - (i + 0.5) / height) * FOV for i in range(height)]
    return az, el


def _cone_hit(d):
    c2 = math.cos(HALF_ANGLE) ** 2
    da, va, dv = _dot(d, AXIS), _dot(APEX, AXIS), _dot(d, APEX)
    a = da * da - c2
    b = -2.0 * da * va + 2.0 * c2 * dv
    c = va * va - c2 * _dot(APEX, APEX)
    disc = b * b - 4.0 * a * c
    if abs(a) < 1e-12 or disc < 0.0:
        return None
    s = math.sqrt(disc)
    for t in sorted(((-b - s) / (2.0 * a), (-b + s) / (2.0 * a))):
        h = t * da - va
        if t > 0.0 and NEAR <= h <= FAR:
            return t
    return None


def _scene(seed: int):
    """Range, sigma, reflectance (row-major lists) and the cone's true pixels."""
    rng = random.Random(seed)
    az, el = _angles()
    rng_m, sig, refl, cone = [], [], [], []
    for i in range(H):
        for j in range(W):
            d = (math.cos(el[i]) * math.sin(az[j]), -math.sin(el[i]), math.cos(el[i]) * math.cos(az[j]))
            t_wall = WALL_Z / d[2]
            t_cone = _cone_hit(d)
            t = t_cone if t_cone is not None and t_cone < t_wall else t_wall
            sigma = 0.002 + 1e-4 * t * t
            rng_m.append(t + rng.gauss(0.0, sigma))
            sig.append(sigma)
            refl.append(0.6 if t is t_cone else 0.4)
            cone.append(t is t_cone)
    return rng_m, sig, refl, cone


def _image(stamp, values, encoding="32FC1", width=W, height=H):
    from sensor_msgs.msg import Image

    m = Image()
    m.header.stamp = stamp
    m.header.frame_id = FRAME_ID
    m.width, m.height = width, height
    m.encoding = encoding
    m.is_bigendian = 0
    m.step = width * 4
    m.data = struct.pack(f"<{len(values)}f", *values)
    return m


def _scan_info(stamp, width=W, height=H, row_rotations=None):
    from geometry_msgs.msg import Quaternion
    from fts_msgs.msg import ScanInfo

    az, el = _angles(width, height)
    m = ScanInfo()
    m.header.stamp = stamp
    m.header.frame_id = FRAME_ID
    m.width, m.height = width, height
    m.column_azimuth_rad = az
    m.row_elevation_rad = el
    m.row_time_offset_s = [((i + 0.5) / height - 0.5) * 0.1 for i in range(height)]
    m.column_time_offset_s = [0.0] * width
    m.row_reference_from_scanner = [Quaternion(x=0.0, y=0.0, z=0.0, w=1.0) for _ in range(height)] \
        if row_rotations is None else [Quaternion(x=x, y=y, z=z, w=w) for (x, y, z, w) in row_rotations]
    m.scan_duration_s = 0.1
    m.frame_period_s = 1.0
    m.modulation_mode = "dual"
    m.modulation_frequencies_hz = [10e6, 9e6]
    m.ambiguity_intervals_m = [299792458.0 / 2e7, 299792458.0 / 1.8e7]
    m.unambiguous_interval_m = 150.0
    m.min_range_m, m.max_range_m = 0.5, 100.0
    return m


class _Driver:
    """Publishers of the four scanner topics and subscribers of the node's outputs."""

    def __init__(self, probe):
        from diagnostic_msgs.msg import DiagnosticArray
        from fts_msgs.msg import FeatureMap, ScanInfo
        from sensor_msgs.msg import Image
        from visualization_msgs.msg import MarkerArray

        self.probe = probe
        n = probe.node
        self.pubs = {k: n.create_publisher(Image, f"/fts/scanner/{k}", _reliable())
                     for k in ("range", "range_sigma", "reflectance")}
        self.pubs["scan_info"] = n.create_publisher(ScanInfo, "/fts/scanner/scan_info", _reliable())
        self.features, self.states, self.labels, self.diagnostics = [], [], [], []
        self.markers, self.colors = [], []
        n.create_subscription(FeatureMap, "/fts/segmentation/features", self.features.append, _reliable())
        n.create_subscription(MarkerArray, "/fts/segmentation/markers", self.markers.append, _reliable())
        n.create_subscription(Image, "/fts/segmentation/states", self.states.append, _best_effort())
        n.create_subscription(Image, "/fts/segmentation/labels", self.labels.append, _best_effort())
        n.create_subscription(Image, "/fts/segmentation/labels_color", self.colors.append, _best_effort())
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, _reliable())
        self.sec = 100

    def stamp(self):
        from builtin_interfaces.msg import Time

        self.sec += 1
        return Time(sec=self.sec, nanosec=0)

    def wait_for_node(self):
        # Until the node's subscriptions have matched ours (a message sent before is lost).
        self.probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()),
                              30, "the segmentation node's subscriptions")

    def publish(self, stamp, rng_m, sig, refl, info=None, range_encoding="32FC1", range_size=(W, H)):
        self.pubs["scan_info"].publish(info if info is not None else _scan_info(stamp))
        self.pubs["range_sigma"].publish(_image(stamp, sig))
        self.pubs["reflectance"].publish(_image(stamp, refl))
        rw, rh = range_size
        self.pubs["range"].publish(_image(stamp, rng_m[: rw * rh], encoding=range_encoding, width=rw, height=rh))

    def feature_map_of(self, stamp, timeout=60.0):
        def found():
            return next((f for f in self.features if f.header.stamp == stamp), None)

        self.probe.spin_until(lambda: found() is not None, timeout, f"a feature map of stamp {stamp.sec}")
        return found()

    def segment(self, rng_m, sig, refl, attempts=5, row_rotations=None):
        """Publishes a frame (with `row_rotations` as its scan info's row attitudes, identity if
        None) until the node answers it (best-effort image subscriptions may lose one); its
        feature map."""
        for _ in range(attempts):
            stamp = self.stamp()
            self.publish(stamp, rng_m, sig, refl, info=_scan_info(stamp, row_rotations=row_rotations))
            try:
                return self.feature_map_of(stamp, timeout=20)
            except AssertionError:
                continue
        raise AssertionError(f"no feature map for any of {attempts} frames")

    def markers_of(self, stamp, timeout=20.0):
        """The marker array of the frame of `stamp` (its markers carry the frame's stamp)."""
        def found():
            return next((a for a in self.markers if a.markers and a.markers[0].header.stamp == stamp), None)

        self.probe.spin_until(lambda: found() is not None, timeout, f"the markers of stamp {stamp.sec}")
        return found()

    def counter(self, key):
        for arr in reversed(self.diagnostics):
            for s in arr.status:
                if "segmentation" not in s.name:
                    continue
                for kv in s.values:
                    if kv.key == key:
                        return int(kv.value)
        return 0

    def wait_counter(self, key, at_least=1, timeout=30.0):
        self.probe.spin_until(lambda: self.counter(key) >= at_least, timeout,
                              f"/diagnostics counter {key} >= {at_least}")


def _quadric_value(p, x):
    return (p[0] * x[0] ** 2 + p[1] * x[1] ** 2 + p[2] * x[2] ** 2 + p[3] * x[0] * x[1] + p[4] * x[1] * x[2]
            + p[5] * x[0] * x[2] + p[6] * x[0] + p[7] * x[1] + p[8] * x[2] + p[9])


def _quadric_gradient_norm(p, x):
    g = (2 * p[0] * x[0] + p[3] * x[1] + p[5] * x[2] + p[6],
         2 * p[1] * x[1] + p[3] * x[0] + p[4] * x[2] + p[7],
         2 * p[2] * x[2] + p[4] * x[1] + p[5] * x[0] + p[8])
    return math.sqrt(_dot(g, g))


def test_rclpy_frame_gives_a_plane_and_a_quadric_with_images(ros_node, probe):
    from fts_msgs.msg import Surface

    ros_node("segmentation", wait_for=("segmentation", "/fts"), probe=probe, timeout=60)
    drv = _Driver(probe)
    drv.wait_for_node()
    rng_m, sig, refl, cone = _scene(seed=1)
    fm = drv.segment(rng_m, sig, refl)
    assert fm.header.frame_id == FRAME_ID
    assert (fm.image_width, fm.image_height) == (W, H)
    assert fm.valid_pixels == W * H
    kinds = [s.type for s in fm.surfaces]
    assert Surface.TYPE_QUADRIC in kinds and Surface.TYPE_PLANE in kinds, kinds
    wall = max((s for s in fm.surfaces if s.type == Surface.TYPE_PLANE), key=lambda s: s.pixel_count)
    n = wall.parameters[:3]
    # The wall z = 8 m: normal towards the sensor (0, 0, -1), offset -8 m (n . p = d).
    assert n[2] < -0.999, n
    assert abs(wall.parameters[3] + WALL_Z) < 0.01, wall.parameters
    cone_s = max((s for s in fm.surfaces if s.type == Surface.TYPE_QUADRIC), key=lambda s: s.pixel_count)
    assert len(cone_s.parameters) == 10 and len(cone_s.parameter_covariance) == 100
    truth = sum(cone)
    assert cone_s.pixel_count >= 0.95 * truth, (cone_s.pixel_count, truth)
    # Its boundary lies on its quadric (within 1 um in first-order distance) ...
    for b in cone_s.boundary:
        x = (b.x, b.y, b.z)
        assert abs(_quadric_value(cone_s.parameters, x)) / _quadric_gradient_norm(cone_s.parameters, x) < 1e-6
    # ... and the true cone's points lie on it within the noise: the axis points at the near
    # and far rims, 3 sigma of a 6 m point (6 mm) after the fit's averaging, use 5 mm.
    for h in (0.6, 1.0, 1.4):
        rho = h * math.tan(HALF_ANGLE)
        # A point on the rim towards the sensor: apex + h axis + rho (unit vector perpendicular
        # to the axis in the plane of axis and -apex).
        to_sensor = tuple(-c for c in APEX)
        k = _dot(to_sensor, AXIS)
        perp = tuple(to_sensor[i] - k * AXIS[i] for i in range(3))
        pn = math.sqrt(_dot(perp, perp))
        x = tuple(APEX[i] + h * AXIS[i] + rho * perp[i] / pn for i in range(3))
        d = _quadric_value(cone_s.parameters, x) / _quadric_gradient_norm(cone_s.parameters, x)
        assert abs(d) < 0.005, (h, d)
    # The images of the same frame: states mono8 and labels 16UC1, stamp and size of the frame.
    probe.spin_until(lambda: any(m.header.stamp == fm.header.stamp for m in drv.states)
                     and any(m.header.stamp == fm.header.stamp for m in drv.labels), 20,
                     "the states and labels images of the frame")
    st = next(m for m in drv.states if m.header.stamp == fm.header.stamp)
    lb = next(m for m in drv.labels if m.header.stamp == fm.header.stamp)
    assert (st.encoding, st.width, st.height, len(st.data)) == ("mono8", W, H, W * H)
    assert (lb.encoding, lb.width, lb.height, len(lb.data)) == ("16UC1", W, H, 2 * W * H)
    labels = struct.unpack(f"<{W * H}H", bytes(lb.data)) if lb.is_bigendian == 0 else struct.unpack(f">{W * H}H", bytes(lb.data))
    on_cone = sum(1 for l, c in zip(labels, cone) if c and l == cone_s.id)
    assert on_cone >= 0.95 * truth, (on_cone, truth)
    # The RViz markers of the same frame: a DELETEALL, then per surface its closed boundary (id
    # = surface id = its label value), its id text and its normal arrow; per edge a segment; per
    # vertex a sphere; all in the frame of the feature map.
    from visualization_msgs.msg import Marker

    ma = drv.markers_of(fm.header.stamp)
    assert ma.markers[0].action == Marker.DELETEALL
    assert all(m.header.frame_id == FRAME_ID for m in ma.markers)
    by_ns = {}
    for m in ma.markers[1:]:
        by_ns.setdefault(m.ns, []).append(m)
    ids = sorted(s.id for s in fm.surfaces)
    for ns in ("surfaces", "surface_ids", "normals"):
        assert sorted(m.id for m in by_ns.get(ns, [])) == ids, (ns, ids)
    assert len(by_ns.get("edges", [])) == len(fm.edges)
    assert len(by_ns.get("vertices", [])) == len(fm.vertices)
    line = next(m for m in by_ns["surfaces"] if m.id == cone_s.id)
    assert line.type == Marker.LINE_STRIP and len(line.points) == len(cone_s.boundary) + 1
    assert (line.points[0].x, line.points[0].y, line.points[0].z) == \
        (line.points[-1].x, line.points[-1].y, line.points[-1].z)
    text = next(m for m in by_ns["surface_ids"] if m.id == cone_s.id)
    assert text.text == f"{cone_s.id} quadric", text.text
    # The display image of the frame (rgb8): the cone's labelled pixels in its markers' colour.
    probe.spin_until(lambda: any(m.header.stamp == fm.header.stamp for m in drv.colors), 20,
                     "the label colour image of the frame")
    ci = next(m for m in drv.colors if m.header.stamp == fm.header.stamp)
    assert (ci.encoding, ci.width, ci.height, ci.step, len(ci.data)) == ("rgb8", W, H, 3 * W, 3 * W * H)
    c = line.color
    data = bytes(ci.data)
    cone_rgb = {tuple(data[3 * k:3 * k + 3]) for k, l in enumerate(labels) if l == cone_s.id}
    assert len(cone_rgb) == 1, cone_rgb
    (rgb,) = cone_rgb
    # The marker's float colour rounded to 8 bits.
    assert all(abs(b - x * 255.0) <= 0.5 + 1e-3 for b, x in zip(rgb, (c.r, c.g, c.b))), (rgb, c)


def test_malformed_frames_are_rejected_counted_and_survived(ros_node, probe):
    ros_node("segmentation", "--ros-args", "-p", "max_pending_frames:=2",
             wait_for=("segmentation", "/fts"), probe=probe, timeout=60)
    drv = _Driver(probe)
    drv.wait_for_node()
    rng_m, sig, refl, _ = _scene(seed=2)

    def until_counted(key, send):
        # Best effort may lose one of the images: resend (new stamps) until the node counts it.
        for _ in range(5):
            send()
            try:
                drv.wait_counter(key, timeout=8)
                return
            except AssertionError:
                continue
        raise AssertionError(f"{key} never counted; last diagnostics: {drv.diagnostics[-1:] }")

    # A range image of the wrong encoding.
    until_counted("rejected.encoding", lambda: drv.publish(drv.stamp(), rng_m, sig, refl, range_encoding="16UC1"))
    # A range image of another size than its scan info.
    until_counted("rejected.size", lambda: drv.publish(drv.stamp(), rng_m, sig, refl, range_size=(128, 128)))
    # No valid pixel: an empty feature map of that frame and a counted rejection.
    stamp_holder = {}

    def all_invalid():
        stamp_holder["s"] = drv.stamp()
        drv.publish(stamp_holder["s"], [float("nan")] * (W * H), sig, refl)

    until_counted("rejected.all_invalid", all_invalid)
    empty = drv.feature_map_of(stamp_holder["s"], timeout=10)
    assert (len(empty.surfaces), empty.valid_pixels) == (0, 0)
    # Its markers only clear the display.
    from visualization_msgs.msg import Marker

    cleared = drv.markers_of(stamp_holder["s"], timeout=10)
    assert [m.action for m in cleared.markers] == [Marker.DELETEALL]
    # Frames that never complete (their range image never comes): beyond max_pending_frames
    # the oldest is dropped and counted.
    def incomplete():
        for _ in range(3):
            s = drv.stamp()
            drv.pubs["scan_info"].publish(_scan_info(s))
            drv.pubs["range_sigma"].publish(_image(s, sig))

    until_counted("dropped.incomplete_frames", incomplete)
    # Parts whose stamps differ by 1 us never make a frame: said in words, not only counted.
    from builtin_interfaces.msg import Time

    def off_by_a_microsecond():
        for _ in range(4):
            s = drv.stamp()
            drv.pubs["scan_info"].publish(_scan_info(s))
            drv.pubs["range_sigma"].publish(_image(s, sig))
            drv.pubs["reflectance"].publish(_image(s, refl))
            drv.pubs["range"].publish(_image(Time(sec=s.sec, nanosec=1000), rng_m))

    until_counted("frames.never_complete", off_by_a_microsecond)
    # A scan info in another frame than its images: rejected with the reason.
    def other_frame():
        s = drv.stamp()
        info = _scan_info(s)
        info.header.frame_id = "base_link"
        drv.publish(s, rng_m, sig, refl, info=info)

    until_counted("rejected.frame_id_mismatch", other_frame)
    # The node still segments a good frame.
    fm = drv.segment(rng_m, sig, refl)
    assert len(fm.surfaces) >= 2


def test_labelled_cloud_is_built_only_while_someone_subscribes(ros_node, probe):
    """segmentation/cloud (sensor_msgs/PointCloud2, organised): each pixel's point in the frame
    (range times its ray: identity row attitudes here), NaN without return, its colour, surface
    id and state. Without a subscriber it is not built, and those frames are counted."""
    from sensor_msgs.msg import PointCloud2, PointField

    ros_node("segmentation", wait_for=("segmentation", "/fts"), probe=probe, timeout=60)
    drv = _Driver(probe)
    drv.wait_for_node()
    rng_m, sig, refl, cone = _scene(seed=4)
    # The driver does not subscribe to the cloud: the node segments and counts the frame.
    drv.segment(rng_m, sig, refl)
    drv.wait_counter("unsubscribed./fts/segmentation/cloud")
    clouds = []
    probe.node.create_subscription(PointCloud2, "/fts/segmentation/cloud", clouds.append, _best_effort())
    probe.spin_until(lambda: probe.node.count_publishers("/fts/segmentation/cloud") > 0, 30,
                     "the cloud's publisher")
    # Until the node has discovered this subscription (and best effort may lose one), frames
    # may come without a cloud: new frames until one does.
    for _ in range(8):
        fm = drv.segment(rng_m, sig, refl)
        try:
            probe.spin_until(lambda: any(c.header.stamp == fm.header.stamp for c in clouds), 5,
                             f"the cloud of stamp {fm.header.stamp.sec}")
            break
        except AssertionError:
            continue
    else:
        raise AssertionError(f"no cloud for any frame; {len(clouds)} clouds received")
    pc = next(c for c in clouds if c.header.stamp == fm.header.stamp)
    assert pc.header.frame_id == FRAME_ID
    assert (pc.width, pc.height, pc.point_step, pc.row_step, len(pc.data)) == (W, H, 20, 20 * W, 20 * W * H)
    assert [(f.name, f.offset, f.datatype, f.count) for f in pc.fields] == [
        ("x", 0, PointField.FLOAT32, 1), ("y", 4, PointField.FLOAT32, 1), ("z", 8, PointField.FLOAT32, 1),
        ("rgb", 12, PointField.FLOAT32, 1), ("label", 16, PointField.UINT16, 1), ("state", 18, PointField.UINT8, 1)]
    assert not pc.is_bigendian
    points = list(struct.iter_unpack("<fffIHBx", bytes(pc.data)))
    az, el = _angles()
    for k, (x, y, z, rgb, label, state) in enumerate(points):
        i, j = divmod(k, W)
        d = (math.cos(el[i]) * math.sin(az[j]), -math.sin(el[i]), math.cos(el[i]) * math.cos(az[j]))
        r = rng_m[k]
        # f32 coordinates of points a few metres away: 1e-6 relative.
        assert all(abs(a - r * b) < 1e-5 * r for a, b in zip((x, y, z), d)), (k, (x, y, z), r)
        assert rgb >> 24 == 0 and state in (1, 2, 3)
    cone_s = max(fm.surfaces, key=lambda s: s.pixel_count if len(s.parameters) == 10 else -1)
    truth = sum(cone)
    on_cone = sum(1 for p, c in zip(points, cone) if c and p[4] == cone_s.id)
    assert on_cone >= 0.95 * truth, (on_cone, truth)
    # A surface's points all carry one colour; two surfaces differ.
    colours = {}
    for p in points:
        if p[4]:
            colours.setdefault(p[4], set()).add(p[3])
    assert all(len(c) == 1 for c in colours.values()), colours
    assert len({next(iter(c)) for c in colours.values()}) == len(colours)


# ------------------------------------------------------------------ egocentric correction

YAW_RATE = 0.5  # [rad/s] about the optical y axis (down) during the 0.1 s scan


def _row_times():
    return [((i + 0.5) / H - 0.5) * 0.1 for i in range(H)]


def _rotating_wall(seed: int):
    """A wall 8 m away scanned while the platform yaws: row i looks along R_i d, R_i the turn
    about y by YAW_RATE * t_i from the mid-scan (reference) frame, whose quaternions (x, y, z, w)
    are returned with the ranges, sigmas and reflectances. Also the predicted RMS residuals of
    the wall's plane fit: from the noise alone (sigma along the ray, projected on the normal),
    and from the shear the rows get when their attitudes are ignored (each row's points taken
    along d instead of R_i d: z = r d_z instead of 8 m)."""
    rng = random.Random(seed)
    az, el = _angles()
    rots, rng_m, sig = [], [], []
    noise2 = shear2 = 0.0
    for i, t in enumerate(_row_times()):
        a = YAW_RATE * t
        ca, sa = math.cos(a), math.sin(a)
        rots.append((0.0, math.sin(a / 2.0), 0.0, math.cos(a / 2.0)))
        for j in range(W):
            d = (math.cos(el[i]) * math.sin(az[j]), -math.sin(el[i]), math.cos(el[i]) * math.cos(az[j]))
            r = WALL_Z / (-d[0] * sa + d[2] * ca)
            sigma = 0.002 + 1e-4 * r * r
            rng_m.append(r + rng.gauss(0.0, sigma))
            sig.append(sigma)
            noise2 += (sigma * d[2]) ** 2
            shear2 += (r * d[2] - WALL_Z) ** 2
    n = W * H
    return rng_m, sig, [0.4] * n, rots, math.sqrt(noise2 / n), math.sqrt(shear2 / n)


def _wall_plane(fm):
    """The plane surface with the wall's normal (0, 0, -1) within 0.1 deg and offset -8 m within
    1 cm, or None."""
    from fts_msgs.msg import Surface

    for s in fm.surfaces:
        if s.type != Surface.TYPE_PLANE:
            continue
        n, d = s.parameters[:3], s.parameters[3]
        if n[2] < -math.cos(math.radians(0.1)) and abs(d + WALL_Z) < 0.01:
            return s
    return None


def test_platform_yaw_during_the_scan_is_corrected_only_with_the_row_attitudes(ros_node, probe):
    """The paper's egocentric-to-world correction through the ROS interface. A flat wall scanned
    while the platform yaws at 0.5 rad/s: with the per-row attitudes in ScanInfo it is one plane
    whose RMS residual is the noise's (8.4 mm predicted); with identity attitudes (the correction
    withheld) the rows are sheared by x * theta, and the RMS of the same wall plane grows to
    sqrt(noise^2 + shear^2) (14.4 mm predicted; the symmetric shear leaves the fitted plane in
    place). Both within 3 % of the closed form (the RMS of 65536 residuals scatters by 0.3 %;
    measured 8.47 against 8.45 mm and 14.49 against 14.48 mm)."""
    ros_node("segmentation", wait_for=("segmentation", "/fts"), probe=probe, timeout=60)
    drv = _Driver(probe)
    drv.wait_for_node()
    rng_m, sig, refl, rots, noise_rms, shear_rms = _rotating_wall(seed=3)

    corrected = _wall_plane(drv.segment(rng_m, sig, refl, row_rotations=rots))
    assert corrected is not None and corrected.pixel_count >= 0.95 * W * H
    assert abs(corrected.fit_rms_m / noise_rms - 1.0) < 0.03, (corrected.fit_rms_m, noise_rms)
    sheared = _wall_plane(drv.segment(rng_m, sig, refl))
    assert sheared is not None, "the symmetric shear keeps the wall's plane"
    predicted = math.hypot(noise_rms, shear_rms)
    print(f"wall plane RMS: corrected {corrected.fit_rms_m * 1e3:.2f} mm (noise {noise_rms * 1e3:.2f}), "
          f"uncorrected {sheared.fit_rms_m * 1e3:.2f} mm (predicted {predicted * 1e3:.2f})")
    assert abs(sheared.fit_rms_m / predicted - 1.0) < 0.03, (sheared.fit_rms_m, predicted, noise_rms)
