# Object model: hexagonal-prism satellite (second shape for identification tests).
# Format: see the header of box_satellite.yaml (fts_models). The bus is a triangle mesh
# (meshes/hex_bus.obj, coplanar triangles grouped into 8 planar faces by the loader).
# Body frame: origin at the bus centre, prism axis +z, a bus vertex on +x.
id: hex_satellite
description: >-
  Hexagonal-prism bus (circumradius 0.9 m, height 1.8 m, OBJ mesh) with a star-tracker baffle, one
  2.5 m solar wing on -y, a propellant sphere under -z and a docking port on top.
parts:
  - name: bus
    reflectivity: 0.5
    mesh: {file: meshes/hex_bus.obj, scale: 1.0}
  - name: docking_port
    xyz: [0.0, 0.0, 1.0]
    reflectivity: 0.7
    cylinder: {radius: 0.3, length: 0.2}
  - name: baffle
    # On the side face whose outward normal is at azimuth 30 deg (apothem 0.779 m).
    xyz: [0.804903811, 0.464711432, 0.4]
    rpy: [0.0, 1.5707963267948966, 0.5235987755982988]
    reflectivity: 0.3
    cylinder: {radius: 0.08, length: 0.3}
  - name: wing_boom
    xyz: [0.0, -0.989711432, 0.0]
    rpy: [-1.5707963267948966, 0.0, 0.0]
    reflectivity: 0.45
    cylinder: {radius: 0.035, length: 0.420577137}
  - name: wing
    rpy: [0.0, 1.5707963267948966, 0.0]
    reflectivity: 0.12
    plate: {vertices: [[-0.5, -3.7], [0.5, -3.7], [0.5, -1.2], [-0.5, -1.2]]}
  - name: tank
    xyz: [0.0, 0.0, -1.2]
    reflectivity: 0.6
    sphere: {radius: 0.3}
feature_points:
  docking_port: [0.0, 0.0, 1.1]
  P1: [0.9, 0.0, 0.9]
  P2: [-0.45, 0.7794228634059948, 0.9]
  P3: [-0.45, -0.7794228634059948, -0.9]
