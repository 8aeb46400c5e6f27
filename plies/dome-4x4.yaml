# A 4x4 grid at 120 mm pitch on molds/dome.yaml, the ply centre
# placed at the mold's centre (0.3, 0.3) m; paper Table 4 settings, seed chosen automatically.
name: dome-4x4
description: "4x4 grid on the dome mold"
dimensions:
  size_x: 0.41        # [m] 25 mm margins around the grid
  size_y: 0.41        # [m]
material:
  EI: 9.0e-5           # [N m^2]
  mg: 12.26            # [N/m]
grippers:
  nx: 4
  ny: 4
  pitch_x: 0.12
  pitch_y: 0.12
start:
  anchor: seed
  height: 0.050
seed: auto
targets:
  method: kinematic
  origin: centre
  at: [0.3, 0.3]
optimization:
  preset: paper-3d
