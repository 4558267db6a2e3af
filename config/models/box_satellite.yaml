# Object model: box-bodied satellite (the default target of the scanner simulator).
#
# Format (fts_models, see nodes/fts_models/src/lib.rs): `id`, `description`, `parts` (each a primitive
# `box {size}`, `cylinder {radius, length, caps}` (axis = part z), `plate {vertices}` (polygon in part xy,
# two-sided), `sphere {radius}` or `mesh {file, scale}`, posed by `xyz` [m] and `rpy` [rad] in the body
# frame, with a diffuse `reflectivity` 0..1 at 820 nm), `feature_points` (name -> body xyz [m]),
# optional `symmetry` (rotations) and `retro_reflectors`. Unknown fields are errors.
#
# Body frame: origin at the bus centre, +x through the docking port face, +z through the antenna face.
# Arrays are asymmetric (+y wing 3.0 m, -y wing 2.0 m) so the pose is unique (no symmetry).
id: box_satellite
description: >-
  Box bus 1.5 x 1.3 x 1.6 m with a docking port on +x, a grapple fixture, two solar array wings of
  different lengths on booms along +-y, and a dish antenna on a mast on +z.
parts:
  - name: bus
    reflectivity: 0.55          # aluminised MLI, diffuse component
    box: {size: [1.5, 1.3, 1.6]}
  - name: docking_port
    xyz: [0.85, 0.0, 0.0]
    rpy: [0.0, 1.5707963267948966, 0.0]    # cylinder axis along body +x
    reflectivity: 0.7
    cylinder: {radius: 0.25, length: 0.2}
  - name: grapple_fixture
    xyz: [0.825, 0.40, 0.50]
    reflectivity: 0.8
    box: {size: [0.15, 0.12, 0.12]}
  - name: boom_py
    xyz: [0.0, 0.95, 0.0]
    rpy: [-1.5707963267948966, 0.0, 0.0]   # axis along body +y
    reflectivity: 0.45
    cylinder: {radius: 0.04, length: 0.6}
  - name: boom_ny
    xyz: [0.0, -0.95, 0.0]
    rpy: [-1.5707963267948966, 0.0, 0.0]
    reflectivity: 0.45
    cylinder: {radius: 0.04, length: 0.6}
  - name: array_py
    # part x -> body -z, part y -> body y (pitch +90 deg): the wing lies in the body y-z plane, normal +-x.
    rpy: [0.0, 1.5707963267948966, 0.0]
    reflectivity: 0.12          # solar cells: dark at 820 nm
    plate: {vertices: [[-0.6, 1.25], [0.6, 1.25], [0.6, 4.25], [-0.6, 4.25]]}
  - name: array_ny
    rpy: [0.0, 1.5707963267948966, 0.0]
    reflectivity: 0.12
    plate: {vertices: [[-0.6, -3.25], [0.6, -3.25], [0.6, -1.25], [-0.6, -1.25]]}
  - name: antenna_mast
    xyz: [-0.3, 0.0, 1.0]
    reflectivity: 0.5
    cylinder: {radius: 0.05, length: 0.4}
  - name: antenna_dish
    xyz: [-0.3, 0.0, 1.24]
    reflectivity: 0.75
    cylinder: {radius: 0.5, length: 0.08}
feature_points:
  docking_port: [0.95, 0.0, 0.0]
  grapple_fixture: [0.90, 0.40, 0.50]
  antenna_tip: [-0.3, 0.0, 1.28]
  P1: [0.75, 0.65, 0.8]
  P2: [0.75, -0.65, 0.8]
  P3: [0.75, -0.65, -0.8]
