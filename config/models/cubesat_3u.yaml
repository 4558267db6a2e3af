# Object model: 3U CubeSat with one deployed solar panel and a UHF whip antenna.
# Format: see the header of box_satellite.yaml (fts_models). Body frame: origin at the body centre,
# long axis +z, deployed panel hinged on the +x/+z edge and lying along +x.
id: cubesat_3u
description: 3U CubeSat body 0.1 x 0.1 x 0.3405 m, one 0.30 x 0.08 m deployed panel, 0.17 m whip antenna.
parts:
  - name: body
    reflectivity: 0.6
    box: {size: [0.1, 0.1, 0.3405]}
  - name: panel
    # Hinged at the top +x edge, deployed outwards along +x in the body x-y plane at z = 0.17025.
    xyz: [0.05, 0.0, 0.17025]
    reflectivity: 0.15
    plate: {vertices: [[0.0, -0.04], [0.30, -0.04], [0.30, 0.04], [0.0, 0.04]]}
  - name: whip
    xyz: [-0.03, -0.03, -0.25525]
    reflectivity: 0.7
    cylinder: {radius: 0.004, length: 0.17}
feature_points:
  P1: [0.05, 0.05, 0.17025]
  P2: [-0.05, 0.05, 0.17025]
  P3: [-0.05, -0.05, -0.17025]
  panel_tip: [0.35, 0.0, 0.17025]
