# Composite symbolic feature map of one range frame (VISTA phase 2):
# surfaces, edges between them, vertices and the adjacency graph
# (Surface.adjacent_surface_ids). header is the range frame's header; the
# geometry is in header.frame_id (the scanner optical frame at header.stamp,
# after the per-row egocentric correction).

std_msgs/Header header
uint32 image_width
uint32 image_height
Surface[] surfaces
Edge[] edges
Vertex[] vertices
# Regions below the size threshold, reported as noise (not surfaces).
uint32 noise_regions
uint32 noise_pixels
uint32 valid_pixels
