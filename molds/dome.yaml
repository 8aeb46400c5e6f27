# A shallow dome (elliptic paraboloid) centred at (0.3, 0.3) m, 150 mm high there:
# z = 0.15 - 1.5 (x - 0.3)^2 - 1.5 (y - 0.3)^2, Gaussian curvature 9 m^-2 (R = 333 mm).
name: dome
description: "Shallow dome z = 0.15 - 1.5(x-0.3)^2 - 1.5(y-0.3)^2"
surface:
  kind: polynomial
  terms:
    "1": -0.12
    "x": 0.9
    "y": 0.9
    "x^2": -1.5
    "y^2": -1.5
  domain:
    x: [0.0, 0.6]
    y: [0.0, 0.6]
