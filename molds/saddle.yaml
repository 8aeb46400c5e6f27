# A saddle (hyperbolic paraboloid) centred at (0.25, 0.25) m:
# z = 0.1 + 1.5 (x - 0.25)^2 - 1.5 (y - 0.25)^2, Gaussian curvature -9 m^-2 at the centre
# (inside the paper's range of -25 to 23 m^-2).
name: saddle
description: "Saddle z = 0.1 + 1.5(x-0.25)^2 - 1.5(y-0.25)^2"
surface:
  kind: polynomial
  terms:
    "1": 0.1
    "x": -0.75
    "x^2": 1.5
    "y": 0.75
    "y^2": -1.5
  domain:
    x: [0.0, 0.5]
    y: [0.0, 0.5]
