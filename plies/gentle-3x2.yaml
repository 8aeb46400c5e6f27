# A 3x2 grid at 150 mm pitch on molds/gentle.yaml, the ply centre
# placed at the mold's centre (0.45, 0.3) m; paper Table 4 settings, seed chosen automatically.
name: gentle-3x2
description: "3x2 grid on the gentle mold"
dimensions:
  size_x: 0.35       # [m] 25 mm margins around the grid
  size_y: 0.2       # [m]
material:
  EI: 9.0e-5           # [N m^2]
  mg: 12.26            # [N/m]
grippers:
  nx: 3
  ny: 2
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
