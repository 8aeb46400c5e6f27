# A 6x4 grid at 150 mm pitch on molds/gentle.yaml, the ply centre
# placed at the mold's centre (0.45, 0.3) m; paper Table 4 settings, seed chosen automatically.
name: gentle-6x4
description: "6x4 grid on the gentle mold"
dimensions:
  size_x: 0.8        # [m] 25 mm margins around the grid
  size_y: 0.5        # [m]
material:
  EI: 9.0e-5           # [N m^2]
  mg: 12.26            # [N/m]
grippers:
  nx: 6
  ny: 4
  pitch_x: 0.15
  pitch_y: 0.15
start:
  anchor: seed
  height: 0.050
seed: auto
targets:
  method: kinematic
  origin: centre
  at: [0.45, 0.3]
optimization:
  preset: paper-3d
