# Object model: space-station truss strut (the paper's dropped-strut retrieval case, section 4).
# Format: see the header of box_satellite.yaml (fts_models). Body frame: origin at the strut centre,
# axis along +z. Square end fittings make the strut look identical under the 8 rotations of the square
# (dihedral group D4), listed in `symmetry` (the identity is implied).
id: truss_strut
description: Graphite-epoxy strut 3.0 m x 0.1 m radius with square end fittings 0.24 x 0.24 x 0.15 m.
parts:
  - name: tube
    reflectivity: 0.25
    cylinder: {radius: 0.1, length: 3.0}
  - name: fitting_pz
    xyz: [0.0, 0.0, 1.575]
    reflectivity: 0.65
    box: {size: [0.24, 0.24, 0.15]}
  - name: fitting_nz
    xyz: [0.0, 0.0, -1.575]
    reflectivity: 0.65
    box: {size: [0.24, 0.24, 0.15]}
feature_points:
  end_pz: [0.0, 0.0, 1.65]
  end_nz: [0.0, 0.0, -1.65]
  P1: [0.12, 0.12, 1.65]
  P2: [-0.12, 0.12, 1.65]
  P3: [0.12, 0.12, -1.65]
symmetry:
  - {axis: [0, 0, 1], angle_rad: 1.5707963267948966}
  - {axis: [0, 0, 1], angle_rad: 3.141592653589793}
  - {axis: [0, 0, 1], angle_rad: 4.71238898038469}
  - {axis: [1, 0, 0], angle_rad: 3.141592653589793}
  - {axis: [0, 1, 0], angle_rad: 3.141592653589793}
  - {axis: [1, 1, 0], angle_rad: 3.141592653589793}
  - {axis: [1, -1, 0], angle_rad: 3.141592653589793}
