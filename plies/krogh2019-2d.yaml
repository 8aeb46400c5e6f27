# The 2D strip of Krogh, Sherwood & Jakobsen (2019), Sec. 3.2 and 5.1 (Figs. 9 and 15):
# a 160 mm ply with grippers at its left end, middle and right end (cables of 80 mm),
# hanging from x = 5, 80, 155 mm at z = 60 mm. Targets: x = 5 mm, then 80 mm and 160 mm
# of mold arc further (kinematic mapping along the curve).
name: krogh2019-2d
description: "Paper Sec. 3.2 / 5.1: 160 mm strip, 3 grippers, EI = 1e-5 N m^2, mg = 12 N/m"
dimensions:
  size_x: 0.160        # [m] ply length
  size_y: 0.0          # [m] 0: a 2D strip in the x-z plane
  corner: [0.0, 0.0]   # [m] gripper (1,1) is at the ply's left end
material:
  EI: 1.0e-5           # [N m^2] flexural rigidity (paper Sec. 3.2)
  mg: 12.0             # [N/m] weight per unit length (paper Sec. 3.2)
grippers:
  nx: 3
  ny: 1
  pitch_x: 0.080       # [m] fabric between neighbouring grippers
  max_tilt_deg: 55     # the mold is 51 deg steep at x = 5 mm, where gripper (1,1) lands
start:
  spacing: 0.075       # [m] start x = 5, 80, 155 mm
  anchor: g1_1         # gripper (1,1) starts straight above its target
  z: 0.060             # [m] the level start height of Fig. 9
targets:
  method: kinematic
  origin: [0.0, 0.0]   # [m] fabric point of gripper (1,1) ...
  at: [0.005, 0.0]     # [m] ... lands at x = 5 mm
optimization:
  preset: paper-2d     # Table 2 + Table 3
