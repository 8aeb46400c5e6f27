# 3D Example 1 of Krogh, Sherwood & Jakobsen (2019), Sec. 5.3, Fig. 17, Table 4:
# a 2x2 gripper grid at 150 mm pitch on a low-curvature, mainly convex region of the
# Eq. (8) mold. Targets (Table A.1) by kinematic mapping with the ply centre placed at
# (0.2250, 0.1270) m (DESIGN.md §4). The seed gripper (1,1) starts 50 mm above its target.
name: krogh2019-ex1
description: "Paper 3D Example 1: 2x2 grid, 150 mm pitch, Table 4 settings"
dimensions:
  size_x: 0.250        # [m]; the paper does not print the ply size: 50 mm margins
  size_y: 0.250        # [m]
material:
  EI: 9.0e-5           # [N m^2] fitted to an FE model (paper Sec. 3.4)
  mg: 12.26            # [N/m]
  thickness: 3.0e-4    # [m]
  areal_density: 0.314 # [kg/m^2]
  locking_angle_deg: 45
grippers:
  nx: 2
  ny: 2
  pitch_x: 0.150       # [m]
  pitch_y: 0.150       # [m]
  diameter: 0.040      # [m]
  max_tilt_deg: 40
start:
  spacing: 0.148       # [m] level grid, 148 mm as in Sec. 5.2
  anchor: seed         # the seed gripper straight above its target ...
  height: 0.050        # [m] ... 50 mm above it
seed: g1_1             # paper Sec. 5.3
targets:
  method: kinematic
  origin: centre       # the ply centre, 75 mm / 75 mm of fabric from gripper (1,1)
  at: [0.2250, 0.1270] # [m]
  drape_angle_deg: 0
  step: 0.005          # [m]
optimization:
  preset: paper-3d     # Table 2 + Table 4
