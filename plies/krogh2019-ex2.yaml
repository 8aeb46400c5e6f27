# 3D Example 2 of Krogh, Sherwood & Jakobsen (2019), Sec. 5.4, Fig. 18, Table 4:
# a 3x2 grid on a region with convex and concave parts. Targets (Table A.1) by kinematic
# mapping with the fabric point 125 mm / 200 mm from gripper (1,1) (50 mm beyond the upper
# gripper row) placed at (0.2300, 0.2429) m. Seed gripper (2,1) starts 50 mm above its target.
name: krogh2019-ex2
description: "Paper 3D Example 2: 3x2 grid, 150 mm pitch, Table 4 settings"
dimensions:
  size_x: 0.400        # [m]; 50 mm margins around the grid
  size_y: 0.250        # [m]; reaches 50 mm beyond the upper row, where the origin lies
  corner: [-0.05, -0.05]
material:
  EI: 9.0e-5
  mg: 12.26
  thickness: 3.0e-4
  areal_density: 0.314
  locking_angle_deg: 45
grippers:
  nx: 3
  ny: 2
  pitch_x: 0.150
  pitch_y: 0.150
start:
  spacing: 0.148
  anchor: seed
  height: 0.050
seed: g2_1             # paper Sec. 5.4
targets:
  method: kinematic
  origin: [0.125, 0.200]
  at: [0.2300, 0.2429]
optimization:
  preset: paper-3d
