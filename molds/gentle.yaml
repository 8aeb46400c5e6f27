# A gentle, large convex mold for big grids (6x4 at 150 mm):
# z = 0.1 - 0.25 (x - 0.45)^2 - 0.25 (y - 0.3)^2, Gaussian curvature 0.25 m^-2.
name: gentle
description: "Gentle bowl-up mold z = 0.1 - 0.25(x-0.45)^2 - 0.25(y-0.3)^2"
surface:
  kind: polynomial
  terms:
    "1": 0.026875
    "x": 0.225
    "y": 0.15
    "x^2": -0.25
    "y^2": -0.25
  domain:
    x: [0.0, 0.9]
    y: [0.0, 0.6]
