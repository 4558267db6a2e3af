# One surface of a symbolic feature map (segmentation), in the frame of the
# feature map's header.

uint8 TYPE_PLANE=0
uint8 TYPE_CYLINDER=1
uint8 TYPE_SPHERE=2
uint8 TYPE_QUADRIC=3

uint32 id
uint8 type

# Type-specific parameters, SI units:
#   PLANE:    [nx, ny, nz, d]           points p with n . p = d, |n| = 1, n towards the sensor
#   CYLINDER: [ax, ay, az, px, py, pz, r]  unit axis a, point p on the axis nearest the centroid, radius r
#   SPHERE:   [cx, cy, cz, r]
#   QUADRIC:  [a, b, c, d, e, f, g, h, i, j] of ax2+by2+cz2+dxy+eyz+fxz+gx+hy+iz+j = 0
float64[] parameters
# Row-major covariance of parameters (len = len(parameters)^2).
float64[] parameter_covariance

# Unit outward normal at the centroid (for planes the plane normal).
geometry_msgs/Vector3 normal
geometry_msgs/Point centroid
# Visible area [m^2].
float64 area_m2
# Boundary polygon of the visible region, ordered, in 3D.
geometry_msgs/Point[] boundary
uint32 pixel_count
float32 mean_reflectance
# RMS of the point-to-surface residual [m].
float64 fit_rms_m
# Ids of surfaces sharing a boundary with this one (the adjacency graph).
uint32[] adjacent_surface_ids
