# A boundary between two adjacent surfaces of a feature map.

uint8 TYPE_CONVEX_ROOF=0
uint8 TYPE_CONCAVE_ROOF=1
uint8 TYPE_OCCLUDING_STEP=2

uint32 id
uint8 type
uint32 surface_a
uint32 surface_b
# For TYPE_OCCLUDING_STEP: the id of the surface in front (surface_a or surface_b).
uint32 occluding_surface

# The 3D line (for roof edges the intersection of the two surface fits),
# clipped to its visible extent.
geometry_msgs/Point start
geometry_msgs/Point end
geometry_msgs/Vector3 direction
# Angle between the outward normals of the two surfaces [rad]: 0 for coplanar.
float64 dihedral_angle_rad
uint32 pixel_count
