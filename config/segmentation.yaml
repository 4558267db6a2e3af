# Parameters of the segmentation node (VISTA phases 1 and 2 of the ERIM 1988 paper, section 4):
# range image -> state-labelled map (flat / roof / step / invalid) -> surfaces, edges, vertices.
# Every value below is the default of segmentation::SegmentationParams; `ros2 param` shows the
# same names. Units are in the names; "sigma" means the 1-sigma point-to-surface uncertainty the
# range-noise model predicts for a pixel: sqrt((range_sigma * |n . ray|)^2 + residual_floor_m^2).
segmentation:
  ros__parameters:
    # --- Phase 1: local plane estimates and states ---------------------------------------------
    # Half size of the local plane-fit window [px]; the window is (2h+1) x (2h+1). 1..7. Default 2.
    window_radius_px: 2
    # Angular half size of the window [rad]: per axis the radius is
    # max(window_radius_px, round(this / pixel pitch)), at most 7 px, so the window covers the same
    # metric footprint at any resolution (5x5 at 256x256 over 20 deg, 11x9 at 640x480).
    # 0 disables. 0..0.1. Default 0.0027.
    window_half_angle_rad: 0.0027
    # Cells of the fast path [px]: a cell whose block (cell grown by the window radius) is all
    # valid, jump-free and one plane within noise has all its pixels flat with that plane, without
    # a fit per pixel (CAPE-style); other cells are fitted per pixel. 0 = per pixel. 0..64. Default 8.
    cell_size_px: 8
    # Fewest valid points in a (2h+1)^2 window for a local plane; a valid pixel with fewer is a step
    # (its range jumps to "no return"); an enlarged window needs proportionally more.
    # 4..(2h+1)^2. Default 9.
    min_window_points: 9
    # Flat when the window's mean squared plane residual <= this x the predicted variance. >= 1. Default 3.0.
    flat_residual_factor: 3.0
    # Noise floor added to every predicted sigma [m] (quantisation, model error). 0..1. Default 0.001.
    residual_floor_m: 0.001
    # Steepest incidence still continuous [rad]: neighbours differing by more than
    # r * pixel_angle * tan(this) are a step. (0, 1.5625). Default 1.40 (80 deg).
    max_incidence_angle_rad: 1.40
    # A range jump is a step only if it also exceeds this many combined range sigmas. >= 1. Default 6.0.
    step_jump_sigma_factor: 6.0
    # Smallest range jump that is a step [m]. >= 0. Default 0.02.
    step_min_jump_m: 0.02
    # --- Phase 2: grouping ---------------------------------------------------------------------
    # Largest angle between local normals of adjacent flat pixels of one surface [rad]. (0, 1.5). Default 0.2.
    grow_normal_angle_rad: 0.2
    # Largest distance of a neighbour from a pixel's local plane, in sigmas. >= 1. Default 4.0.
    grow_distance_sigma_factor: 4.0
    # A model (plane, cylinder, sphere) is accepted when its RMS residual <= this x the RMS
    # predicted sigma. >= 1. Default 2.0.
    model_accept_factor: 2.0
    # Largest normal angle between adjacent surfaces that may merge (merged fit must be accepted) [rad].
    # [0, 1.5). Default 0.35.
    merge_normal_angle_rad: 0.35
    # Try cylinders when a plane does not fit a smooth region (Besl-Jain variable order). Default true.
    fit_cylinders: true
    # Try spheres when neither plane nor cylinder fits. Default true.
    fit_spheres: true
    # Try a general quadric (cone, paraboloid dish, ellipsoid) when no plane, cylinder or
    # sphere fits; refused where the region meets a singular point (crease, apex). Default true.
    fit_quadrics: true
    # Largest cylinder/sphere radius, and smallest curvature radius of a quadric at its
    # centroid, accepted [m]; flatter surfaces are planar pieces. > 0. Default 50.0.
    max_curved_radius_m: 50.0
    # A cylinder/sphere is refused for a region whose local normals form two tight groups [-]:
    # when, for the best split of the normals in two, the larger robust spread of a group is below
    # this fraction of the distance between the groups' medians (two planes at a crease; a curved
    # surface's normals sweep continuously: a uniform cylinder arc gives 0.31). The region is then
    # split into planes. 0 disables. 0..0.3. Default 0.2.
    crease_spread_ratio: 0.2
    # Smallest surface [px], counted on the final region (flat core, merged pieces and reclaimed
    # boundary pixels); smaller regions are reported as noise. 3..1000000. Default 30.
    min_surface_pixels: 30
    # Fewest flat pixels of a smooth component (or piece of a split one) kept as a candidate
    # surface [px]: it may merge and reclaim boundary pixels, and is a surface only if it then has
    # min_surface_pixels (a 5-8 px facet has few flat pixels: the window straddles its rims).
    # Fewer is noise at once. 3..min_surface_pixels. Default 10.
    min_core_pixels: 10
    # Pixels surfaces grow back into their boundary (non-flat) pixels with the window_radius_px
    # window; an enlarged window widens it by the same number of pixels. 0..16. Default 3.
    boundary_growth_px: 3
    # A boundary pixel joins a surface when within this many sigmas of its fit. >= 1. Default 4.0.
    boundary_sigma_factor: 4.0
    # --- Phase 2: symbolic map -----------------------------------------------------------------
    # Largest run of unlabelled valid pixels between two adjacent surfaces [px]. 0..16. Default 3.
    adjacency_max_gap_px: 3
    # Fewest contact pixels for an edge. 1..100000. Default 3.
    min_edge_pixels: 3
    # Half size of the window in which three surfaces meeting make a vertex [px]. 1..16. Default 3.
    vertex_window_px: 3
    # Douglas-Peucker tolerance of boundary polygons [px]. >= 0. Default 1.0.
    polygon_tolerance_px: 1.0
    # Levenberg-Marquardt iterations of the curved-surface fits. 1..1000. Default 30.
    max_fit_iterations: 30
    # --- Node ----------------------------------------------------------------------------------
    # Frames (stamps) buffered while waiting for all four scanner topics of one stamp; beyond it
    # the oldest incomplete frame is dropped and counted in /diagnostics. 1..64. Default 8.
    max_pending_frames: 8
