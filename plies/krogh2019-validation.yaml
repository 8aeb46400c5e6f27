# The cable-vs-FE validation of Krogh, Sherwood & Jakobsen (2019), Sec. 5.2, Fig. 16:
# a 300 x 150 mm ply on a 3x2 grid (150 mm pitch, grippers on the ply edges), hanging
# 40 mm above the flat mold from a 148 mm grid with gripper (1,1) above its target;
# the targets form a parallelogram with a mold shear angle of 20 deg; straight-line paths.
name: krogh2019-validation
description: "Paper Sec. 5.2: 300 x 150 mm ply, 3x2 grid, flat parallelogram mold"
dimensions:
  size_x: 0.300
  size_y: 0.150
  corner: [0.0, 0.0]
material:
  EI: 9.0e-5
  mg: 12.26
grippers:
  nx: 3
  ny: 2
  pitch_x: 0.150
  pitch_y: 0.150
start:
  spacing: 0.148
  anchor: g1_1
  height: 0.040        # [m] 40 mm above the mold
seed: g1_1
targets:
  method: explicit     # the parallelogram: x fibre along x, y fibre sheared by 20 deg
  points:
    g1_1: [0.100000, 0.100000, 0.0]
    g2_1: [0.250000, 0.100000, 0.0]
    g3_1: [0.400000, 0.100000, 0.0]
    g1_2: [0.151303, 0.240954, 0.0]
    g2_2: [0.301303, 0.240954, 0.0]
    g3_2: [0.451303, 0.240954, 0.0]
optimization:
  preset: paper-3d
